"""The launch runner as a process: starts, relays, stops with SIGTERM, reports a dying process."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from apf_bringup.errors import LaunchFileError
from apf_bringup.substitutions import Context
from apf_common.processes import Managed, ProcessGroup

from apf_bringup.launch import parse_launch_arguments, resolve_launch_file

PY = sys.executable


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[ProcessGroup]:
    """The harness for the launch runner, its output in ``tmp_path/logs``; stops it after.

    ``own_groups=False``: a signal goes to the runner alone, as in these tests before, so they
    check that the runner itself passes SIGTERM / SIGINT on to its processes.
    """
    with ProcessGroup(log_dir=tmp_path / 'logs', own_groups=False) as group:
        yield group


def run_file(procs: ProcessGroup, tmp_path: Path, text: str, *args: str) -> Managed:
    f = tmp_path / 't.launch.yaml'
    f.write_text(text)
    return procs.start_launch([str(f), *args])


def wait_line(procs: ProcessGroup, proc: Managed, needle: str,
              timeout_s: float = 10.0) -> list[str]:
    """The runner's output lines up to the first with ``needle``; fails if it ends first."""
    procs.wait_for(lambda: needle in proc.output() or not proc.alive(), timeout_s,
                   f'{needle!r} from the launch runner')
    lines: list[str] = []
    for line in proc.output().splitlines(keepends=True):
        lines.append(line)
        if needle in line:
            return lines
    raise AssertionError(f'no {needle!r} in {lines}')


SLEEPERS = f"""
launch:
- arg: {{name: msg, default: hi}}
- executable:
    cmd: {PY} -c "import sys, time; print(sys.argv[1], flush=True); time.sleep(60)" $(var msg)
    name: a
- executable:
    cmd: {PY} -c "import time; time.sleep(60)"
    name: b
"""


def test_sigterm_stops_everything(procs: ProcessGroup, tmp_path: Path) -> None:
    proc = run_file(procs, tmp_path, SLEEPERS, 'msg:=hello')
    lines = wait_line(procs, proc, '[a] hello')
    pids = [int(line.split(' pid ')[1].split(':')[0]) for line in lines
            if line.startswith('[launch] started')]
    assert len(pids) == 2
    assert procs.stop(proc, signal.SIGTERM, timeout_s=10.0) == 0
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_dying_process_fails_the_launch(procs: ProcessGroup, tmp_path: Path) -> None:
    text = SLEEPERS + f'- executable:\n    cmd: {PY} -c "import sys; sys.exit(3)"\n    name: bad\n'
    proc = run_file(procs, tmp_path, text)
    procs.wait_exit(proc, 15.0)
    out = proc.output()
    assert proc.returncode == 1, out
    assert 'process bad' in out and 'died: exit status 3' in out
    assert 'required process bad died' in out


def test_clean_exit_ends_the_launch_with_zero(procs: ProcessGroup, tmp_path: Path) -> None:
    text = SLEEPERS + f'- executable:\n    cmd: {PY} -c "print(1)"\n    name: player\n'
    proc = run_file(procs, tmp_path, text)
    procs.wait_exit(proc, 15.0)
    out = proc.output()
    assert proc.returncode == 0, out
    assert 'process player' in out and 'finished: exit status 0' in out


def test_on_exit_continue_keeps_others(procs: ProcessGroup, tmp_path: Path) -> None:
    text = SLEEPERS + f'- executable:\n    cmd: {PY} -c "import sys; sys.exit(3)"\n    name: bad\n'
    proc = run_file(procs, tmp_path, text, '--on-exit', 'continue')
    wait_line(procs, proc, 'died: exit status 3')
    time.sleep(0.3)
    assert proc.alive()
    assert procs.stop(proc, signal.SIGINT, timeout_s=10.0) == 0


def test_errors_exit_2_with_message(procs: ProcessGroup, tmp_path: Path) -> None:
    proc = run_file(procs, tmp_path, 'launch:\n- include: {file: x}\n')
    procs.wait_exit(proc, 15.0)
    out = proc.output()
    assert proc.returncode == 2
    assert '`include` is not supported' in out


def test_print_mode(procs: ProcessGroup, tmp_path: Path) -> None:
    proc = run_file(procs, tmp_path, SLEEPERS, '--print')
    procs.wait_exit(proc, 15.0)
    out = proc.output()
    assert proc.returncode == 0
    assert out.splitlines()[0].startswith(f'a: {PY} -c')


def test_parse_launch_arguments() -> None:
    assert parse_launch_arguments(['a:=1', 'b:=x:=y', 'c:=']) == {'a': '1', 'b': 'x:=y', 'c': ''}
    with pytest.raises(LaunchFileError, match='NAME:=VALUE'):
        parse_launch_arguments(['a=1'])


def test_resolve_launch_file(tmp_path: Path) -> None:
    share = tmp_path / 'share'
    for pkg in ('apf_bringup', 'other'):
        (share.parent / pkg / 'share' / pkg / 'launch').mkdir(parents=True)
        (share.parent / pkg / 'share' / pkg / 'launch' / 'sim.launch.yaml').write_text('launch: []')
    ctx = Context(package_prefix=lambda p: str(tmp_path / p))
    sim = tmp_path / 'apf_bringup' / 'share' / 'apf_bringup' / 'launch' / 'sim.launch.yaml'
    assert resolve_launch_file(['sim', 'a:=1'], ctx) == (sim, ['a:=1'])
    assert resolve_launch_file(['sim.launch.yaml'], ctx) == (sim, [])
    other = tmp_path / 'other' / 'share' / 'other' / 'launch' / 'sim.launch.yaml'
    assert resolve_launch_file(['other', 'sim.launch.yaml', 'b:=2'], ctx) == (other, ['b:=2'])
    assert resolve_launch_file([str(other)], ctx) == (other, [])
    with pytest.raises(LaunchFileError, match="no launch file 'nope'"):
        resolve_launch_file(['nope'], ctx)
    with pytest.raises(LaunchFileError, match=r"'other' has no launch file 'x\.launch\.yaml'"):
        resolve_launch_file(['other', 'x.launch.yaml'], ctx)


@pytest.mark.parametrize('data', [b'\x00\x00binary', b'\xff\xfe\xfd', b'launch:\n- nod: {}\n'])
def test_hostile_launch_file_is_one_error_line(tmp_path: Path, data: bytes) -> None:
    f = tmp_path / 'bad.launch.yaml'
    f.write_bytes(data)
    p = subprocess.run([PY, '-m', 'apf_bringup.launch', str(f)], capture_output=True, text=True,
                       timeout=30, check=False)
    assert p.returncode == 2, p
    assert 'Traceback' not in p.stderr and p.stdout == ''
    assert len(p.stderr.strip().splitlines()) == 1 and p.stderr.startswith('error: '), p.stderr
