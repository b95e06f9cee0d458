"""Sun's model is trapped on the axis of a collinear scene, the robust one is not (launched).

The paper's claim about the force model, on the whole stack: fake camera → detector → planner →
driver → mock MCU, judged by mission_monitor.
"""
from __future__ import annotations

from pathlib import Path

from sim_stack import SimStack

# The trap is a symmetric equilibrium on the axis: any sideways perturbation lets Sun escape.
# With another launched mission beside it (tools/run_integration.py runs two files at a time) it
# escaped in 2 of 6 make test runs (15 Dec); alone 7 of 7, beside one CPU burner 4 of 4. So it
# runs with no other file beside it.
APF_RUN_ALONE = True

TIME_BOUND_S = 45.0


def test_sun_is_trapped_on_the_axis_and_robust_is_not(procs, tmp_path: Path) -> None:
    """Axis-aligned collinear scene: Sun's (1+α, 1+β) scaling cannot turn a repulsion along X."""
    # The paper's claim is about the force model: without the arena walls (a sideways repulsion)
    # and the look-around before moving (it turns the robot off the axis), which break the axis
    # symmetry the trap needs.
    params = tmp_path / 'paper_only.yaml'
    params.write_text((Path(__file__).resolve().parents[1] / 'src/apf_bringup/config/sim.yaml')
                      .read_text().replace(
                          '    camera_x_m: 0.16', '    camera_x_m: 0.16\n'
                          '    look_before_move: false\n    search_enabled: false', 1))
    sun = SimStack.launch(procs, tmp_path / 'sun', 'collinear_axis', 'sun',
                          extra_args=['boundary_world:=', f'params_file:={params}'])
    s = sun.wait_mission(TIME_BOUND_S)
    assert s['outcome'] == 'TRAPPED', f'{s}\n{procs.dump()}'
    assert s['min_clearance_m'] > 0.0, s        # trapped in front of the obstacle, not on it
    # Short of the target: it stands at the obstacle (0.377 m before the target, contact at
    # 0.2 m from its centre), on the axis or oscillating beside it; arrival would be 0.39 m.
    assert s['final_distance_m'] > 0.5, s
    procs.stop_all()

    robust = SimStack.launch(procs, tmp_path / 'robust', 'collinear_axis', 'robust')
    r = robust.wait_mission(TIME_BOUND_S)
    assert r['outcome'] == 'REACHED' and r['success'], f'{r}\n{procs.dump()}'
