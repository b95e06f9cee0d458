"""The launch runner as a process: starts, relays, stops with SIGTERM, reports a dying process."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from apf_bringup.errors import LaunchFileError
from apf_bringup.substitutions import Context

from apf_bringup.launch import parse_launch_arguments, resolve_launch_file

PY = sys.executable


def run_file(tmp_path: Path, text: str, *args: str) -> subprocess.Popen[str]:
    f = tmp_path / 't.launch.yaml'
    f.write_text(text)
    return subprocess.Popen([PY, '-m', 'apf_bringup.launch', str(f), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_line(proc: subprocess.Popen[str], needle: str, timeout_s: float = 10.0) -> list[str]:
    assert proc.stdout is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if needle in line:
            return lines
    proc.kill()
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


def test_sigterm_stops_everything(tmp_path: Path) -> None:
    proc = run_file(tmp_path, SLEEPERS, 'msg:=hello')
    try:
        lines = wait_line(proc, '[a] hello')
        pids = [int(line.split(' pid ')[1].split(':')[0]) for line in lines
                if line.startswith('[launch] started')]
        assert len(pids) == 2
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
        for pid in pids:
            with pytest.raises(ProcessLookupError):
                os.kill(pid, 0)
    finally:
        proc.kill()


def test_dying_process_fails_the_launch(tmp_path: Path) -> None:
    text = SLEEPERS + f'- executable:\n    cmd: {PY} -c "import sys; sys.exit(3)"\n    name: bad\n'
    proc = run_file(tmp_path, text)
    try:
        out, _ = proc.communicate(timeout=15)
    finally:
        proc.kill()
    assert proc.returncode == 1, out
    assert 'process bad' in out and 'died: exit status 3' in out
    assert 'required process bad died' in out


def test_clean_exit_ends_the_launch_with_zero(tmp_path: Path) -> None:
    text = SLEEPERS + f'- executable:\n    cmd: {PY} -c "print(1)"\n    name: player\n'
    proc = run_file(tmp_path, text)
    try:
        out, _ = proc.communicate(timeout=15)
    finally:
        proc.kill()
    assert proc.returncode == 0, out
    assert 'process player' in out and 'finished: exit status 0' in out


def test_on_exit_continue_keeps_others(tmp_path: Path) -> None:
    text = SLEEPERS + f'- executable:\n    cmd: {PY} -c "import sys; sys.exit(3)"\n    name: bad\n'
    proc = run_file(tmp_path, text, '--on-exit', 'continue')
    try:
        wait_line(proc, 'died: exit status 3')
        time.sleep(0.3)
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
    finally:
        proc.kill()


def test_errors_exit_2_with_message(tmp_path: Path) -> None:
    proc = run_file(tmp_path, 'launch:\n- include: {file: x}\n')
    out, _ = proc.communicate(timeout=15)
    assert proc.returncode == 2
    assert '`include` is not supported' in out


def test_print_mode(tmp_path: Path) -> None:
    proc = run_file(tmp_path, SLEEPERS, '--print')
    out, _ = proc.communicate(timeout=15)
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
