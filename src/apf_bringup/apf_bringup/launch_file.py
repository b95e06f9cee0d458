"""Read a ROS 2 YAML launch file (``*.launch.yaml``) into the processes it describes.

Pure: no rclpy, nothing started. Supports the subset of the launch_yaml frontend this stack's launch
files use, with the meaning ``ros2 launch`` gives it on a Jazzy robot:

- ``arg`` (name, default, description), ``let`` (name, value)
- ``node`` (pkg, exec, name, namespace, param [from | name+value], remap [from+to], args, ros_args,
  env [name+value], output, if, unless)
- ``executable`` (cmd, name, cwd, env, output, if, unless)
- ``group`` (a list of children, or children + scoped + if/unless) and ``push-ros-namespace``
- substitutions: see :mod:`apf_bringup.substitutions`

Anything else raises :class:`LaunchFileError` naming the construct (and the nearest supported
one), so nothing is silently ignored. Files are read with :mod:`apf_common.yamlio` (strict YAML,
bounded size, binary content refused with one line); a parameters file given with ``from`` must
be a node-keyed ``ros__parameters`` file.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml
from apf_common.processes import unique_name

from apf_bringup.errors import LaunchFileError
from apf_bringup.substitutions import Context, split_command, substitute, truthy
from apf_common import yamlio

MAX_LAUNCH_FILE_BYTES = 256 * 1024  # ours are 2-5 kB
MAX_PARAMS_FILE_BYTES = 1024 * 1024

_OUTPUTS = ('screen', 'log', 'both')
_COMMON = {'if', 'unless'}
_KEYS = {
    'arg': {'name', 'default', 'description'},
    'let': {'name', 'value'},
    'node': _COMMON | {'pkg', 'exec', 'name', 'namespace', 'param', 'remap', 'args', 'ros_args',
                       'env', 'output'},
    'executable': _COMMON | {'cmd', 'name', 'cwd', 'env', 'output'},
    'group': _COMMON | {'children', 'scoped'},
    'push-ros-namespace': {'namespace'},
}


@dataclass(frozen=True)
class ProcessSpec:
    """One process of a launch file, ready to start.

    Attributes:
        name: label for logs (node name, executable name, or exec), unique within the launch.
        cmd: the argv.
        kind: ``node`` or ``executable``.
        cwd: working directory, or None for the runner's.
        env: extra environment variables.
    """

    name: str
    cmd: tuple[str, ...]
    kind: str
    cwd: str | None = None
    env: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class LaunchPlan:
    """Everything a launch file starts, and the arguments it was read with."""

    processes: tuple[ProcessSpec, ...]
    arguments: Mapping[str, str]


@dataclass
class _Scope:
    ctx: Context
    namespace: str = ''


def _yaml_scalar(value: Any) -> str:
    """A parameter value as the YAML text ``-p name:=VALUE`` expects."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1 << 20).strip()
    return text.removesuffix('\n...').removesuffix('...').strip()


def _join_ns(base: str, ns: str) -> str:
    if not ns:
        return base
    if ns.startswith('/'):
        return ns.rstrip('/') or '/'
    return ('/'.join(p for p in (base.rstrip('/'), ns.strip('/')) if p)).replace('//', '/')


