"""A world that moves (issue 17), launched: the whole simulated robot among moving objects.

Separate processes over DDS (sim.launch.yaml: fake camera rendering the moving world at each
frame's stamp → detector → planner → driver → mock MCU), judged by mission_monitor against the
moving truth. Both the camera and the monitor get the same ``world_start_s`` (docs/CONTRACTS.md),
so the test knows where every object was at any stamp.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest
from apf_common.geometry import Pose2D
from apf_common.world import World, load_world
from sim_stack import REPO, SimStack, world_file

# Missions here take 15-30 s (the robot yields or waits); the bound leaves room for a loaded
# machine.
TIME_BOUND_S = 75.0
PROBE = Path(__file__).resolve().parent / 'scripts' / 'markers_probe.py'
SET_START = REPO / 'tools' / 'set_world_start.py'


def launch(procs: Any, tmp: Path, name: str, *, probe: bool = False
           ) -> tuple[SimStack, World, float]:
    """The stack on world ``name``; world time 0 when the camera renders (both nodes agree).

    Start-up takes 2-8 s on a loaded machine: the moving world's clock is started once the fake
    camera is up (its ``world_start_s`` set at run time), and the monitor gets the same value.
    """
    stack = SimStack.launch(procs, tmp, name, 'robust')
    if probe:  # the markers probe records from before world time 0
        stack.probe = procs.start([sys.executable, str(PROBE)], 'markers_probe')
        procs.wait_for(lambda: '"tracks"' in procs.log(stack.probe), 40.0, '/apf/markers')
    setter = procs.start([sys.executable, str(SET_START), '0.0', '30'], 'set_world_start')
    procs.wait_for(lambda: setter.poll() is not None, 40.0, 'world_start_s set')
    out = [json.loads(x) for x in procs.log(setter).splitlines() if x.startswith('{')]
    assert setter.returncode == 0 and out and out[-1].get('ok'), procs.dump()
    world_start = float(out[-1]['world_start_s'])
    stack.monitor_args = ['-p', f'world_start_s:={world_start:.6f}']
    return stack, load_world(world_file(name)), world_start


def track(stack: SimStack) -> dict[str, Any]:
    """The monitor's track.json (path samples carry their world time)."""
    return dict(json.loads((stack.out_dir / 'track.json').read_text()))


def assert_safe_arrival(s: dict[str, Any], procs: Any) -> None:
    assert s['outcome'] == 'REACHED', f'{s}\n{procs.dump()}'
    assert s['success'] and s['collision'] is None, s
    assert s['min_clearance_m'] > 0.0, s
    assert s['moving_world'], s


def test_crossing_obstacle_robot_yields_and_passes_behind(procs: Any, tmp_path: Path) -> None:
    """An obstacle crosses the straight path at 0.2 m/s: no contact, the robot passes behind it."""
    stack, world, _ = launch(procs, tmp_path, 'crossing')
    s = stack.wait_mission(TIME_BOUND_S)
    print(f'crossing: {s}')
    assert_safe_arrival(s, procs)
    path = track(stack)['path']
    o, m = world.obstacles[0], world.obstacle_motions[0]
    # Where the robot's centre reached the obstacle's line x = 1.6, the obstacle had already
    # crossed the robot's way: it was on the far side (y > robot y), moving away or at rest.
    at_line = next(p for p in path if p['x'] >= o.x)
    ox, oy = m.position(o.x, o.y, at_line['world_t'])
    assert oy > at_line['y'] + 0.3, (at_line, (ox, oy))
    # ... and the robot had not got there before the obstacle crossed its line (y = 1.0): it
    # yielded (or was slower), it did not race it.
    crossed_at = m.start_s + (1.0 - o.y) / 0.2
    assert at_line['world_t'] > crossed_at, (at_line, crossed_at)


def test_head_on_obstacle_robot_steps_aside(procs: Any, tmp_path: Path) -> None:
    """An obstacle comes head-on at 0.1 m/s along the straight path: the robot steps aside."""
    stack, world, _ = launch(procs, tmp_path, 'head_on')
    s = stack.wait_mission(TIME_BOUND_S)
    print(f'head_on: {s}')
    assert_safe_arrival(s, procs)
    path = track(stack)['path']
    aside = max(abs(p['y'] - world.start.y) for p in path)
    # The robot's circle (0.245 m) and the obstacle's (0.06 m) overlap unless their centres are
    # more than 0.305 m apart sideways: passing it means stepping aside at least that far.
    assert aside > 0.3, f'the robot did not step aside: at most {aside:.3f} m off the line'


