"""The ``$(...)`` substitutions of the ROS 2 launch frontends that the runner supports.

Pure: no rclpy. Package look-ups go through an injectable resolver so tests need no workspace.
"""
from __future__ import annotations

import os
import shlex
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from apf_bringup.errors import LaunchFileError

SUPPORTED = ('var', 'env', 'find-pkg-share', 'find-pkg-prefix', 'dirname', 'filename')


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


def substitute(text: str, ctx: Context, where: str = 'launch file') -> str:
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
    out: list[str] = []
    i = 0
    while i < len(text):
        j = text.find('$(', i)
        if j < 0:
            out.append(text[i:])
            break
        out.append(text[i:j])
        end = _closing_paren(text, j + 1)
        inner = substitute(text[j + 2:end], ctx, where)
        try:
            words = shlex.split(inner)
        except ValueError as exc:
            raise LaunchFileError(f'{where}: bad substitution $({inner}): {exc}') from exc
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
            try:
                tokens = shlex.split(plain)
            except ValueError as exc:
                raise LaunchFileError(f'{where}: bad quoting in cmd {cmd!r}: {exc}') from exc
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