class _Reader:
    def __init__(self, path: Path, cli_args: Mapping[str, str], ctx: Context) -> None:
        self.path = path
        self.cli_args = dict(cli_args)
        self.declared: dict[str, str] = {}
        self.processes: list[ProcessSpec] = []
        self.ctx = ctx

    # --- helpers ---------------------------------------------------------------------------
    def _fields(self, kind: str, body: Any, where: str) -> dict[str, Any]:
        if not isinstance(body, dict):
            raise LaunchFileError(f'{where}: `{kind}` must be a mapping, got {type(body).__name__}')
        unknown = sorted(str(k) for k in set(body) - _KEYS[kind])
        if unknown:
            raise LaunchFileError(
                f'{where}: `{kind}` attribute(s) {unknown} not supported by this runner'
                f'{yamlio.nearest(unknown[0], _KEYS[kind])} (supported: {sorted(_KEYS[kind])})')
        return body

    def _text(self, value: Any, scope: _Scope, where: str) -> str:
        if isinstance(value, bool):
            return 'true' if value else 'false'
        if isinstance(value, int | float):
            return str(value)
        if not isinstance(value, str):
            raise LaunchFileError(f'{where}: expected a string, got {value!r}')
        return substitute(value, scope.ctx, where)

    def _required(self, body: dict[str, Any], key: str, kind: str, where: str) -> Any:
        if key not in body:
            raise LaunchFileError(f'{where}: `{kind}` needs `{key}`')
        return body[key]

    def _enabled(self, body: dict[str, Any], scope: _Scope, where: str) -> bool:
        if 'if' in body and not truthy(self._text(body['if'], scope, where + '.if'), where):
            return False
        return not ('unless' in body
                    and truthy(self._text(body['unless'], scope, where + '.unless'), where))

    def _env(self, body: dict[str, Any], scope: _Scope, where: str) -> tuple[tuple[str, str], ...]:
        out = []
        for i, e in enumerate(body.get('env') or []):
            w = f'{where}.env[{i}]'
            if not isinstance(e, dict) or set(e) != {'name', 'value'}:
                raise LaunchFileError(f'{w}: env entries need exactly `name` and `value`')
            out.append((self._text(e['name'], scope, w), self._text(e['value'], scope, w)))
        return tuple(out)

    def _unique(self, name: str) -> str:
        return unique_name(name, {p.name for p in self.processes})

    def _output(self, body: dict[str, Any], scope: _Scope, where: str) -> None:
        if 'output' in body and self._text(body['output'], scope, where) not in _OUTPUTS:
            raise LaunchFileError(f'{where}: output must be one of {_OUTPUTS}')

    # --- entities --------------------------------------------------------------------------
    def read(self, entities: Any, scope: _Scope, where: str) -> None:
        if not isinstance(entities, list):
            raise LaunchFileError(f'{where}: expected a list of entities')
        for i, entity in enumerate(entities):
            w = f'{where}[{i}]'
            if not isinstance(entity, dict) or len(entity) != 1:
                raise LaunchFileError(f'{w}: each entity is a mapping with exactly one key')
            ((kind, body),) = entity.items()
            kind = 'push-ros-namespace' if kind == 'push_ros_namespace' else kind
            if kind not in _KEYS:
                near = yamlio.nearest(str(kind), _KEYS)
                raise LaunchFileError(
                    f'{w}: `{kind}` is not supported by this runner{near} (supported: '
                    f'{", ".join(sorted(_KEYS))}); run this file with `ros2 launch` instead')
            w = f'{w} ({kind})'
            getattr(self, '_' + kind.replace('-', '_'))(body, scope, w)

    def _arg(self, body: Any, scope: _Scope, where: str) -> None:
        body = self._fields('arg', body, where)
        name = self._text(self._required(body, 'name', 'arg', where), scope, where)
        if name in self.cli_args:
            value = self.cli_args[name]
        elif name in scope.ctx.variables:
            value = scope.ctx.variables[name]
        elif 'default' in body:
            value = self._text(body['default'], scope, f'{where} default')
        else:
            raise LaunchFileError(
                f'{self.path.name}: argument {name!r} has no default: pass {name}:=VALUE')
        self.declared[name] = value
        scope.ctx.variables[name] = value

    def _let(self, body: Any, scope: _Scope, where: str) -> None:
        body = self._fields('let', body, where)
        name = self._text(self._required(body, 'name', 'let', where), scope, where)
        scope.ctx.variables[name] = self._text(
            self._required(body, 'value', 'let', where), scope, where)

    def _push_ros_namespace(self, body: Any, scope: _Scope, where: str) -> None:
        body = self._fields('push-ros-namespace', body, where)
        ns = self._text(self._required(body, 'namespace', 'push-ros-namespace', where), scope,
                        where)
        scope.namespace = _join_ns(scope.namespace, ns)

    def _group(self, body: Any, scope: _Scope, where: str) -> None:
        if isinstance(body, list):
            body = {'children': body}
        body = self._fields('group', body, where)
        if not self._enabled(body, scope, where):
            return
        scoped = truthy(self._text(body.get('scoped', True), scope, where), where)
        inner = _Scope(replace(scope.ctx, variables=dict(scope.ctx.variables)), scope.namespace)
        if not scoped:
            inner = scope
        self.read(self._required(body, 'children', 'group', where), inner, where)

    def _executable(self, body: Any, scope: _Scope, where: str) -> None:
        body = self._fields('executable', body, where)
        if not self._enabled(body, scope, where):
            return
        self._output(body, scope, where)
        cmd = split_command(str(self._required(body, 'cmd', 'executable', where)), scope.ctx,
                            where + '.cmd')
        if not cmd:
            raise LaunchFileError(f'{where}: empty cmd')
        name = self._text(body['name'], scope, where) if 'name' in body else Path(cmd[0]).name
        cwd = self._text(body['cwd'], scope, where) if 'cwd' in body else None
        self.processes.append(ProcessSpec(self._unique(name), tuple(cmd), 'executable', cwd,
                                          self._env(body, scope, where)))

    def _node(self, body: Any, scope: _Scope, where: str) -> None:
        body = self._fields('node', body, where)
        if not self._enabled(body, scope, where):
            return
        self._output(body, scope, where)
        pkg = self._text(self._required(body, 'pkg', 'node', where), scope, where)
        exe = self._text(self._required(body, 'exec', 'node', where), scope, where)
        path = Path(scope.ctx.package_prefix(pkg)) / 'lib' / pkg / exe
        if not os.access(path, os.X_OK):
            raise LaunchFileError(
                f'{where}: executable {exe!r} of package {pkg!r} not found at {path} '
                f'(is the package built with this console script?)')
        cmd = [str(path)]
        if 'args' in body:
            cmd += split_command(str(body['args']), scope.ctx, where + '.args')
        ros: list[str] = []
        if 'ros_args' in body:
            ros += split_command(str(body['ros_args']), scope.ctx, where + '.ros_args')
        name = self._text(body['name'], scope, where) if 'name' in body else ''
        if name:
            ros += ['-r', f'__node:={name}']
        ns = _join_ns(scope.namespace,
                      self._text(body['namespace'], scope, where) if 'namespace' in body else '')
        if ns:
            ros += ['-r', f'__ns:={ns if ns.startswith("/") else "/" + ns}']
        for i, p in enumerate(body.get('param') or []):
            w = f'{where}.param[{i}]'
            if isinstance(p, dict) and set(p) == {'from'}:
                file = self._text(p['from'], scope, w)
                if not Path(file).is_file():
                    raise LaunchFileError(f'{w}: parameters file {file} does not exist')
                check_params_file(Path(file), w)
                ros += ['--params-file', file]
            elif isinstance(p, dict) and set(p) == {'name', 'value'}:
                value = p['value']
                text = (self._text(value, scope, w) if isinstance(value, str)
                        else _yaml_scalar(value))
                # An empty string (e.g. an empty launch argument) stays a string, as in
                # launch_ros; `-p name:=` alone is refused by rcl.
                text = text or "''"
                ros += ['-p', f'{self._text(p["name"], scope, w)}:={text}']
            else:
                raise LaunchFileError(
                    f'{w}: a param is either {{from: FILE}} or {{name, value}}; nested '
                    f'parameter groups are not supported by this runner, got {_short(p)}')
        for i, r in enumerate(body.get('remap') or []):
            w = f'{where}.remap[{i}]'
            if not isinstance(r, dict) or set(r) != {'from', 'to'}:
                raise LaunchFileError(f'{w}: a remap needs exactly `from` and `to`')
            ros += ['-r', f'{self._text(r["from"], scope, w)}:={self._text(r["to"], scope, w)}']
        if ros:
            cmd += ['--ros-args', *ros]
        self.processes.append(ProcessSpec(self._unique(name or exe), tuple(cmd), 'node', None,
                                          self._env(body, scope, where)))


