"""Is every package of the workspace installable the plain way (no ``--symlink-install``)?

Two checks, both fail with one line per defect:

``layout SRC``
    Static, instant: every directory under a package's Python package that holds ``.py`` files
    is found by ``setuptools.find_packages`` (it needs an ``__init__.py``). A directory that
    ``find_packages`` skips is not installed by a plain ``colcon build`` (the ROS default, what a
    robot image or a release package gets); a symlink build hides this because it links the
    source tree.

``smoke --install-base DIR SRC``
    From an install tree (``source DIR/setup.bash`` first): every module of every package in
    ``SRC`` imports from ``DIR`` (not from the source tree), ``python -m PKG --help`` works for
    packages with a ``__main__``, and every console script starts: ``--help`` exits 0, or, for a
    node (which ignores ``--help``), it appears in the ROS graph and then exits 0 on SIGTERM,
    without a traceback.

    python tools/install_check.py layout src
    python tools/install_check.py smoke --install-base /tmp/x/install src
"""
from __future__ import annotations

import argparse
import ast
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import rclpy
import ros_domain
from apf_common.processes import Managed, ProcessGroup
from setuptools import find_packages  # type: ignore[import-untyped]

# Console scripts that run as ROS nodes: extra arguments so they can start on any machine
# (no camera, no serial port, no world file given), and the node name to wait for.
# ``{install}`` is replaced by the install base.
NODE_ARGS: dict[str, list[str]] = {
    'driver_node': ['--ros-args', '-p', 'port:=mock'],
    # autostart:=false: with autostart a camera that cannot be opened exits 1 (EXIT_FAILURE);
    # unconfigured, the lifecycle node starts and waits for a manager.
    'camera_node': ['--ros-args', '-p', 'device:=/nonexistent/video0', '-p', 'autostart:=false'],
    'mission_monitor': ['--ros-args', '-p', 'timeout_s:=600.0', '-p',
                        'world_file:={install}/apf_common/share/apf_common/worlds/fig4.yaml'],
}
NODE_NAMES: dict[str, str] = {'robot_container': 'planner_node'}
# Exit codes that are a clean stop on SIGTERM (mission_monitor: 1 = "the mission did not succeed").
SIGTERM_OK: dict[str, set[int]] = {'mission_monitor': {0, 1}}
START_TIMEOUT_S = 30.0  # a node must be in the graph this soon (imports, discovery) [s]
SETTLED_S = 0.5  # a node is up when its endpoints did not change for this long [s]
STOP_TIMEOUT_S = 10.0  # and gone this soon after SIGTERM [s]


def python_packages(pkg_dir: Path) -> list[Path]:
    """The top-level Python package directories of one ament_python package (``PKG/PKG``)."""
    return [d for d in pkg_dir.iterdir() if d.is_dir() and (d / '__init__.py').is_file()
            and d.name not in ('test', 'tests')]


def layout_errors(src: Path) -> list[str]:
    """Directories with ``.py`` files that ``find_packages`` would not install, one line each."""
    errors = []
    for setup_py in sorted(src.glob('*/setup.py')):
        pkg_dir = setup_py.parent
        tops = python_packages(pkg_dir)
        if not any(t.name == pkg_dir.name for t in tops):
            errors.append(f'{pkg_dir}: no Python package {pkg_dir.name}/ with an __init__.py')
        found = set(find_packages(str(pkg_dir), exclude=['test', 'test.*']))
        for top in tops:
            for d in sorted({p.parent for p in top.rglob('*.py')}):
                if '__pycache__' in d.parts:
                    continue
                name = '.'.join(d.relative_to(pkg_dir).parts)
                if name not in found:
                    errors.append(f'{d}: holds .py files but has no __init__.py, so a plain '
                                  f'colcon build does not install {name}: add {d}/__init__.py')
    return errors


def modules(pkg_dir: Path) -> list[str]:
    """Dotted names of every module of the package's Python packages (``__main__`` aside)."""
    out = []
    for top in python_packages(pkg_dir):
        for f in sorted(top.rglob('*.py')):
            parts = list(f.relative_to(pkg_dir).with_suffix('').parts)
            if parts[-1] == '__main__':
                continue
            if parts[-1] == '__init__':
                parts.pop()
            out.append('.'.join(parts))
    return out


