"""tools/run_integration.py: every file runs, N at a time; one that runs alone runs alone."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import run_integration as ri

RUNNER = Path(ri.__file__)

BODY = '''
import json, os, time
from pathlib import Path
{alone}
def test_it(tmp_path):
    (tmp_path / 'process.log').write_text('kept')
    out = Path({log!r})
    t0 = time.monotonic()
    time.sleep({sleep})
    with out.open('a') as f:
        f.write(json.dumps([{name!r}, t0, time.monotonic()]) + '\\n')
    assert {ok}
'''


def make(tmp: Path, name: str, *, sleep: float = 0.4, alone: bool = False,
         ok: bool = True) -> Path:
    f = tmp / f'test_{name}.py'
    f.write_text(BODY.format(alone='APF_RUN_ALONE = True' if alone else '', log=str(tmp / 'runs'),
                             sleep=sleep, name=name, ok=ok))
    return f


def run(tmp: Path, files: list[Path], jobs: int = 2, *extra: str,
        ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(RUNNER), '--jobs', str(jobs), *extra,
                           '--durations-file', str(tmp / 'durations.json'),
                           '--keep-dir', str(tmp / 'keep'), *map(str, files)],
                          check=False, capture_output=True, text=True, timeout=120,
                          cwd=tmp)


def intervals(tmp: Path) -> dict[str, tuple[float, float]]:
    rows = [json.loads(line) for line in (tmp / 'runs').read_text().splitlines()]
    return {n: (a, b) for n, a, b in rows}


def test_files_run_in_parallel_and_one_that_runs_alone_has_the_machine(tmp_path: Path) -> None:
    files = [make(tmp_path, 'a'), make(tmp_path, 'b'), make(tmp_path, 'c'),
             make(tmp_path, 'solo', alone=True)]
    r = run(tmp_path, files)
    assert r.returncode == 0, r.stdout + r.stderr
    iv = intervals(tmp_path)
    assert set(iv) == {'a', 'b', 'c', 'solo'}
    s0, s1 = iv['solo']
    for n in 'abc':
        a0, a1 = iv[n]
        assert a1 <= s0 or a0 >= s1, f'{n} overlapped the file that runs alone: {iv}'
    # two of a, b, c overlapped (2 jobs): the lanes are used
    pairs = [(x, y) for x in 'abc' for y in 'abc' if x < y]
    assert any(iv[x][0] < iv[y][1] and iv[y][0] < iv[x][1] for x, y in pairs), iv
    durations = json.loads((tmp_path / 'durations.json').read_text())
    assert set(durations) == {f.name for f in files}
    kept = list((tmp_path / 'keep' / 'test_a').rglob('process.log'))  # its tmp_path is kept
    assert kept and kept[0].read_text() == 'kept'
    assert '-- ' in r.stdout and 'passed' in r.stdout


def test_a_failing_file_fails_the_run_and_the_others_still_run(tmp_path: Path) -> None:
    files = [make(tmp_path, 'bad', ok=False), make(tmp_path, 'good1'), make(tmp_path, 'good2')]
    r = run(tmp_path, files, jobs=1)
    assert r.returncode == 1
    assert set(intervals(tmp_path)) == {'bad', 'good1', 'good2'}
    assert 'FAILED integration test files' in r.stderr and 'test_bad.py' in r.stderr
    assert 'test_bad.py: FAILED' in r.stdout


def test_a_hung_file_is_stopped_and_fails_and_the_others_still_run(tmp_path: Path) -> None:
    files = [make(tmp_path, 'hung', sleep=600.0), make(tmp_path, 'fine')]
    t0 = time.monotonic()
    r = run(tmp_path, files, 2, '--file-timeout-s', '3')
    assert time.monotonic() - t0 < 60.0
    assert r.returncode == 1
    assert 'test_hung.py: FAILED (stopped after 3 s)' in r.stdout, r.stdout
    assert set(intervals(tmp_path)) == {'fine'}


def test_order_alone_first_then_longest_first_unknown_first() -> None:
    here = Path(__file__).resolve().parent
    solo = here / 'test_bag_regression.py'      # says APF_RUN_ALONE = True
    assert ri.runs_alone(solo) and not ri.runs_alone(Path(__file__))
    a, b, c = here / 'test_sim_missions.py', here / 'test_view_token.py', Path(__file__)
    got = ri.order([b, c, a, solo], {a.name: 100.0, b.name: 5.0})
    assert got == [solo, c, a, b]


def test_bad_arguments_are_one_line_and_status_2(tmp_path: Path) -> None:
    for args in (['--jobs', '0'], [str(tmp_path / 'missing.py')], ['--jobs', 'x']):
        r = subprocess.run([sys.executable, str(RUNNER), *args], check=False,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, (args, r.stderr)
        assert 'Traceback' not in r.stderr and len(r.stderr.strip().splitlines()) == 1