def test_moving_target_followed_and_reached(procs: Any, tmp_path: Path) -> None:
    """The target walks 0.5 m during the run: the robot follows it and arrives when it stops."""
    stack, world, _ = launch(procs, tmp_path, 'moving_target')
    s = stack.wait_mission(TIME_BOUND_S)
    print(f'moving_target: {s}')
    assert_safe_arrival(s, procs)
    assert world.target is not None
    m = world.target_motion
    stopped_at = m.start_s + 0.5 / m.waypoints[0][2]
    end = track(stack)['path'][-1]
    assert end['world_t'] >= stopped_at - 0.5, f'REACHED before the target stopped: {end}'
    # final_distance_m is to the target where it is at the end (moved 0.5 m): arrived there.
    assert s['final_distance_m'] < 0.6, s
    _, ty = m.position(world.target.x, world.target.y, end['world_t'])
    assert ty == pytest.approx(1.4)   # the monitor judged against the moved target


def test_two_crossing_obstacles_stay_two_tracks(procs: Any, tmp_path: Path) -> None:
    """Two obstacles whose paths cross in view: two tracks before the crossing and two after."""
    stack, world, world_start = launch(procs, tmp_path, 'two_crossing', probe=True)
    probe = stack.probe
    s = stack.wait_mission(TIME_BOUND_S)
    print(f'two_crossing: {s}')
    assert_safe_arrival(s, procs)
    meet = world.obstacle_motions[0].start_s + 0.5 * math.hypot(0.5, 0.9) / 0.12

    def stamps() -> list[float]:
        return [json.loads(x)['t'] or 0.0 for x in procs.log(probe).splitlines()
                if x.startswith('{')]

    # The robot stands at the target (REACHED); the tracks keep coming until both have ended.
    procs.wait_for(lambda: max(stamps(), default=0.0) > world_start + meet + 4.0, 30.0,
                   'markers after the crossing')
    procs.terminate(probe)
    lines = [json.loads(x) for x in procs.log(probe).splitlines() if x.startswith('{')]
    assert lines, f'no /apf/markers received\n{procs.dump()}'

    def matched(t: float, tracks: list[list[float]]) -> list[int | None]:
        """Per obstacle, the id of the one track within 0.1 m of it at world time t."""
        out: list[int | None] = []
        for o, m in zip(world.obstacles, world.obstacle_motions, strict=True):
            x, y = m.position(o.x, o.y, t)
            odom = world.odom_pose(Pose2D(x, y, 0.0))
            near = [int(tr[0]) for tr in tracks
                    if math.hypot(tr[1] - odom.x, tr[2] - odom.y) < 0.1]
            out.append(near[0] if len(near) == 1 else None)
        return out

    def apart(t: float) -> bool:
        """The two are more than 0.2 m apart (closer, the camera sees one blob)."""
        (a, ma), (b, mb) = zip(world.obstacles, world.obstacle_motions, strict=True)
        return math.dist(ma.position(a.x, a.y, t), mb.position(b.x, b.y, t)) > 0.2

    before, after = [], []
    for line in lines:
        if line['t'] is None or not apart(line['t'] - world_start):
            continue
        t = line['t'] - world_start
        ids = matched(t, line['tracks'])
        if None in ids:
            continue
        assert ids[0] != ids[1], f'one track for both obstacles at world time {t:.2f}: {line}'
        (before if t < meet else after).append(tuple(ids))
    assert len(before) >= 3 and len(after) >= 3, (
        f'tracks of both not seen before and after the crossing ({len(before)} / {len(after)} '
        f'marker sets)\n{procs.dump()}')
    # Two stay two: each obstacle has its own track after the crossing (asserted per marker set
    # above), and no third track sits on either (a split). Whether they kept their identities
    # depends on whether the camera saw them while they crossed; it is reported, not asserted.
    for line in lines:
        if line['t'] is not None and line['t'] - world_start > meet and \
                apart(line['t'] - world_start):
            t = line['t'] - world_start
            for o, m in zip(world.obstacles, world.obstacle_motions, strict=True):
                odom = world.odom_pose(Pose2D(*m.position(o.x, o.y, t), 0.0))
                near = [tr for tr in line['tracks']
                        if math.hypot(tr[1] - odom.x, tr[2] - odom.y) < 0.1]
                assert len(near) <= 1, f'obstacle split into {len(near)} tracks at {t:.2f}: {line}'
    print(f'identities before {sorted(set(before))}, after {sorted(set(after))}: '
          f"{'kept' if set(after) == {before[-1]} else 'swapped'}")


if __name__ == '__main__':
    sys.exit(pytest.main([__file__, '-q', '-s', f'--rootdir={REPO}']))
