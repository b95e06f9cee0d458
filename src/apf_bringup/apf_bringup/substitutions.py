"""The ``$(...)`` substitutions of the ROS 2 launch frontends that the runner supports.

Pure: no rclpy. Package look-ups go through an injectable resolver so tests need no workspace.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from apf_bringup.errors import LaunchFileError

SUPPORTED = ('var', 'env', 'find-pkg-share', 'find-pkg-prefix', 'dirname', 'filename')
# One argument of a command line: Linux refuses longer ones (MAX_ARG_STRLEN) [characters].
MAX_TOKEN_CHARS = 131072
MAX_NESTING = 8  # $(...) inside $(...)


def shell_split(text: str, where: str = 'launch file') -> list[str]:
    """Split ``text`` into words with shell quoting, in time linear in its length.

    The same words as ``shlex.split`` (what ``ros2 launch`` uses), which is quadratic in a word's
    length (one 1 MB word takes minutes): white space separates words; ``'...'`` is literal; in
    ``"..."`` a backslash escapes ``"`` and itself only; outside quotes it escapes any character.

    Raises:
        LaunchFileError: an unclosed quote, a trailing backslash, or a word longer than
            :data:`MAX_TOKEN_CHARS`.
    """
    words: list[str] = []
    parts: list[str] = []  # pieces of the current word
    size = 0  # characters in parts
    in_word = False
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c.isspace():
            if in_word:
                words.append(''.join(parts))
                parts, size, in_word = [], 0, False
            i += 1
            continue
        in_word = True
        piece, i = _shell_piece(text, i, where)
        parts.append(piece)
        size += len(piece)
        if size > MAX_TOKEN_CHARS:
            raise LaunchFileError(f'{where}: a command-line word longer than {MAX_TOKEN_CHARS} '
                                  'characters (Linux refuses such arguments)')
    if in_word:
        words.append(''.join(parts))
    return words


def _shell_piece(text: str, i: int, where: str) -> tuple[str, int]:
    """The piece of a word that starts at ``text[i]`` (not white space), and where it ends."""
    n = len(text)
    c = text[i]
    if c == "'":
        end = text.find("'", i + 1)
        if end < 0:
            raise LaunchFileError(f"{where}: no closing quotation (') in {text[:80]!r}")
        return text[i + 1:end], end + 1
    if c == '"':
        out: list[str] = []
        i += 1
        while True:
            j = i
            while j < n and text[j] not in '"\\':
                j += 1
            out.append(text[i:j])
            if j >= n:
                raise LaunchFileError(f'{where}: no closing quotation (") in {text[:80]!r}')
            if text[j] == '"':
                return ''.join(out), j + 1
            if j + 1 < n and text[j + 1] in '"\\':
                out.append(text[j + 1])
            else:
                out.append(text[j:j + 2])
            i = j + 2
    if c == '\\':
        if i + 1 >= n:
            raise LaunchFileError(f'{where}: a backslash at the end of {text[-80:]!r}')
        return text[i + 1], i + 2
    j = i
    while j < n and not text[j].isspace() and text[j] not in '\'"\\':
        j += 1
    return text[i:j], j


def ament_package_prefix(package: str) -> str:
    """Install prefix of ``package`` from the ament index (what ``$(find-pkg-prefix)`` gives)."""
    try:
        return str(get_package_prefix(package))
    except PackageNotFoundError as exc:
        raise LaunchFileError(
            f'package {package!r} not found in the ament index (AMENT_PREFIX_PATH): build it '
            f'and source install/setup.bash') from exc


@dataclass
class Context:
    """What substitutions can see while one launch file is read.

    Attributes:
        variables: launch configurations (``arg`` and ``let``), by name.
        launch_file: the file being read (for ``$(dirname)`` / ``$(filename)``).
        package_prefix: package name → install prefix (the ament index by default).
        environ: environment for ``$(env ...)``.
    """

    variables: dict[str, str] = field(default_factory=dict)
    launch_file: Path | None = None
    package_prefix: Callable[[str], str] = ament_package_prefix
    environ: Mapping[str, str] = field(default_factory=lambda: dict(os.environ))


def _closing_paren(text: str, start: int) -> int:
    """Index of the ``)`` that closes the ``$(`` whose ``(`` is at ``start``."""
    depth = 0
    for i in range(start, len(text)):
        if text[i] == '(':
            depth += 1
        elif text[i] == ')':
            depth -= 1
            if depth == 0:
                return i
    raise LaunchFileError(f'unbalanced parentheses in substitution: {text!r}')


def _apply(name: str, args: list[str], ctx: Context, where: str) -> str:
    if name == 'var':
        if len(args) != 1:
            raise LaunchFileError(f'{where}: $(var NAME) takes one argument, got {args}')
        if args[0] not in ctx.variables:
            raise LaunchFileError(
                f'{where}: launch configuration {args[0]!r} is not set (declare it with an '
                f'`arg` or `let` before use); known: {sorted(ctx.variables)}')
        return ctx.variables[args[0]]
    if name == 'env':
        if len(args) not in (1, 2):
            raise LaunchFileError(f'{where}: $(env NAME [DEFAULT]) takes 1 or 2 arguments')
        if args[0] in ctx.environ:
            return ctx.environ[args[0]]
        if len(args) == 2:
            return args[1]
        raise LaunchFileError(f'{where}: environment variable {args[0]!r} is not set')
    if name in ('find-pkg-share', 'find-pkg-prefix'):
        if len(args) != 1:
            raise LaunchFileError(f'{where}: $({name} PACKAGE) takes one argument')
        prefix = ctx.package_prefix(args[0])
        return str(Path(prefix) / 'share' / args[0]) if name == 'find-pkg-share' else prefix
    if name in ('dirname', 'filename'):
        if args:
            raise LaunchFileError(f'{where}: $({name}) takes no argument')
        if ctx.launch_file is None:
            raise LaunchFileError(f'{where}: $({name}) outside a launch file')
        f = ctx.launch_file.resolve()
        return str(f.parent) if name == 'dirname' else str(f)
    raise LaunchFileError(
        f'{where}: substitution $({name} ...) is not supported by this runner '
        f'(supported: {", ".join(SUPPORTED)})')


def substitute(text: str, ctx: Context, where: str = 'launch file', _depth: int = 0) -> str:
    """Expand every ``$(name args...)`` in ``text``, innermost first.

    Args:
        text: a launch-file attribute value.
        ctx: variables, launch file and package resolver.
        where: names the attribute in error messages.

    Returns:
        The text with all substitutions replaced by their values.

    Raises:
        LaunchFileError: an unknown substitution, an unset variable or a missing package.
    """
    if _depth > MAX_NESTING:
        raise LaunchFileError(f'{where}: substitutions nested deeper than {MAX_NESTING}')
    out: list[str] = []
    i = 0
    while i < len(text):
        j = text.find('$(', i)
        if j < 0:
            out.append(text[i:])
            break
        out.append(text[i:j])
        end = _closing_paren(text, j + 1)
        inner = substitute(text[j + 2:end], ctx, where, _depth + 1)
        words = shell_split(inner, f'{where}: substitution $({inner[:40]})')
        if not words:
            raise LaunchFileError(f'{where}: empty substitution $()')
        out.append(_apply(words[0], words[1:], ctx, where))
        i = end + 1
    return ''.join(out)


def split_command(cmd: str, ctx: Context, where: str) -> list[str]:
    """Split an ``executable``'s ``cmd`` into argv the way ``ros2 launch`` does.

    Plain text is split on white space (shell quoting rules); a substitution's value is never split,
    so ``--world $(var world)`` is two arguments even when the path holds spaces.
    """
    argv: list[list[str]] = []
    current: list[str] = []
    i = 0
    while i < len(cmd):
        j = cmd.find('$(', i)
        plain = cmd[i:] if j < 0 else cmd[i:j]
        if plain:
            tokens = shell_split(plain, where)
            if plain[0].isspace() and current:
                argv.append(current)
                current = []
            for k, token in enumerate(tokens):
                current.append(token)
                if k < len(tokens) - 1:
                    argv.append(current)
                    current = []
            if plain[-1].isspace() and current:
                argv.append(current)
                current = []
        if j < 0:
            break
        end = _closing_paren(cmd, j + 1)
        current.append(substitute(cmd[j:end + 1], ctx, where))
        i = end + 1
    if current:
        argv.append(current)
    return [''.join(parts) for parts in argv]


def truthy(value: str, where: str) -> bool:
    """A launch condition's value: ``true``/``1`` or ``false``/``0`` (case-insensitive)."""
    v = value.strip().lower()
    if v in ('true', '1'):
        return True
    if v in ('false', '0'):
        return False
    raise LaunchFileError(f'{where}: condition must be true/false/1/0, got {value!r}')
