"""Issue 18 through the node (real rclpy graph): an obstacle reported with a NaN/inf/negative
radius is kept with ``unknown_radius_m`` — the robot does not drive at it — and it is said."""
from __future__ import annotations

import math
from typing import Any

import pytest
from apf_planner_ros.planner.controller import PlannerState
from test_planner_node import graph, state_of, wait_state  # noqa: F401 (graph is a fixture)


@pytest.mark.parametrize('radius', [math.nan, math.inf, -0.3])
def test_bad_radius_obstacle_ahead_is_kept_and_said(graph: Any, radius: float) -> None:  # noqa: F811
    _planner, rig, spin = graph
    # Straight between the robot and the target, 0.45 m ahead: with the safe radius 0.15 m the
    # robot's circle (0.245 m) is 0.055 m from it, inside the safety filter's braking room.
    rig.scene.obstacles = [(0.45, 0.0, radius)]
    wait_state(spin, rig, PlannerState.MOVING)
    spin(lambda: any('unknown_radius_m' in s.detail for _, s in rig.statuses),
         what="the status detail saying the obstacle was kept with the safe radius")
    n = len(rig.cmds)
    spin(lambda: len(rig.cmds) > n + 20, what='20 more commands')
    # It is not driven at: the approach (forward, towards it) stays at the crawl the filter
    # allows inside its braking room; dropping the object would give full speed (0.25 m/s).
    assert max(c.linear.x for _, c in rig.cmds[n:]) < 0.06, [c.linear.x for _, c in rig.cmds[n:]]
    assert state_of(rig) in (PlannerState.MOVING, PlannerState.TRAPPED)
    assert rig.statuses[-1][1].obstacles_tracked == 1

    def counted() -> bool:
        for d in rig.diags:
            for st in d.status:
                values = {kv.key: kv.value for kv in st.values}
                if int(values.get('radius_substituted', '0')) > 0:
                    return True
        return False

    spin(counted, what='/diagnostics radius_substituted > 0')
