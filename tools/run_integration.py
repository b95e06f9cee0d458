"""Run the integration test files (``test/test_*.py``), each in its own pytest process, N at a time.

``python tools/run_integration.py [--jobs N] [FILE ...]`` (``make test`` calls it). One pytest
process per file: in-process rclpy state never leaks from one file into another, and a crash is
pinned to its file. Files run ``--jobs`` at a time (default ``APF_TEST_JOBS`` or 2): most of an
integration test is waiting on a launched mission in real time, not CPU, and every test process
holds its own ROS domain (``tools/ros_domain.py``), so files that run together never see each
other's topics. The longest files start first (durations of the previous run here, kept in
``--durations-file``, else the committed ``test/durations.json``; a file with neither counts as
the longest), so the lanes end together. A file that says ``APF_RUN_ALONE = True`` at module
level (a measurement that other load would change, e.g. a bag replayed in real time against
recorded commands) runs with no other file beside it, before the others.
Each file's output is printed whole when it ends, with its status and wall time; the exit status
is 1 if any file failed. A file still running after ``--file-timeout-s`` (30 min) is stopped
and fails, so a hung test cannot hang ``make test``. Processes are started and stopped by the
stack's harness (:mod:`apf_common.processes`): a signal to this runner stops every pytest still
running.
"""
from __future__ import annotations

import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from apf_common.processes import Managed, ProcessGroup

from apf_common import cli

REPO = Path(__file__).resolve().parents[1]


_ALONE = re.compile(r'^APF_RUN_ALONE\s*(:\s*\w+\s*)?=\s*True\b', re.M)


def runs_alone(path: Path) -> bool:
    """The file asks to run with no other file beside it (``APF_RUN_ALONE = True``)."""
    return bool(_ALONE.search(path.read_text(errors='replace')))


def order(files: list[Path], durations: dict[str, float]) -> list[Path]:
    """Files that run alone first, then the longest first (previous durations; unknown first)."""
    return sorted(files, key=lambda f: (not runs_alone(f), -durations.get(f.name, float('inf')),
                                        f.name))


def load_durations(path: Path) -> dict[str, float]:
    """The previous run's wall time per file name; {} when missing or unreadable."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {str(k): float(v) for k, v in data.items() if not str(k).startswith('_')
            if isinstance(v, int | float) and v >= 0.0}


def run(files: list[Path], jobs: int, durations_file: Path, pytest_args: list[str],
        keep_dir: Path, *, file_timeout_s: float = 1800.0) -> int:
    """Run every file; print each one's output when it ends; 0 when all passed, else 1."""
    keep_dir.mkdir(parents=True, exist_ok=True)
    durations = load_durations(REPO / 'test' / 'durations.json')
    durations.update(load_durations(durations_file))
    queue = order(files, durations)
    failed: list[str] = []
    started: dict[str, float] = {}
    timed_out: set[str] = set()
    t_all = time.monotonic()
    with tempfile.TemporaryDirectory(prefix='apf-integration-') as tmp, \
            ProcessGroup(log_dir=Path(tmp)) as group:
        running: list[tuple[Path, Managed]] = []
        while queue or running:
            while queue and len(running) < jobs:
                if running and (runs_alone(queue[0]) or any(runs_alone(f) for f, _ in running)):
                    break   # a file that runs alone waits for an empty machine, and holds it
                f = queue.pop(0)
                # Each file's temporary files (every process's log) are kept in
                # log/integration/<file>/ until its next run, to read after a failure.
                cmd = [sys.executable, '-m', 'pytest', str(f), '-q', '-p', 'no:cacheprovider',
                       '--durations=5', f'--basetemp={keep_dir / f.stem}', *pytest_args]
                proc = group.start(cmd, f.stem, cwd=REPO)
                started[f.name] = time.monotonic()
                running.append((f, proc))
            group.wait_any_exit([p for _, p in running], poll_s=0.2, timeout_s=5.0)
            for f, p in running:
                if p.alive() and time.monotonic() - started[f.name] > file_timeout_s:
                    # a hung file must not hang make test: stopped, reported, failed
                    group.stop(p)
                    timed_out.add(f.name)
            for f, p in [(f, p) for f, p in running if not p.alive()]:
                running.remove((f, p))
                wall = time.monotonic() - started[f.name]
                rc = p.returncode
                if rc == 0:   # a file that failed early says nothing about how long it takes
                    durations[f.name] = round(wall, 1)
                status = 'passed' if rc == 0 else \
                    f'FAILED (stopped after {file_timeout_s:.0f} s)' if f.name in timed_out \
                    else f'FAILED (exit {rc})'
                print(f'-- {f.relative_to(REPO) if f.is_relative_to(REPO) else f}: {status}, '
                      f'{wall:.0f} s', flush=True)
                print(p.output(), end='', flush=True)
                if rc != 0:
                    failed.append(str(f))
    try:
        durations_file.parent.mkdir(parents=True, exist_ok=True)
        names = {f.name for f in files}
        durations_file.write_text(json.dumps({k: v for k, v in durations.items() if k in names},
                                             indent=1, sort_keys=True) + '\n')
    except OSError as exc:
        print(f'run_integration: durations not saved: {exc}', file=sys.stderr)
    print(f'-- integration tests: {len(files)} files, {jobs} at a time, '
          f'{time.monotonic() - t_all:.0f} s', flush=True)
    if failed:
        print(f'== FAILED integration test files: {" ".join(failed)}', file=sys.stderr)
        return 1
    return 0


@cli.guard_main('run_integration.py')
def main(argv: list[str] | None = None) -> int:
    """Command line; see the module docstring."""
    p = cli.Parser(prog='run_integration.py', description=__doc__.split('\n\n')[0])
    p.add_argument('files', nargs='*', type=Path,
                   help='test files (default: test/test_*.py of the repository)')
    p.add_argument('--jobs', type=cli.int_in(1, 16), default=os.environ.get('APF_TEST_JOBS', '2'),
                   help='files run at the same time (default APF_TEST_JOBS or 2)')
    p.add_argument('--durations-file', type=Path,
                   default=REPO / 'log' / 'integration_durations.json',
                   help="previous run's wall time per file (read and rewritten)")
    p.add_argument('--keep-dir', type=Path, default=REPO / 'log' / 'integration',
                   help="where each file's temporary files and process logs are kept "
                        '(<dir>/<file>/, replaced by its next run)')
    p.add_argument('--file-timeout-s', type=cli.float_in(1.0, 86400.0), default=1800.0,
                   help='a file still running after this is stopped and fails [s]')
    p.add_argument('--pytest-arg', action='append', default=[], metavar='ARG',
                   help='one more argument for every pytest (repeatable)')
    a = p.parse_args(argv)
    files = [f.resolve() for f in a.files] or sorted((REPO / 'test').glob('test_*.py'))
    for f in files:
        if not f.is_file():
            p.error(f'no such test file: {f}')
    return run(files, a.jobs, a.durations_file, a.pytest_arg, a.keep_dir,
               file_timeout_s=a.file_timeout_s)


if __name__ == '__main__':
    sys.exit(main())
