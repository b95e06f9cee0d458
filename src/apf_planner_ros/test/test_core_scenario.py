"""Scenario files and the sim CLI: validation by key, overrides, JSON, figures."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
from apf_planner_ros.core.scenario import (
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    with_overrides,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_planner_ros import sim

SCENARIOS = Path(__file__).resolve().parents[1] / 'scenarios'
GOOD = """
start: [0.0, 0.0]
goal: [50.0, 50.0]
obstacles: [[38.0, 40.0, 0.0]]
params: {xi: 0.01, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5, robot_radius: 0.0}
sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'scn.yaml'
    path.write_text(text)
    return path


def test_every_shipped_scenario_loads() -> None:
    names = sorted(p.stem for p in SCENARIOS.glob('*.yaml'))
    assert {'paper_fig4', 'paper_fig9', 'paper_fig10', 'paper_fig15',
            'collinear_axis'} <= set(names)
    for name in names:
        scn = load_scenario(SCENARIOS / f'{name}.yaml')
        assert scn.name == name and scn.start.shape == (2,) and scn.obstacles.shape[1] == 3


def test_good_file(tmp_path: Path) -> None:
    scn = load_scenario(write(tmp_path, GOOD))
    assert scn.params.rho0 == 30.0 and scn.sim.max_steps == 2000
    assert scn.obstacles.tolist() == [[38.0, 40.0, 0.0]]


@pytest.mark.parametrize(('old', 'new', 'match'), [
    ('start: [0.0, 0.0]\n', '', r'^start: missing'),
    ('goal: [50.0, 50.0]', 'goal: [50.0]', r'^goal: expected \[x, y\]'),
    ('goal: [50.0, 50.0]', 'goal: [50.0, "a"]', r'^goal\[1\]: expected a number'),
    ('[[38.0, 40.0, 0.0]]', '[[38.0, 40.0, -1.0]]', r'^obstacles\[0\]: radius must be >= 0'),
    ('[[38.0, 40.0, 0.0]]', '[[38.0, 40.0]]', r'^obstacles\[0\]: expected \[x, y, radius\]'),
    ('beta: -0.5', 'beta: 0.5', r'^params.alpha, params.beta: must differ'),
    ('alpha: 0.5', 'alpha: 1.5', r'^params.alpha: must be in \[-1, 1\]'),
    ('eta: 100.0', 'eta: true', r'^params.eta: expected a number'),
    ('rho0: 30.0', 'rho0: 0.0', r'^params.rho0: must be > 0'),
    ('xi: 0.01', 'zeta: 0.01', r'^params.zeta: unknown key'),
    ('max_steps: 2000', 'max_steps: 20.5', r'^sim.max_steps: expected an integer'),
    ('step: 0.5', 'step: -0.5', r'sim.step must be finite and > 0'),
    ('sim: {', 'simulation: {', r'^simulation: unknown key'),
])
def test_errors_name_the_key(tmp_path: Path, old: str, new: str, match: str) -> None:
    assert old in GOOD
    with pytest.raises(ScenarioError, match=match):
        load_scenario(write(tmp_path, GOOD.replace(old, new)))


def test_unreadable_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match='cannot read'):
        load_scenario(tmp_path / 'missing.yaml')
    with pytest.raises(ScenarioError, match='not valid YAML'):
        load_scenario(write(tmp_path, 'start: [0, 0\n'))
    with pytest.raises(ScenarioError, match='mapping at the top level'):
        load_scenario(write(tmp_path, '- 1\n- 2\n'))


def test_overrides(tmp_path: Path) -> None:
    scn = with_overrides(load_scenario(write(tmp_path, GOOD)), {'xi': 0.02, 'max_steps': 10})
    assert scn.params.xi == 0.02 and scn.sim.max_steps == 10
    with pytest.raises(ScenarioError, match='--set bogus: not a params or sim key'):
        with_overrides(scn, {'bogus': 1})
    with pytest.raises(ScenarioError, match=r'params\.alpha, params\.beta'):
        with_overrides(scn, {'alpha': -0.5})


def test_cli_json_all_methods(capsys: pytest.CaptureFixture[str]) -> None:
    assert sim.main([str(SCENARIOS / 'paper_fig9.yaml'), '--method', 'all', '--json']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r['method'] for r in rows] == ['khatib', 'krogh', 'sfeir', 'sun_gauss', 'sun',
                                           'robust']
    for row in rows:
        assert {'method', 'status', 'reached', 'steps', 'path_length', 'smoothness',
                'min_clearance', 'final_distance'} <= set(row)
    by = {r['method']: r for r in rows}
    assert by['sun']['reached'] and by['robust']['reached'] and not by['khatib']['reached']


def test_cli_set_changes_the_run(capsys: pytest.CaptureFixture[str]) -> None:
    path = str(SCENARIOS / 'paper_fig9.yaml')
    sim.main([path, '--method', 'sun', '--json', '--set', 'max_steps=5'])
    row = json.loads(capsys.readouterr().out)[0]
    assert row['status'] == 'STEP_LIMIT' and row['steps'] == 5


def test_cli_table_and_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plot, field = tmp_path / 'paths.png', tmp_path / 'field.png'
    assert sim.main([str(SCENARIOS / 'paper_fig4.yaml'), '--method', 'khatib', '--method',
                     'sun', '--plot', str(plot), '--field', str(field)]) == 0
    out = capsys.readouterr().out
    assert 'khatib' in out and 'REACHED' in out
    for png in (plot, field):
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10_000


def test_cli_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = write(tmp_path, GOOD.replace('beta: -0.5', 'beta: 0.5'))
    assert sim.main([str(bad)]) == 2
    assert 'params.alpha, params.beta: must differ' in capsys.readouterr().err
    assert sim.main([str(SCENARIOS / 'paper_fig4.yaml'), '--method', 'astar']) == 2
    assert '--method astar: unknown' in capsys.readouterr().err
    assert sim.main([str(SCENARIOS / 'paper_fig4.yaml'), '--set', 'xi']) == 2
    assert 'expected key=value' in capsys.readouterr().err


values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=True)
    | st.text(max_size=3),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner,
                                                                max_size=3),
    max_leaves=8)


@settings(max_examples=300, deadline=None)
@given(data=st.dictionaries(
    st.sampled_from(['start', 'goal', 'obstacles', 'params', 'sim', 'name', 'other']), values,
    max_size=6))
def test_parser_raises_only_scenario_error(data: dict[str, object]) -> None:
    try:
        scn = scenario_from_dict(data)
    except ScenarioError as exc:
        assert str(exc)                      # always a message naming the problem
    else:
        assert scn.start.shape == (2,) and scn.obstacles.shape[1] == 3


@settings(max_examples=100, deadline=None)
@given(key=st.sampled_from(['xi', 'eta', 'rho0', 'kappa', 'alpha', 'beta', 'robot_radius',
                            'step', 'goal_tolerance', 'max_steps', 'mode', 'max_speed']),
       value=values)
def test_any_override_is_valid_or_named(key: str, value: object) -> None:
    scn = load_scenario(SCENARIOS / 'paper_fig9.yaml')
    try:
        with_overrides(scn, {key: value})
    except ScenarioError as exc:
        assert key in str(exc)
