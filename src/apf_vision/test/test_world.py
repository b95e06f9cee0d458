from __future__ import annotations

import math
from pathlib import Path

import pytest
from apf_vision.world import Pose2D, WorldError, load_world, objects_in_base, parse_world
from hypothesis import given
from hypothesis import strategies as st

GOOD = """
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.3, 0.3, 0.785]
target: [2.0, 1.5, 0.05, 0.20]
obstacles:
  - [1.5, 1.1, 0.06, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
"""


def test_contract_example_loads(tmp_path: Path) -> None:
    p = tmp_path / 'w.yaml'
    p.write_text(GOOD)
    w = load_world(p)
    assert w.start == Pose2D(0.3, 0.3, 0.785)
    assert w.target is not None and w.target.radius == 0.05
    assert len(w.obstacles) == 1 and w.obstacles[0].x == 1.5
    assert w.floor.texture == 'checker' and w.brightness == 1.0


def test_shipped_worlds_load() -> None:
    worlds = sorted((Path(__file__).resolve().parents[1] / 'worlds').glob('*.yaml'))
    assert worlds
    for p in worlds:
        load_world(p)


@pytest.mark.parametrize(('text', 'match'), [
    ('start: [0, 0, 0]', r'arena: missing'),
    ('arena: {x_min: 0, x_max: 1, y_min: 0, y_max: 1}', r'start: missing'),
    ('arena: {x_min: 0, x_max: 1, y_min: 0}\nstart: [0, 0, 0]', r'arena\.y_max: missing'),
    ('arena: {x_min: 2, x_max: 1, y_min: 0, y_max: 1}\nstart: [0, 0, 0]', r'x_min < x_max'),
    ('arena: {x_min: 0, x_max: 1, y_min: 0, y_max: 1}\nstart: [0, 0]',
     r'start: expected a list of 3'),
    ('arena: {x_min: 0, x_max: 1, y_min: 0, y_max: 1}\nstart: [0, 0, 0]\n'
     'obstacles: [[1, 1, -0.1, 0.2]]', r'obstacles\[0\]\[2\] \(radius\): must be > 0'),
    ('arena: {x_min: 0, x_max: 1, y_min: 0, y_max: 1}\nstart: [0, 0, 0]\n'
     'target: [1, "a", 0.1, 0.2]', r'target\[1\] \(y\): expected a finite number'),
    ('arena: {x_min: 0, x_max: 1, y_min: 0, y_max: 1}\nstart: [0, 0, 0]\n'
     'floor: {texture: marble}', r'floor\.texture'),
    ('arena: {x_min: 0, x_max: 1, y_min: 0, y_max: 1}\nstart: [0, 0, 0]\n'
     'floor: {color_bgr: [0, 300, 0]}', r'floor\.color_bgr'),
    ('arena: {x_min: 0, x_max: 1, y_min: 0, y_max: 1}\nstart: [0, 0, 0]\n'
     'lighting: {brightness: 0}', r'lighting\.brightness: must be > 0'),
    ('[1, 2]', r'expected a mapping'),
])
def test_errors_name_the_key(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / 'bad.yaml'
    p.write_text(text)
    with pytest.raises(WorldError, match=match):
        load_world(p)


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match='cannot read world file'):
        load_world(tmp_path / 'nope.yaml')
    p = tmp_path / 'x.yaml'
    p.write_text('arena: [unclosed')
    with pytest.raises(WorldError, match='not valid YAML'):
        load_world(p)


def test_objects_in_base_of_start_pose() -> None:
    w = parse_world({'arena': {'x_min': 0, 'x_max': 3, 'y_min': 0, 'y_max': 2},
                     'start': [1.0, 1.0, math.pi / 2], 'target': [1.0, 2.0, 0.05, 0.2],
                     'obstacles': [[0.0, 1.0, 0.1, 0.2]]})
    (t_is, t), (o_is, o) = objects_in_base(w, w.start)
    assert t_is and not o_is
    assert (t.x, t.y) == pytest.approx((1.0, 0.0))  # straight ahead
    assert (o.x, o.y) == pytest.approx((0.0, 1.0))  # to the left


finite = st.floats(-10, 10, allow_nan=False)


poses = st.builds(Pose2D, finite, finite, st.floats(-4, 4))


@given(poses, poses)
def test_compose_then_inverse_recovers_point(a: Pose2D, o: Pose2D) -> None:
    b = a.compose(o)
    assert a.inverse_apply(b.x, b.y) == pytest.approx((o.x, o.y), abs=1e-9)
    assert math.cos(b.yaw - a.yaw - o.yaw) == pytest.approx(1.0)
