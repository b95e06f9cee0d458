from __future__ import annotations

import math
from pathlib import Path

import pytest
from apf_common.world import Pose2D, WorldError, load_world, objects_in_base, parse_world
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
     'target: [1, "a", 0.1, 0.2]', r'target\[1\] \(y\): expected a number'),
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
    assert a.to_body(b.x, b.y) == pytest.approx((o.x, o.y), abs=1e-9)
    assert math.cos(b.yaw - a.yaw - o.yaw) == pytest.approx(1.0)


@pytest.mark.parametrize(('text', 'match'), [
    ('obstacle: [[1, 1, 0.1, 0.2]]', r'obstacle: unknown key \(did you mean obstacles\?\)'),
    ('floor: {textur: flat}', r'floor\.textur: unknown key \(did you mean texture\?\)'),
    ('obstacles: [{at: [1, 1], radius: 0.1, velocty: [0, 1]}]',
     r'obstacles\[0\]\.velocty: unknown key \(did you mean velocity\?\)'),
    ('obstacles: [[0.3, 0.35, 0.1, 0.2]]', r'obstacles\[0\]: the start .* lies inside it'),
    ('target: [0.3, 0.3, 0.1, 0.2]', r'target: the start .* lies inside it'),
    ('target: [2, 1.5, 0.05, 0.2]\nobstacles: [[2, 1.5, 0.2, 0.2]]',
     r'target: its centre .* inside obstacles\[0\]'),
    ('obstacles: [[1e400, 1, 0.1, 0.2]]', r'obstacles\[0\]\[0\] \(x\): expected a finite'),
    ('obstacles: [[1000000000000000000000000000000, 1, 0.1, 0.2]]', r'too large|within'),
    ('obstacles: [{at: [1, 1], radius: 0.1, path: [[2, 1]]}]', r'path\[0\]: no speed'),
    ('obstacles: [{at: [1, 1], radius: 0.1, velocity: [0, 1], path: [[2, 1, 1]]}]',
     r'either velocity or path'),
    ('obstacles: [{at: [1, 1], radius: 0.1, loop: true}]', r'only for a moving object'),
])
def test_strict_keys_and_impossible_geometry(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / 'bad.yaml'
    p.write_text('arena: {x_min: 0, x_max: 3, y_min: 0, y_max: 2}\nstart: [0.3, 0.3, 0]\n' + text)
    with pytest.raises(WorldError, match=match):
        load_world(p)


def test_start_outside_arena_refused() -> None:
    with pytest.raises(WorldError, match='outside the arena'):
        parse_world({'arena': {'x_min': 0, 'x_max': 3, 'y_min': 0, 'y_max': 2},
                     'start': [5.0, 1.0, 0.0]})


def test_numbers_as_users_write_them(tmp_path: Path) -> None:
    p = tmp_path / 'w.yaml'
    p.write_text('arena: {x_min: 0, x_max: 3e0, y_min: .0, y_max: 2.}\nstart: [.3, 3E-1, 0]\n'
                 'target: [1.5e0, 1, .05, .2]\n')
    w = load_world(p)
    assert w.arena.x_max == 3.0 and w.start.x == 0.3 and w.target is not None
    assert w.target.x == 1.5


@pytest.mark.parametrize('content', [b'\x00\x01\x02binary', b'\xff\xfe\xfd', b'a: &a [1]\nb: *a'])
def test_binary_and_aliases_are_one_line_errors(tmp_path: Path, content: bytes) -> None:
    p = tmp_path / 'w.yaml'
    p.write_bytes(content)
    with pytest.raises(WorldError, match=r'binary|UTF-8|alias'):
        load_world(p)


def test_too_many_obstacles_refused() -> None:
    data = {'arena': {'x_min': 0, 'x_max': 3, 'y_min': 0, 'y_max': 2}, 'start': [0.1, 0.1, 0.0],
            'obstacles': [[2.0, 1.0, 0.01, 0.1]] * 501}
    with pytest.raises(WorldError, match='more than 500'):
        parse_world(data)


def _moving(obstacle: dict) -> object:
    return parse_world({'arena': {'x_min': 0, 'x_max': 3, 'y_min': 0, 'y_max': 2},
                        'start': [0.1, 0.1, 0.0], 'obstacles': [obstacle]})


def test_constant_velocity_motion() -> None:
    w = _moving({'at': [1.0, 0.5], 'radius': 0.1, 'velocity': [0.0, 0.2], 'start_s': 1.0})
    assert not w.is_static
    assert (w.at(0.5).obstacles[0].x, w.at(0.5).obstacles[0].y) == pytest.approx((1.0, 0.5))
    assert (w.at(3.0).obstacles[0].x, w.at(3.0).obstacles[0].y) == pytest.approx((1.0, 0.9))
    assert w.at(3.0).is_static


def test_waypoints_with_speeds_and_loop() -> None:
    w = _moving({'at': [1.0, 0.5], 'radius': 0.1, 'path': [[2.0, 0.5, 0.5], [2.0, 1.5, 0.25]]})
    o = w.at(1.0).obstacles[0]
    assert (o.x, o.y) == pytest.approx((1.5, 0.5))   # half of the first 1 m leg at 0.5 m/s
    o = w.at(4.0).obstacles[0]
    assert (o.x, o.y) == pytest.approx((2.0, 1.0))   # 2 s on leg 1, then 2 s at 0.25 m/s
    o = w.at(100.0).obstacles[0]
    assert (o.x, o.y) == pytest.approx((2.0, 1.5))   # rests at the last waypoint
    looped = _moving({'at': [1.0, 0.5], 'radius': 0.1, 'path': [[2.0, 0.5]], 'speed': 0.5,
                      'loop': True})
    o = looped.at(4.0 + 1.0).obstacles[0]            # period 4 s: out 2 s, back 2 s
    assert (o.x, o.y) == pytest.approx((1.5, 0.5))
    vx, vy = looped.obstacle_motions[0].velocity_at(1.0, 0.5, 3.0)
    assert (vx, vy) == pytest.approx((-0.5, 0.0))


def test_odom_and_world_poses_are_inverse() -> None:
    w = _moving({'at': [1.0, 0.5], 'radius': 0.1})
    p = Pose2D(1.2, -0.3, 0.4)
    q = w.odom_pose(w.world_pose(p))
    assert (q.x, q.y, q.yaw) == pytest.approx((p.x, p.y, p.yaw))