def _short(value: Any, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + '...'


def _check_params(node: Any, where: str, depth: int = 0) -> bool:
    """Node keys (any depth, for namespaces) down to ``ros__parameters`` mappings."""
    if not isinstance(node, dict) or not node:
        raise LaunchFileError(f'{where}: expected a mapping of node names to '
                              f'{{ros__parameters: ...}}, got {_short(node)}')
    found = False
    for key, value in node.items():
        here = f'{where}.{key}'
        if key == 'ros__parameters':
            if not isinstance(value, dict):
                raise LaunchFileError(f'{here}: expected a mapping of parameters, got '
                                      f'{_short(value)}')
            found = True
        elif not isinstance(value, dict) or depth >= 8:
            raise LaunchFileError(
                f'{here}: not a node name with ros__parameters below it'
                f'{yamlio.nearest(str(key), ["ros__parameters"])}')
        else:
            found = _check_params(value, here, depth + 1) or found
    return found


def check_params_file(path: Path, where: str) -> None:
    """Refuse a parameters file ``rcl`` would refuse or silently ignore, with one line.

    Raises:
        LaunchFileError: unreadable, binary, too large, not YAML, or not node-keyed
            ``ros__parameters`` mappings (e.g. ``ros_parameters:``, which rcl ignores).
    """
    try:
        doc = yamlio.load(path, MAX_PARAMS_FILE_BYTES, 'parameters file')
    except yamlio.YamlError as exc:
        raise LaunchFileError(f'{where}: {exc}') from None
    if not _check_params(doc, f'{where}: {path.name}'):
        raise LaunchFileError(f'{where}: {path} sets no parameters (no ros__parameters)')


def read_launch_file(path: Path, cli_args: Mapping[str, str] | None = None,
                     ctx: Context | None = None) -> LaunchPlan:
    """Read ``path`` with ``name:=value`` arguments into the processes it starts.

    Args:
        path: a ``*.launch.yaml`` file.
        cli_args: launch arguments given on the command line.
        ctx: substitution context (package resolver, environment); the ament index by default.

    Returns:
        The processes in file order and the value of every declared argument.

    Raises:
        LaunchFileError: unsupported constructs, unknown arguments, missing packages or files.
    """
    cli_args = dict(cli_args or {})
    ctx = ctx or Context()
    ctx = replace(ctx, launch_file=path, variables=dict(ctx.variables))
    try:
        doc = yamlio.load(path, MAX_LAUNCH_FILE_BYTES, 'launch file')
    except yamlio.YamlError as exc:
        raise LaunchFileError(str(exc)) from None
    if not isinstance(doc, dict) or set(doc) != {'launch'}:
        raise LaunchFileError(f'{path.name}: a YAML launch file is a mapping with one key `launch`')
    reader = _Reader(path, cli_args, ctx)
    reader.read(doc['launch'] or [], _Scope(ctx), path.name)
    unknown = sorted(set(cli_args) - set(reader.declared))
    if unknown:
        raise LaunchFileError(
            f'{path.name}: unknown launch argument(s) {unknown}'
            f'{yamlio.nearest(unknown[0], reader.declared)}; this file declares '
            f'{sorted(reader.declared)}')
    return LaunchPlan(tuple(reader.processes), reader.declared)
