"""Hostile scenario files and arguments (issue 18): a one-line error and exit 2, never a traceback.

Through the public interface: ``python -m apf_planner_ros.sim`` / ``.bench`` as subprocesses.
Plus fuzz tests of the parser (text level) and of the simulator with extreme but accepted values.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from apf_common.jsonio import json_safe
from apf_planner_ros.core.api import Method
from apf_planner_ros.core.scenario import (
    MAX_OBSTACLES,
    PARAM_LIMITS,
    ScenarioError,
    loads_scenario,
)
from apf_planner_ros.core.simulator import simulate
from hypothesis import given, settings
from hypothesis import strategies as st

SCENARIOS = Path(__file__).resolve().parents[1] / 'scenarios'
GOOD = """start: [0.0, 0.0]
goal: [50.0, 50.0]
obstacles: [[38.0, 40.0, 0.0]]
params: {xi: 0.01, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5}
sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000, mode: paper}
"""


def run(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                          timeout=timeout_s, check=False)


def refused(proc: subprocess.CompletedProcess[str], *expect: str) -> None:
    """Exit 2 with exactly one line on stderr that says what is wrong."""
    err = proc.stderr.strip()
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert 'Traceback' not in proc.stderr, proc.stderr[-2000:]
    assert len(err.splitlines()) == 1, err[:2000]
    for text in expect:
        assert text in err, err


def sim_file(tmp_path: Path, text: str | bytes, *args: str) -> subprocess.CompletedProcess[str]:
    path = tmp_path / 'scn.yaml'
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return run('apf_planner_ros.sim', str(path), *args)


def test_binary_file(tmp_path: Path) -> None:
    refused(sim_file(tmp_path, b'\x89PNG\r\n\x1a\n\x00\x00\xff\xfe' * 50), 'binary')
    refused(sim_file(tmp_path, b'start: [0, 0]\n\xff\xfe\xfa'), 'not UTF-8')


def test_huge_integer(tmp_path: Path) -> None:
    refused(sim_file(tmp_path, GOOD.replace('goal: [50.0, 50.0]', f'goal: [{"9" * 400}, 50]')),
            'too large')


def test_too_many_obstacles(tmp_path: Path) -> None:
    rows = ', '.join(f'[{i % 40}.0, {i // 40}.0, 0.1]' for i in range(1000))
    refused(sim_file(tmp_path, GOOD.replace('[[38.0, 40.0, 0.0]]', f'[{rows}]')),
            f'limit of {MAX_OBSTACLES}')


def test_too_large_file(tmp_path: Path) -> None:
    refused(sim_file(tmp_path, GOOD + '# ' + 'x' * 1_100_000 + '\n'), 'larger than the limit')


def test_alias_bomb(tmp_path: Path) -> None:
    bomb = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for prev, cur in zip('abcdefgh', 'bcdefghi', strict=True):
        bomb.append(f'{cur}: &{cur} [{",".join([f"*{prev}"] * 9)}]')
    refused(sim_file(tmp_path, GOOD + '\n'.join(bomb) + '\nname: *i\n'), 'aliases')


@pytest.mark.parametrize(('old', 'new', 'expect'), [
    ('mode: paper', 'mode: kinematic, max_speed: 1.0e+300', 'sim.max_speed'),
    ('xi: 0.01', 'xi: 1.0e+308', 'params.xi'),
    ('eta: 100.0', 'eta: 1e308', 'params.eta'),
    ('max_steps: 2000', 'max_steps: 1e11', 'sim.max_steps: 1e+11 outside [1, 50000]'),
    ('max_steps: 2000', f'max_steps: {"1" * 30}', 'line 5: integer'),
    ('rho0: 30.0', 'rho0: 1e-300', 'params.rho0'),
    ('goal: [50.0, 50.0]', 'goal: [1e300, 50]', 'goal[0]'),
    ('[[38.0, 40.0, 0.0]]', '[[38.0, 40.0, 1e30]]', 'obstacles[0][2]'),
    ('goal: [50.0, 50.0]', 'goal: [.nan, 50]', 'goal[0]: expected a finite number'),
])
def test_out_of_bounds_values(tmp_path: Path, old: str, new: str, expect: str) -> None:
    assert old in GOOD
    refused(sim_file(tmp_path, GOOD.replace(old, new), '--json'), expect)


def test_unknown_keys_name_the_nearest(tmp_path: Path) -> None:
    refused(sim_file(tmp_path, GOOD.replace('obstacles:', 'obstacle:')),
            'obstacle: unknown key (did you mean obstacles?)')
    refused(sim_file(tmp_path, GOOD.replace('kappa:', 'kapa:')),
            'params.kapa: unknown key (did you mean kappa?)')
    refused(sim_file(tmp_path, GOOD.replace('max_steps:', 'max_step:')),
            'sim.max_step: unknown key (did you mean max_steps?)')
    refused(run('apf_planner_ros.sim', str(SCENARIOS / 'paper_fig4.yaml'), '--set', 'kapa=3'),
            '--set kapa: not a params or sim key (did you mean kappa?)')


def test_numbers_as_users_write_them(tmp_path: Path) -> None:
    """``goal: [1e3, 50]`` and ``--set xi=1e-3`` are numbers."""
    proc = sim_file(tmp_path, GOOD.replace('goal: [50.0, 50.0]', 'goal: [1e3, 50]'),
                    '--method', 'sun', '--json', '--set', 'max_steps=1e1', '--set', 'xi=1e-3')
    assert proc.returncode == 0, proc.stderr
    (row,) = json.loads(proc.stdout)
    assert row['steps'] == 10 and row['status'] == 'STEP_LIMIT'


def _strict(text: str) -> object:
    def refuse(token: str) -> object:
        raise ValueError(f'non-standard JSON token {token}')
    return json.loads(text, parse_constant=refuse)


def test_json_output_is_strict(tmp_path: Path) -> None:
    """No obstacles: min_clearance is infinite; it is null, not a bare token."""
    proc = sim_file(tmp_path, GOOD.replace('[[38.0, 40.0, 0.0]]', '[]'), '--method', 'all',
                    '--json', '--set', 'max_steps=50')
    assert proc.returncode == 0, proc.stderr
    rows = _strict(proc.stdout)
    assert isinstance(rows, list) and all(r['min_clearance'] is None for r in rows)
    proc = run('apf_planner_ros.bench', '--scenes', '2', '--jobs', '1', '--method', 'krogh',
               '--json', '--no-progress')
    assert proc.returncode == 0, proc.stderr
    _strict(proc.stdout)


def test_bench_arguments_are_bounded() -> None:
    refused(run('apf_planner_ros.bench', '--scenes', '1' + '0' * 400), '--scenes')
    refused(run('apf_planner_ros.bench', '--jobs', '100000'), '--jobs 100000: must be in')
    refused(run('apf_planner_ros.bench', '--seed', '-1'), '--seed')


def test_unwritable_figure_and_bad_rotate(tmp_path: Path) -> None:
    scn = str(SCENARIOS / 'paper_fig4.yaml')
    refused(run('apf_planner_ros.sim', scn, '--method', 'sun', '--set', 'max_steps=5', '--plot',
                str(tmp_path / 'no' / 'such' / 'dir' / 'p.png')), '--plot')
    refused(run('apf_planner_ros.sim', scn, '--rotate', 'nan'), '--rotate')


# ---------------------------------------------------------------------- fuzz
@settings(max_examples=300, deadline=None)
@given(text=st.text(max_size=200))
def test_any_text_is_a_scenario_or_a_scenario_error(text: str) -> None:
    try:
        loads_scenario(text)
    except ScenarioError as exc:
        assert str(exc)


@settings(max_examples=300, deadline=None)
@given(cut=st.integers(0, len(GOOD)), junk=st.text(max_size=12),
       keep=st.integers(0, len(GOOD)))
def test_damaged_documents_raise_only_scenario_error(cut: int, junk: str, keep: int) -> None:
    """A valid file with a piece replaced by junk: parsed, or refused with ScenarioError."""
    text = GOOD[:cut] + junk + GOOD[max(cut, keep):]
    try:
        scn = loads_scenario(text)
    except ScenarioError as exc:
        assert str(exc)
    else:
        assert scn.start.shape == (2,) and scn.obstacles.shape[1] == 3


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    lo = max(lo, 1e-9)
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e)


@settings(max_examples=60, deadline=None)
@given(xi=_log_uniform(*PARAM_LIMITS['xi']), eta=_log_uniform(*PARAM_LIMITS['eta']),
       rho0=_log_uniform(*PARAM_LIMITS['rho0']), kappa=_log_uniform(*PARAM_LIMITS['kappa']),
       scale=_log_uniform(1e-3, 1e5), method=st.sampled_from([m.value for m in Method]),
       kinematic=st.booleans())
def test_extreme_accepted_values_simulate_to_strict_json(  # noqa: PLR0917 (hypothesis)
        xi: float, eta: float, rho0: float, kappa: float, scale: float, method: str,
        kinematic: bool) -> None:
    """Whatever the file may hold within its bounds, the run ends without an exception."""
    sim = (f'{{mode: kinematic, max_speed: {scale:.6g}, max_accel: 1e9, dt: 10, '
           f'max_steps: 30}}' if kinematic else f'{{step: {scale:.6g}, max_steps: 30}}')
    text = (f'start: [0, 0]\ngoal: [{1e5:.6g}, {-3e4:.6g}]\n'
            f'obstacles: [[{scale:.6g}, 0, {scale / 3:.6g}], [5e4, -1.5e4, 100]]\n'
            f'params: {{xi: {xi:.6g}, eta: {eta:.6g}, rho0: {rho0:.6g}, kappa: {kappa:.6g}, '
            f'robot_radius: {scale / 10:.6g}}}\nsim: {sim}\n')
    scn = loads_scenario(text)
    res = simulate(method, scn.start, scn.goal, scn.obstacles, scn.params, config=scn.sim)
    json.dumps(json_safe(res.summary()), allow_nan=False)
