"""One home for background processes: only :mod:`apf_common.processes` starts and stops them.

Scans the repository's Python files under ``src/``, ``tools/`` and ``test/`` (not ``build/``,
``install/``, ``log/``, ``.venv``) and fails, naming file:line, for a call that starts or stops a
background process its own way: ``Popen(...)``, ``os.killpg(...)``, ``.terminate()``,
``.kill()``, ``.send_signal(...)``, ``asyncio.create_subprocess_*``. The harness has them all:
``ProcessGroup.start``/``start_coprocess``, ``Managed.signal``, ``ProcessGroup.stop``/``stop_all``.
``subprocess.run`` (a foreground command that ends) is not such a call.
"""
from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
HARNESS = 'src/apf_common/apf_common/processes.py'
SCANNED = ('src', 'tools', 'test')
SKIPPED_DIRS = {'build', 'install', 'log', '.venv', '__pycache__'}

# (file, call) still allowed. Keep it short; an entry nothing matches any more fails the test.
ALLOWED: set[tuple[str, str]] = set()  # (file, call) pairs allowed outside the harness: none


def call_kind(call: ast.Call) -> str | None:
    """What process-handling call ``call`` is, or None."""
    func = call.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, 'id', None)
    if name == 'Popen':
        return 'subprocess.Popen'
    if name == 'killpg':
        return 'os.killpg'
    if name in ('create_subprocess_exec', 'create_subprocess_shell'):
        return f'asyncio.{name}'
    if isinstance(func, ast.Attribute):
        if name in ('terminate', 'kill') and not call.args and not call.keywords:
            return f'.{name}()'
        if name == 'send_signal':
            return '.send_signal()'
    return None


def offences(source: str, rel: str) -> list[tuple[str, int, str]]:
    """(file, line, call) of every process-handling call in ``source`` (the file ``rel``)."""
    try:
        tree = ast.parse(source, rel)
    except SyntaxError as e:
        return [(rel, e.lineno or 0, 'cannot parse')]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            kind = call_kind(node)
            if kind is not None:
                found.append((rel, node.lineno, kind))
    return sorted(found)


def python_files(root: Path) -> list[Path]:
    out = []
    for top in SCANNED:
        for d, dirs, files in os.walk(root / top):
            dirs[:] = sorted(x for x in dirs if x not in SKIPPED_DIRS)
            out += [Path(d) / f for f in sorted(files) if f.endswith('.py')]
    return out


def repo_root() -> Path:
    if not (REPO / HARNESS).is_file() or not all((REPO / d).is_dir() for d in SCANNED):
        pytest.skip(f'not in the source tree (no {HARNESS} under {REPO}): nothing to scan')
    return REPO


def test_the_scan_finds_every_way_of_handling_a_process() -> None:
    src = ('import os, subprocess, asyncio\nfrom subprocess import Popen\n'
           'p = subprocess.Popen(["x"])\nq = Popen(["y"])\nos.killpg(p.pid, 9)\n'
           'p.terminate()\np.kill()\np.send_signal(2)\n'
           'asyncio.create_subprocess_exec("z")\n'
           'subprocess.run(["ok"], check=True)\nos.kill(1, 0)\nx: subprocess.Popen[bytes]\n'
           's = "subprocess.Popen(" # p.kill()\n')
    assert [(line, kind) for _, line, kind in offences(src, 'f.py')] == [
        (3, 'subprocess.Popen'), (4, 'subprocess.Popen'), (5, 'os.killpg'), (6, '.terminate()'),
        (7, '.kill()'), (8, '.send_signal()'), (9, 'asyncio.create_subprocess_exec')]


def test_only_the_harness_starts_and_stops_processes() -> None:
    root = repo_root()
    files = python_files(root)
    assert any(f.name == 'processes.py' for f in files), 'the scan missed the harness itself'
    found = []
    for path in files:
        rel = path.relative_to(root).as_posix()
        if rel != HARNESS:
            found += offences(path.read_text(errors='replace'), rel)
    bad = [f'{rel}:{line}: {kind}' for rel, line, kind in found if (rel, kind) not in ALLOWED]
    assert not bad, ('processes started or stopped outside apf_common.processes (use '
                     'ProcessGroup.start/start_coprocess, Managed.signal, ProcessGroup.stop):\n'
                     + '\n'.join(bad))
    stale = ALLOWED - {(rel, kind) for rel, _, kind in found}
    assert not stale, f'allow-list entries that match nothing any more (remove them): {stale}'
