"""Command-line tools of the stack: typed, ranged arguments and one-line errors, never a traceback.

- :class:`Parser`: an ``argparse`` parser whose error is one line (``prog: error: argument
  --baud: ...; see prog --help``) with exit status 2.
- ``argparse`` types that refuse NaN, infinities, values outside a range, empty strings
  (:func:`int_in`, :func:`float_in`, :func:`nonempty`), an output file in a missing or
  read-only directory (:func:`output_file`) and bad ``NAME=VALUE`` pairs (:func:`name_value`).
- :func:`guard_main`: a decorator for ``main(argv) -> int`` that turns the errors bad input
  causes (a missing or unwritable file, a binary file where text is expected, a value a
  parser refuses) into ``prog: message`` on stderr and exit status 2; Ctrl-C is
  ``prog: interrupted``, 130. Any other exception is a bug and still raises.

Pure: no ROS, no OpenCV (callers pass ``cv2.error`` to :func:`guard_main` themselves).
"""
from __future__ import annotations

import argparse
import functools
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, ParamSpec

from apf_common import yamlio

P = ParamSpec('P')

EXIT_USAGE = 2  # bad input: argument, file or value
EXIT_INTERRUPTED = 130  # 128 + SIGINT, what shells report for Ctrl-C
MAX_MESSAGE_CHARS = 500  # an error line longer than this is cut [characters]
SHOWN_ARGUMENT_CHARS = 40  # of a refused argument's text, quoted in the message [characters]


def one_line(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` on one line (newlines and white space runs become one space), cut at ``limit``."""
    flat = ' '.join(text.split())
    return flat if len(flat) <= limit else flat[:limit - 3] + '...'


def _shown(text: str, quote: bool = True) -> str:
    """A refused argument as a message quotes it: its repr (or text), cut to a readable length."""
    cut = text[:SHOWN_ARGUMENT_CHARS]
    shown = repr(cut) if quote else cut
    return f'{shown}... ({len(text)} characters)' if len(text) > len(cut) else shown


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr, exit status 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message; see prog --help`` and exit 2."""
        sys.stderr.write(f'{self.prog}: error: {one_line(message)}; see {self.prog} --help\n')
        raise SystemExit(EXIT_USAGE)


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: an integer within ``lo..hi``."""
    def parse(text: str) -> int:
        try:
            v = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected an integer in {lo}..{hi}, got {_shown(text)}') from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f'{_shown(str(v), quote=False)} outside {lo}..{hi}')
        return v
    parse.__name__ = 'integer'
    return parse


def float_in(lo: float, hi: float) -> Callable[[str], float]:
    """An argparse type: a finite number within ``lo..hi`` (NaN and infinities refused)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected a number in {lo:g}..{hi:g}, got {_shown(text)}') from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f'must be a finite number, got {_shown(text)}')
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f'{v:g} outside {lo:g}..{hi:g}')
        return v
    parse.__name__ = 'number'
    return parse


def nonempty(text: str) -> str:
    """An argparse type: a non-empty string (a path, a name)."""
    if not text.strip():
        raise argparse.ArgumentTypeError('must not be empty')
    return text


def output_file(text: str) -> Path:
    """An argparse type: a file to write, in a directory that exists and is writable.

    Checked when the arguments are parsed, so a mistyped directory fails before any work; the
    write itself can still fail (a full disk), which :func:`guard_main` reports.
    """
    path = Path(nonempty(text))
    parent = path.parent
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{_shown(text)} is a directory, not a file')
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f'directory {_shown(str(parent))} does not exist')
    if not os.access(parent, os.W_OK):
        raise argparse.ArgumentTypeError(f'directory {_shown(str(parent))} is not writable')
    return path


def name_value(text: str) -> tuple[str, Any]:
    """An argparse type for ``--set NAME=VALUE``: the value is strict YAML (``1e-3`` a float).

    Returns:
        ``(name, value)``; ``dict(args.set)`` gives the overrides.
    """
    name, sep, value = text.partition('=')
    name = name.strip()
    if not sep or not name:
        raise argparse.ArgumentTypeError(f'expected NAME=VALUE, got {_shown(text)}')
    try:
        return name, yamlio.loads(value, name)
    except yamlio.YamlError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def describe(exc: BaseException) -> str:
    """One line saying what went wrong: ``path: No such file or directory``, or the message."""
    if isinstance(exc, OSError) and exc.strerror:
        names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
        text = f'{" -> ".join(names)}: {exc.strerror}' if names else exc.strerror
    else:
        text = str(exc) or type(exc).__name__
    return one_line(text)


def _release_stdout() -> None:
    """Point stdout at /dev/null if it cannot take its buffered text (closed pipe, full disk).

    The interpreter's flush at exit then adds no second error after ours.
    """
    if sys.stdout is None:  # started with stdout closed
        return
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        try:
            fd = os.open(os.devnull, os.O_WRONLY)
            os.dup2(fd, sys.stdout.fileno())
            os.close(fd)
        except (OSError, ValueError):
            pass


def guard_main(prog: str, *extra: type[BaseException]
               ) -> Callable[[Callable[P, int]], Callable[P, int]]:
    """Decorate ``main(argv) -> int``: bad input is ``prog: message`` on stderr and status 2.

    Caught: :class:`OSError` (missing, unreadable, unwritable file or directory, a closed
    stdout), :class:`ValueError` and its subclasses (the stack's parser errors such as
    ``WorldError``, ``YamlError``, ``ParamError``; ``json.JSONDecodeError``;
    :class:`UnicodeError` from a binary file read as text) and the ``extra`` types (e.g.
    ``cv2.error``). :class:`KeyboardInterrupt` is ``prog: interrupted``, status 130. Anything
    else is a bug and propagates with its traceback. Argparse's own exit (``SystemExit``)
    passes through. Stdout is flushed inside the guard, so a write error is reported too.

    Args:
        prog: how the tool is called, the prefix of the message (``python -m apf_vision.tune``).
        extra: more exception types that mean bad input for this tool.
    """
    expected: tuple[type[BaseException], ...] = (OSError, ValueError, *extra)

    def decorate(main: Callable[P, int]) -> Callable[P, int]:
        @functools.wraps(main)
        def guarded(*args: P.args, **kwargs: P.kwargs) -> int:
            try:
                status = main(*args, **kwargs)
                if sys.stdout is not None:
                    sys.stdout.flush()
                return status
            except KeyboardInterrupt:
                _release_stdout()
                sys.stderr.write(f'{prog}: interrupted\n')
                return EXIT_INTERRUPTED
            except expected as exc:
                _release_stdout()
                sys.stderr.write(f'{prog}: {describe(exc)}\n')
                return EXIT_USAGE
        return guarded
    return decorate
