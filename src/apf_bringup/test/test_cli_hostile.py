"""Hostile input to ``python -m apf_bringup.plot``: one line on stderr, exit 2, no traceback."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from apf_common.world import find_world

PROG = 'python -m apf_bringup.plot'

FORCE = {'t_s': 0.5, 'x': 0.4, 'y': 0.3, 'attractive': [1.0, 0.5], 'repulsive': [-0.1, 0.0],
         'total': [0.9, 0.5], 'state': 'MOVING'}
GOOD_TRACK = {
    'path': [{'t_s': 0.0, 'x': 0.3, 'y': 0.25, 'yaw': 0.4, 'world_t': 0.0},
             {'t_s': 1.0, 'x': 0.6, 'y': 0.4, 'yaw': 0.4, 'world_t': 1.0}],
    'forces': [FORCE],
}
GOOD_SUMMARY = {'outcome': 'REACHED', 'method': 'robust', 'world': 'fig10', 'time_s': 1.0,
                'path_length_m': 0.35, 'min_clearance_m': 0.2}


def run_plot(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'apf_bringup.plot', *args],
                          capture_output=True, text=True, timeout=60, check=False, cwd=cwd)


def run_dir(root: Path, name: str, track: object = GOOD_TRACK, summary: object = GOOD_SUMMARY,
            raw_track: bytes | None = None) -> Path:
    d = root / name
    d.mkdir()
    (d / 'track.json').write_bytes(raw_track if raw_track is not None
                                   else json.dumps(track).encode())
    if summary is not None:
        (d / 'summary.json').write_text(json.dumps(summary))
    return d


@pytest.fixture(scope='module')
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp('plot')
    binary = root / 'binary.bin'
    binary.write_bytes(bytes(range(256)) * 16)
    bad_path = {**GOOD_TRACK, 'path': [{'x': 'a', 'y': 0.0, 'yaw': 0.0}]}
    no_state = {**GOOD_TRACK, 'forces': [{k: v for k, v in FORCE.items() if k != 'state'}]}
    return {
        'root': root, 'binary': binary, 'world': find_world('fig10'), 'good': run_dir(root, 'good'),
        'no_summary': run_dir(root, 'no_summary', summary=None),
        'binary_track': run_dir(root, 'binary_track', raw_track=bytes(range(256))),
        'text_track': run_dir(root, 'text_track', raw_track=b'path: [1, 2]\n'),
        'list_track': run_dir(root, 'list_track', track=[1, 2]),
        'deep_track': run_dir(root, 'deep_track', raw_track=b'[' * 100_000),
        'bad_path': run_dir(root, 'bad_path', track=bad_path),
        'no_state': run_dir(root, 'no_state', track=no_state),
        'bad_objects': run_dir(root, 'bad_objects', track={**GOOD_TRACK, 'objects': [
            {'kind': 'obstacle', 'path': [[0.0, 'x']]}]}),
        'list_summary': run_dir(root, 'list_summary', summary=['REACHED']),
    }


@pytest.mark.parametrize(('args', 'match'), [
    (['{binary}', '/nonexistent_run'], 'world file {binary}: binary content'),
    (['{binary}', '{good}'], 'binary content'),
    (['{root}/missing.yaml', '{good}'], 'cannot read world file'),
    (['{root}', '{good}'], 'Is a directory'),
    (['{world}', '/nonexistent_run'], '/nonexistent_run/track.json: No such file or directory'),
    (['{world}', '{binary}'], 'Not a directory'),
    (['{world}', '{no_summary}'], 'summary.json: No such file or directory'),
    (['{world}', '{binary_track}'], 'not UTF-8 text (binary file?)'),
    (['{world}', '{text_track}'], 'not JSON'),
    (['{world}', '{list_track}'], 'expected a JSON object at the top level, got list'),
    (['{world}', '{deep_track}'], 'nested too deeply'),
    (['{world}', '{bad_path}'], "path[0].x: expected a finite number, got 'a'"),
    (['{world}', '{no_state}'], 'forces[0].state: expected a string'),
    (['{world}', '{bad_objects}'], 'objects[0].path must be a list of [t, x, y] numbers'),
    (['{world}', '{list_summary}'], 'summary file'),
    (['{world}', '{good}', '--out', '/nonexistent_dir/x.png'], "'/nonexistent_dir' does not"),
    (['{world}', '{good}', '--out', '/proc/x/y.png'], "directory '/proc/x' does not exist"),
    (['{world}', '{good}', '--out', '{root}'], 'is a directory, not a file'),
    (['{world}', '{good}', '--out', '{root}/run.xyz'], "Format 'xyz' is not supported"),
    (['{world}', '{good}', '--bogus'], 'unrecognized arguments: --bogus'),
    (['{world}'], 'the following arguments are required: run_dir'),
])
def test_plot_refuses_hostile_input_in_one_line(args: list[str], match: str,
                                               files: dict[str, Path]) -> None:
    res = run_plot([a.format(**files) for a in args], files['root'])
    both = res.stdout + res.stderr
    assert 'Traceback' not in both, both
    assert res.returncode == 2, both
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{PROG}: '), res.stderr
    assert match.format(**files) in res.stderr
    assert res.stdout == ''


def test_plot_draws_a_run_with_strict_json_nulls(files: dict[str, Path]) -> None:
    # mission_monitor writes a NaN force or time as null (strict JSON): no arrow, 'None' shown.
    track = {**GOOD_TRACK, 'forces': [FORCE, {**FORCE, 'attractive': [None, None],
                                              'total': [None, None]}]}
    d = run_dir(files['root'], 'nulls', track=track,
                summary={**GOOD_SUMMARY, 'time_s': None, 'min_clearance_m': None})
    res = run_plot([str(files['world']), str(d)], files['root'])
    assert res.returncode == 0, res.stderr
    assert (d / 'run.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
