"""Hostile input to every apf_planner_ros command-line tool: one line, exit 2, no traceback.

Each case is refused before any scene, tick or run starts, in a separate process.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCENARIOS = Path(__file__).resolve().parents[1] / 'scenarios'
TICK = 'apf_planner_ros.planner.bench_tick'
LOOP = 'apf_planner_ros.planner.sim_loop'
MOVING = 'apf_planner_ros.planner.bench_moving'
BENCH = 'apf_planner_ros.bench'
SIM = 'apf_planner_ros.sim'


@pytest.fixture(scope='module')
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp('planner_cli')
    binary = d / 'binary.yaml'
    binary.write_bytes(bytes(range(256)) * 16)
    return {'dir': d, 'binary': binary, 'fig4': SCENARIOS / 'paper_fig4.yaml'}


CASES = [
    (TICK, ['--obstacles=-5'], '--obstacles: -5 outside 0..5000'),
    (TICK, ['--obstacles', '10', '1000000'], '--obstacles: 1000000 outside 0..5000'),
    (TICK, ['--ticks', '0'], '--ticks: 0 outside 1..100000'),
    (TICK, ['--ticks', '1e9'], "--ticks: expected an integer in 1..100000, got '1e9'"),
    (TICK, ['--ticks', '9' * 5000], '(5000 characters)'),
    (TICK, ['--seed=-1'], '--seed: -1 outside 0..'),
    (TICK, ['--budget-ms', 'nan'], "--budget-ms: must be a finite number, got 'nan'"),
    (TICK, ['--goal-ms', 'inf'], 'must be a finite number'),
    (TICK, ['--uncapped-from=-1'], '--uncapped-from: -1 outside'),
    (TICK, ['--methods', 'astar'], "method: 'astar' is not one of"),
    (TICK, ['--bogus'], 'unrecognized arguments: --bogus'),
    (LOOP, ['--random=-3'], '--random: -3 outside 0..100000'),
    (LOOP, ['--random', '100001'], '--random: 100001 outside 0..100000'),
    (LOOP, ['--random', 'nan'], "got 'nan'"),
    (LOOP, ['--noise-m=-0.1'], '--noise-m: -0.1 outside 0..1'),
    (LOOP, ['--latency-s', 'inf'], 'must be a finite number'),
    (LOOP, ['--seed', 'x'], "--seed: expected an integer"),
    (LOOP, ['--methods', 'astar'], "method: 'astar' is not one of"),
    (LOOP, ['--drive-modes', 'tank'], "drive_mode: 'tank' is not one of"),
    (LOOP, ['--set', 'max_speed_mps'], "--set: expected NAME=VALUE, got 'max_speed_mps'"),
    (LOOP, ['--set', 'no_such_param=1'], 'unknown planner parameter(s): no_such_param'),
    (LOOP, ['--set', 'max_speed_mps=.nan'], 'max_speed_mps: must be finite'),
    (LOOP, ['--set', 'max_speed_mps=[1,'], '--set: max_speed_mps: not valid YAML'),
    (LOOP, ['--set', 'max_speed_mps=fast'], "max_speed_mps: expected a number, got 'fast'"),
    (LOOP, ['--random', '2', '--moving', '--bogus'], 'unrecognized arguments: --bogus'),
    (MOVING, ['--scenes', '0'], '--scenes: 0 outside 1..100000'),
    (MOVING, ['--scenes', '-1000'], 'outside 1..100000'),
    (MOVING, ['--scenes', '10000000'], '--scenes: 10000000 outside 1..100000'),
    (MOVING, ['--speed', '0.3', '0.1'], '--speed: MIN 0.3 above MAX 0.1'),
    (MOVING, ['--speed', '0', '0.3'], '--speed: 0 outside 0.01..5'),
    (MOVING, ['--speed', '0.1', 'nan'], 'must be a finite number'),
    (MOVING, ['--speed', '0.1'], '--speed: expected 2 arguments'),
    (MOVING, ['--kind', 'swarm'], "--kind: invalid choice: 'swarm'"),
    (MOVING, ['--noise-m', '1e999'], 'must be a finite number'),
    (MOVING, ['--set', 'max_speed_mps=-1'], 'max_speed_mps'),
    (MOVING, ['--methods', 'sun', 'astar'], "method: 'astar' is not one of"),
    (BENCH, ['--scenes', '0'], 'error: --scenes 0: must be in [1, 100000]'),
    (BENCH, ['--scenes', '1000000000'], 'error: --scenes 1000000000: must be in'),
    (BENCH, ['--jobs', '0'], 'error: --jobs 0: must be in [1, 64]'),
    (BENCH, ['--seed=-1'], 'error: --seed -1: must be in'),
    (BENCH, ['--scenes', 'nan'], "--scenes: invalid int value: 'nan'"),
    (BENCH, ['--method', 'astar'], 'error: --method astar: unknown'),
    (BENCH, ['--bogus'], 'unrecognized arguments: --bogus'),
    (SIM, ['{dir}/missing.yaml'], 'cannot read scenario file'),
    (SIM, ['{dir}'], 'Is a directory'),
    (SIM, ['{binary}'], 'binary content'),
    (SIM, ['{fig4}', '--method', 'astar'], 'error: --method astar: unknown'),
    (SIM, ['{fig4}', '--rotate', 'nan'], 'error: --rotate nan: expected a finite angle'),
    (SIM, ['{fig4}', '--rotate', 'x'], "--rotate: invalid float value: 'x'"),
    (SIM, ['{fig4}', '--set', 'xi'], 'expected key=value'),
    (SIM, ['{fig4}', '--bogus'], 'unrecognized arguments: --bogus'),
    (SIM, [], 'the following arguments are required: scenario'),
]


@pytest.mark.parametrize(('module', 'args', 'match'), CASES)
def test_planner_tool_refuses_hostile_input_in_one_line(
        module: str, args: list[str], match: str, files: dict[str, Path]) -> None:
    res = subprocess.run([sys.executable, '-m', module, *(a.format(**files) for a in args)],
                         capture_output=True, text=True, timeout=60, check=False,
                         cwd=files['dir'])
    both = res.stdout + res.stderr
    assert 'Traceback' not in both, both
    assert res.returncode == 2, both
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].strip(), res.stderr
    assert match in res.stderr
    assert res.stdout == ''


def test_sim_output_file_errors_after_the_run_are_one_line(files: dict[str, Path]) -> None:
    res = subprocess.run([sys.executable, '-m', SIM, str(files['fig4']), '--method', 'sun',
                          '--plot', '/proc/x/y.png'], capture_output=True, text=True,
                         timeout=60, check=False)
    assert res.returncode == 2 and 'Traceback' not in res.stdout + res.stderr
    assert res.stderr.count('\n') == 1 and 'error: --plot /proc/x/y.png' in res.stderr