def console_scripts(setup_py: Path) -> list[str]:
    """Names of the console scripts declared in ``setup.py``."""
    for node in ast.walk(ast.parse(setup_py.read_text())):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return [str(ast.literal_eval(e)).split('=')[0].strip()
                            for e in getattr(value, 'elts', [])]
    return []


_IMPORTER = '''
import importlib, json, sys, traceback
out = {}
for name in sys.argv[1:]:
    try:
        m = importlib.import_module(name)
        out[name] = ['ok', getattr(m, '__file__', '') or '']
    except BaseException as exc:
        out[name] = ['error', f'{type(exc).__name__}: {exc}']
print(json.dumps(out))
'''


def import_errors(install_base: Path, src: Path) -> list[str]:
    """Modules that do not import, or import from outside ``install_base``."""
    names = [m for s in sorted(src.glob('*/setup.py')) for m in modules(s.parent)]
    with tempfile.TemporaryDirectory() as cwd:  # never the source tree on sys.path
        p = subprocess.run([sys.executable, '-c', _IMPORTER, *names], capture_output=True,
                           text=True, cwd=cwd, timeout=300, check=False)
    try:
        result = json.loads(p.stdout.strip().splitlines()[-1])
    except (json.JSONDecodeError, IndexError):
        return [f'the import check itself failed (exit {p.returncode}): {p.stderr[-2000:]}']
    errors = []
    base = str(install_base.resolve())
    for name, (status, detail) in result.items():
        if status != 'ok':
            errors.append(f'import {name}: {detail}')
        elif detail and not os.path.realpath(detail).startswith(base):
            errors.append(f'import {name}: came from {detail}, not from {base} (the source tree '
                          'or another install leaks into sys.path)')
    print(f'install_check: {len(result)} modules imported from {base}')
    return errors


@dataclass
class _Started:
    exe: str
    path: Path
    proc: Managed


def _has_traceback(text: str) -> bool:
    return 'Traceback (most recent call last)' in text


class _GraphProbe:
    """A node that only watches the ROS graph (discovery runs in the middleware's threads)."""

    def __init__(self, domain_id: int) -> None:
        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, domain_id=domain_id)
        self._node = rclpy.create_node('install_check_probe', context=self._ctx)

    def names(self) -> set[str]:
        """Node names in the graph now."""
        return set(self._node.get_node_names())

    def endpoints(self, name: str) -> int:
        """How many publishers, subscriptions and services node ``name`` (root namespace) has."""
        n = self._node
        try:
            return (len(n.get_publisher_names_and_types_by_node(name, '/'))
                    + len(n.get_subscriber_names_and_types_by_node(name, '/'))
                    + len(n.get_service_names_and_types_by_node(name, '/')))
        except Exception:  # the node left the graph between the calls
            return -1

    def close(self) -> None:
        """Leave the graph."""
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._ctx)


