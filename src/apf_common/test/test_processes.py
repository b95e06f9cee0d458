"""The process harness: following output, waiting for a line, giving up when a process exits."""
from __future__ import annotations

import io
import sys
import time
from pathlib import Path

import pytest
from apf_common.processes import ProcessGroup, WaitTimeoutError


def py(code: str) -> list[str]:
    return [sys.executable, '-c', code]


def test_lines_since_reads_only_new_complete_lines(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        proc = group.start(py('import sys, time\n'
                              'print("one"); print("two"); sys.stdout.write("thr")\n'
                              'sys.stdout.flush(); time.sleep(0.5); print("ee")'), 'talker')
        group.wait_for(lambda: 'thr' in proc.output(), 20.0, 'the partial line')
        lines, cursor = proc.lines_since()
        assert lines == ['one', 'two']  # "thr" is not complete yet
        group.wait_exit(proc, 20.0)
        rest, end = proc.lines_since(cursor)
        assert rest == ['three']
        assert proc.lines_since(end) == ([], end)
        assert proc.lines_since()[0] == ['one', 'two', 'three']


def test_lines_since_without_a_log_file() -> None:
    with ProcessGroup(relay=io.StringIO()) as group:
        proc = group.start(py('print("a"); print("b")'), 'talker')
        group.wait_exit(proc, 20.0)
        assert proc.relay is not None
        proc.relay.join(5.0)
        lines, cursor = proc.lines_since()
        assert lines == ['a', 'b']
        assert proc.lines_since(cursor) == ([], cursor)


def test_wait_for_line_returns_the_first_matching_line(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        proc = group.start(py('import time\nprint("starting"); time.sleep(0.3)\n'
                              'print("port /dev/pts/9"); print("port /dev/pts/10")\n'
                              'time.sleep(30)'), 'server')
        line = group.wait_for_line(proc, lambda s: s.startswith('port '), 20.0, 'the port')
        assert line == 'port /dev/pts/9'


def test_wait_for_line_gives_up_at_once_when_the_process_exits(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        proc = group.start(py('import sys\nprint("no port here"); sys.exit(3)'), 'server')
        t0 = time.monotonic()
        with pytest.raises(WaitTimeoutError, match=r'server exited \(rc=3\) while waiting for '
                                                   r'the port[\s\S]*no port here'):
            group.wait_for_line(proc, lambda s: s.startswith('port '), 60.0, 'the port')
        assert time.monotonic() - t0 < 30.0


def test_wait_for_line_accepts_a_line_printed_just_before_exit(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        proc = group.start(py('print("port 5")'), 'server')
        group.wait_exit(proc, 20.0)
        assert group.wait_for_line(proc, lambda s: s.startswith('port'), 5.0, 'p') == 'port 5'


def test_wait_for_line_times_out_with_the_logs(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        proc = group.start(py('import time\nprint("still booting", flush=True)\n'
                              'time.sleep(30)'), 'server')
        group.wait_for(lambda: 'booting' in proc.output(), 20.0, 'the first line')
        with pytest.raises(WaitTimeoutError, match=r'timed out after 0.3 s waiting for the port'
                                                   r'[\s\S]*still booting'):
            group.wait_for_line(proc, lambda s: s.startswith('port '), 0.3, 'the port')


def test_wait_for_needs_ends_the_wait_when_a_needed_process_exits(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        dies = group.start(py('raise SystemExit(2)'), 'dies')
        t0 = time.monotonic()
        with pytest.raises(WaitTimeoutError, match=r'dies exited \(rc=2\)'):
            group.wait_for(lambda: False, 60.0, 'never', needs=[dies])
        assert time.monotonic() - t0 < 30.0
        group.wait_for(lambda: True, 1.0, 'at once', needs=[dies])  # holds: no error


# --- coprocesses: one line in, one line out ---------------------------------------------------
UPPER = ('import sys\n'
         'print("upper up", file=sys.stderr)\n'
         'for line in sys.stdin:\n'
         '    line = line.rstrip("\\n")\n'
         '    if line == "die":\n'
         '        print("dying on request", file=sys.stderr); sys.exit(3)\n'
         '    if line == "mute":\n'
         '        continue\n'
         '    print(line.upper())\n'
         'print("upper saw the end of its input", file=sys.stderr)')


def test_coprocess_answers_one_line_per_request(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        upper = group.start_coprocess(py(UPPER), 'upper')
        assert upper.request('abc') == 'ABC'
        assert upper.request('') == ''
        assert upper.request('x' * 200_000) == 'X' * 200_000  # more than a pipe holds
        assert [upper.request(f'n{i}') for i in range(50)] == [f'N{i}' for i in range(50)]
        assert upper.close(20.0) == 0
        # its stderr is its log; its stdout is the replies only
        group.wait_for(lambda: 'end of its input' in upper.output(), 20.0, 'the last line')
        assert (tmp_path / 'upper.log').read_text().splitlines() == [
            'upper up', 'upper saw the end of its input']
        with pytest.raises(ValueError, match='one line'):
            upper.request('two\nlines')


def test_coprocess_exit_raises_at_once_with_its_stderr() -> None:
    with ProcessGroup() as group:  # no log directory: its stderr is kept in memory
        upper = group.start_coprocess(py(UPPER), 'upper')
        assert upper.request('ok') == 'OK'
        t0 = time.monotonic()
        with pytest.raises(WaitTimeoutError, match=r"upper exited \(rc=3\) while waiting for the "
                                                   r"reply of upper to 'die'[\s\S]*dying on "
                                                   r"request"):
            upper.request('die', timeout_s=60.0)
        assert time.monotonic() - t0 < 30.0
        with pytest.raises(WaitTimeoutError, match=r'out of step since: upper exited'):
            upper.request('again', timeout_s=60.0)
        assert not upper.alive()


def test_coprocess_that_does_not_answer_times_out(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        upper = group.start_coprocess(py(UPPER), 'upper')
        group.wait_for(lambda: 'upper up' in upper.output(), 20.0, 'its first line')
        with pytest.raises(WaitTimeoutError, match=r"timed out after 0.3 s waiting for the reply "
                                                   r"of upper to 'mute'[\s\S]*upper up"):
            upper.request('mute', timeout_s=0.3)
        # a late reply would now answer the wrong request: every later one fails
        with pytest.raises(WaitTimeoutError, match='out of step'):
            upper.request('abc')
        assert upper.alive()
    assert not upper.alive()  # the group stopped it


def test_coprocess_that_does_not_read_times_out_writing(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        sleeper = group.start_coprocess(py('import time\ntime.sleep(60)'), 'sleeper')
        t0 = time.monotonic()
        with pytest.raises(WaitTimeoutError, match=r'timed out after 0.5 s: sleeper did not '
                                                   r'read'):
            sleeper.request('x' * 4_000_000, timeout_s=0.5)
        assert time.monotonic() - t0 < 30.0
        with pytest.raises(WaitTimeoutError, match=r'still running 0.2 s after the end of its '
                                                   r'input'):
            sleeper.close(0.2)
        codes = group.stop_all()
    assert codes['sleeper'] < 0 and not sleeper.alive()


def test_coprocess_missing_executable_raises_oserror(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group, pytest.raises(OSError):
        group.start_coprocess([tmp_path / 'no_such_program'], 'missing')


def test_wait_any_exit_returns_the_first_of_the_given_processes_to_end(tmp_path: Path) -> None:
    with ProcessGroup(log_dir=tmp_path) as group:
        slow = group.start(py('import time\ntime.sleep(60)'), 'slow')
        quick = group.start(py('import time\ntime.sleep(0.3)'), 'quick')
        t0 = time.monotonic()
        assert group.wait_any_exit([slow, quick]) is quick
        assert time.monotonic() - t0 < 30.0 and slow.alive()
        assert group.wait_any_exit() is quick          # already ended: at once
        with pytest.raises(ValueError, match='no processes'):
            group.wait_any_exit([])
