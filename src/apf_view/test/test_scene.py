from __future__ import annotations

import json
import math

from apf_common.geometry import Pose2D
from apf_view.scene import (
    BaseState,
    Detection,
    DrivenPath,
    MarkerAction,
    Scene,
    Shape,
    Status,
)

NAMES = {0: 'IDLE', 1: 'MOVING', 2: 'REACHED', 7: 'SEARCHING'}


def _scene(**kw: object) -> Scene:
    return Scene(NAMES, DrivenPath(0.02, 100), **kw)  # type: ignore[arg-type]


def test_path_keeps_a_point_per_step_and_sends_only_new_ones() -> None:
    p = DrivenPath(0.095, 1000)
    for k in range(101):
        p.add(0.01 * k, 0.0)                 # 1 m in 1 cm steps
    assert len(p.points) == 11
    epoch, start, pts = p.since(-1, 0)
    assert (start, len(pts)) == (0, 11)
    p.add(1.2, 0.0)
    assert p.since(epoch, 11) == (epoch, 11, [(1.2, 0.0)])
    assert p.since(epoch, 12) == (epoch, 12, [])


def test_path_is_thinned_under_its_bound_and_the_epoch_changes() -> None:
    p = DrivenPath(0.01, 50)
    for k in range(500):
        p.add(0.02 * k, math.sin(0.1 * k) * 0.2)
        assert len(p.points) <= 50
    assert p.points[-1] == (0.02 * 499, math.sin(0.1 * 499) * 0.2)   # the newest is kept
    assert p.points[0] == (0.0, 0.0)
    epoch, start, pts = p.since(0, 10)
    assert epoch > 0 and start == 0 and pts == p.points          # out of date: everything


def test_an_odometry_jump_starts_a_new_path() -> None:
    p = DrivenPath(0.01, 100, reset_jump_m=0.5)
    for k in range(10):
        p.add(0.05 * k, 0.0)
    e = p.epoch
    p.add(5.0, 5.0)
    assert p.points == [(5.0, 5.0)] and p.epoch == e + 1
    p.add(math.nan, 0.0)
    assert p.points == [(5.0, 5.0)]


def test_detections_in_base_link_are_placed_in_odom() -> None:
    s = _scene()
    s.on_detections(0.0, 'base_link', [Detection('target', 1.0, 0.0, 0.1)])
    assert s.detections == ()                                   # no pose yet
    s.on_odom(0.0, Pose2D(1.0, 0.0, math.pi / 2), (0.0, 0.0, 0.0))
    s.on_detections(0.1, 'base_link', [Detection('target', 1.0, 0.0, 0.1)])
    (d,) = s.detections
    assert math.isclose(d.x, 1.0, abs_tol=1e-9) and math.isclose(d.y, 1.0)
    s.on_detections(0.2, 'odom', [Detection('obstacle', 3.0, 4.0, 0.2)])
    assert s.detections == (Detection('obstacle', 3.0, 4.0, 0.2),)


def test_markers_follow_add_delete_deleteall_and_hidden_namespaces() -> None:
    s = _scene(hidden_ns=frozenset({'path'}))

    def shape(ns: str, i: int) -> Shape:
        return Shape(ns, i, 'circle', ((float(i), 0.0),), 0.1)
    s.on_markers(0.0, [MarkerAction('add', shape=shape('obstacles', 1)),
                       MarkerAction('add', shape=shape('obstacles', 2)),
                       MarkerAction('add', shape=shape('target', 0)),
                       MarkerAction('add', shape=shape('path', 0))])
    assert len(s.markers) == 4
    assert {m['ns'] for m in s.snapshot(0.0)['markers']} == {'obstacles', 'target'}
    s.on_markers(0.1, [MarkerAction('delete', 'obstacles', 1)])
    assert set(s.markers) == {('obstacles', 2), ('target', 0), ('path', 0)}
    s.on_markers(0.2, [MarkerAction('deleteall', 'target')])
    assert set(s.markers) == {('obstacles', 2), ('path', 0)}
    s.on_markers(0.3, [MarkerAction('deleteall'), MarkerAction('add', shape=shape('target', 0))])
    assert set(s.markers) == {('target', 0)}


def test_snapshot_names_states_from_the_message_and_is_strict_json() -> None:
    s = _scene()
    s.on_status(1.0, Status(7, 'robust', 'looking around', (1.0, 0.0), (math.nan, 0.0),
                            (1.0, 0.0), math.nan, 3))
    s.on_base_state(1.0, BaseState((1.0, 2.0, 3.0, 4.0), (0.0,) * 4, True, True, False,
                                   False, 0, 1))
    snap = s.snapshot(1.5)
    json.dumps(snap, allow_nan=False)                           # NaN becomes null
    assert snap['status']['state_name'] == 'SEARCHING'         # added state: no code change
    assert snap['status']['distance_m'] is None
    assert snap['status']['forces']['repulsive'] == [None, 0.0]
    assert snap['age_s'] == {'status': 0.5, 'base': 0.5}
    assert snap['base']['rates'] == [1.0, 2.0, 3.0, 4.0] and snap['base']['link_up']
    assert s.state_name(9) == 'STATE_9'
    s.on_odom(2.0, Pose2D(math.inf, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert s.pose is None                                       # non-finite odometry ignored