def script_errors(install_base: Path, src: Path, log_dir: Path) -> list[str]:
    """Start every console script: ``--help`` exits 0, or the node starts and stops cleanly."""
    errors: list[str] = []
    reservation = ros_domain.reserve()
    env = dict(os.environ, ROS_DOMAIN_ID=str(reservation.domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    cwd = tempfile.gettempdir()  # never the source tree
    started: list[_Started] = []
    try:
        with ProcessGroup(env, log_dir) as group:
            for setup_py in sorted(src.glob('*/setup.py')):
                pkg = setup_py.parent.name
                if (setup_py.parent / pkg / '__main__.py').is_file():
                    p = subprocess.run([sys.executable, '-m', pkg, '--help'], capture_output=True,
                                       text=True, env=env, timeout=60, check=False, cwd=cwd)
                    if p.returncode != 0:
                        errors.append(f'python -m {pkg} --help: exit {p.returncode}: '
                                      f'{(p.stderr or p.stdout)[-500:]}')
                for exe in console_scripts(setup_py):
                    path = install_base / pkg / 'lib' / pkg / exe
                    if not os.access(path, os.X_OK):
                        errors.append(f'{pkg}: console script {exe} not installed at {path}')
                        continue
                    args = [a.replace('{install}', str(install_base))
                            for a in NODE_ARGS.get(exe, [])]
                    proc = group.start([path, '--help', *args], f'{pkg}.{exe}', cwd=cwd)
                    started.append(_Started(exe, path, proc))
            errors += _judge(group, started, reservation.domain_id)
    finally:
        reservation.release()
    return errors


def _wait_up(started: list[_Started], domain_id: int) -> tuple[list[_Started], list[str]]:
    """Each script exits (``--help``) or its node is up; (the nodes, the errors)."""
    errors: list[str] = []
    pending = {s.exe: s for s in started}
    deadline = time.monotonic() + START_TIMEOUT_S
    nodes: list[_Started] = []
    seen: dict[str, tuple[int, float]] = {}  # exe -> (endpoint count, since when)
    probe = _GraphProbe(domain_id)
    while pending and time.monotonic() < deadline:
        time.sleep(0.1)  # polling the graph and the exits; the deadline bounds the wait
        graph = probe.names()
        now = time.monotonic()
        for exe, s in list(pending.items()):
            rc = s.proc.returncode
            name = NODE_NAMES.get(exe, exe)
            if rc is not None:
                del pending[exe]
                text = s.proc.output()
                if rc != 0 or _has_traceback(text):
                    errors.append(f'{s.path} --help: exit {rc}: {text[-800:]}')
            elif name in graph:
                # Up = in the graph and done creating its publishers, subscriptions, services.
                count = probe.endpoints(name)
                last = seen.get(exe)
                if last is None or last[0] != count:
                    seen[exe] = (count, now)
                elif now - last[1] >= SETTLED_S:
                    del pending[exe]
                    nodes.append(s)
    probe.close()
    for exe, s in pending.items():
        errors.append(f'{s.path}: neither exited on --help nor appeared in the ROS graph as '
                      f'{NODE_NAMES.get(exe, exe)!r} within {START_TIMEOUT_S} s: '
                      f'{s.proc.output()[-800:]}')
    return nodes, errors


def _judge(group: ProcessGroup, started: list[_Started], domain_id: int) -> list[str]:
    """Wait until each script exited (help) or its node is up; then SIGTERM the nodes."""
    nodes, errors = _wait_up(started, domain_id)
    codes = group.stop_many([s.proc for s in nodes], signal.SIGTERM, STOP_TIMEOUT_S)
    for s in nodes:
        rc, text = codes[s.proc.name], s.proc.output()
        if rc == -signal.SIGKILL:
            errors.append(f'{s.path}: still running {STOP_TIMEOUT_S} s after SIGTERM')
        elif rc not in SIGTERM_OK.get(s.exe, {0}) or _has_traceback(text):
            errors.append(f'{s.path}: started, then exit {rc} on SIGTERM: {text[-800:]}')
    print(f'install_check: {len(started)} console scripts started ({len(nodes)} nodes, '
          f'{len(started) - len(nodes)} with --help)')
    return errors


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``layout SRC`` or ``smoke --install-base DIR SRC``; exit 1 on any defect."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest='cmd', required=True)
    lay = sub.add_parser('layout', help='every package directory is found by find_packages')
    lay.add_argument('src', type=Path)
    smoke = sub.add_parser('smoke', help='import every module, start every console script')
    smoke.add_argument('--install-base', type=Path, required=True)
    smoke.add_argument('--log-dir', type=Path, default=None)
    smoke.add_argument('src', type=Path)
    ns = ap.parse_args(argv)
    if ns.cmd == 'layout':
        errors = layout_errors(ns.src)
    else:
        log_dir = ns.log_dir or Path(tempfile.mkdtemp(prefix='apf-install-check-'))
        log_dir.mkdir(parents=True, exist_ok=True)
        errors = import_errors(ns.install_base, ns.src)
        errors += script_errors(ns.install_base, ns.src, log_dir)
    for e in errors:
        print(f'install_check: error: {e}', file=sys.stderr)
    if not errors:
        print(f'install_check: {ns.cmd}: OK')
    return 1 if errors else 0


if __name__ == '__main__':
    sys.exit(main())
