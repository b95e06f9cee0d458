"""What the camera has not seen (issue 12), launched: search, look before moving, the arena wall.

Separate processes over DDS (sim.launch.yaml: fake camera → detector → planner → driver → mock
MCU), judged by mission_monitor from ground truth; the planner gets the world's arena as its
boundary from the launch file (``boundary_world`` defaults to the world).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from procs import ProcessGroup
from sim_stack import SimStack

TIME_BOUND_S = 60.0  # a search turn (~8 s) and looks (~5 s) on top of a 12-20 s mission
PROBE = Path(__file__).resolve().parent / 'scripts' / 'search_probe.py'


def _in_order(seen: list[str], wanted: list[str]) -> bool:
    it = iter(seen)
    return all(any(s == w for s in it) for w in wanted)


def test_target_behind_the_start_is_searched_for(procs: ProcessGroup, tmp_path: Path) -> None:
    """Target behind the start: SEARCHING (turn in place) → MOVING → REACHED, no collision."""
    stack = SimStack.launch(procs, tmp_path, 'search_behind', 'robust')
    s = stack.wait_mission(TIME_BOUND_S)
    print(f'search_behind: {s}')
    assert s['outcome'] == 'REACHED' and s['success'], f'{s}\n{procs.dump()}'
    assert _in_order(s['states_seen'], ['SEARCHING', 'MOVING', 'REACHED']), s
    assert s['final_distance_m'] < 0.6, s


def test_no_target_search_then_one_zero_command(procs: ProcessGroup, tmp_path: Path) -> None:
    """No target anywhere: a full search turn, then the stop detail and exactly one zero."""
    SimStack.launch(procs, tmp_path, 'no_target', 'robust')
    probe = procs.start([sys.executable, PROBE, '45', '4'], 'probe')
    procs.wait_for(lambda: probe.poll() is not None, 70.0, 'the search to end')
    lines = [json.loads(x) for x in procs.log(probe).splitlines() if x.startswith('{')]
    assert probe.returncode == 0, f'no search stop seen\n{procs.dump()}'
    states = [x for x in lines if 'state' in x]
    assert any(x['state'] == 7 for x in states), states              # SEARCHING
    stop = next(x for x in states if x['detail'].startswith('searched'))
    assert stop['detail'] == 'searched 360°: no target in view', stop
    assert stop['state'] == 0, stop                                    # IDLE: no target seen
    cmds = [x for x in lines if 'cmd' in x]
    first_turn = next((i for i, x in enumerate(cmds) if abs(x['cmd'][2]) > 0.1), None)
    assert first_turn is not None, 'the planner never turned to search'
    after = [x['cmd'] for x in cmds[first_turn:]]
    zeros = [i for i, c in enumerate(after) if c == [0.0, 0.0, 0.0]]
    # Exactly one zero command once the search ended, and it is the last one (silence after,
    # for the probe's 4 s).
    assert len(zeros) == 1 and zeros[0] == len(after) - 1, after[-5:]
    assert all(abs(c[2]) > 0.0 for c in after[:-1]), 'a zero or stop inside the search turn'


def test_obstacle_beside_the_start_is_seen_before_moving(procs: ProcessGroup,
                                                        tmp_path: Path) -> None:
    """Obstacle outside the view beside the start, target beyond it: reached, no collision."""
    stack = SimStack.launch(procs, tmp_path, 'blind_side', 'robust')
    s = stack.wait_mission(TIME_BOUND_S)
    print(f'blind_side: {s}')
    assert s['outcome'] == 'REACHED' and s['success'], f'{s}\n{procs.dump()}'
    assert s['min_clearance_m'] > 0.0, s


def test_path_along_the_wall_stays_inside_the_arena(procs: ProcessGroup,
                                                   tmp_path: Path) -> None:
    """The shortest way passes where the robot does not fit beside the wall: it goes round."""
    stack = SimStack.launch(procs, tmp_path, 'wall_hug', 'robust')
    s = stack.wait_mission(TIME_BOUND_S)
    print(f'wall_hug: {s}')
    # The monitor ends the mission with LEFT_ARENA the moment a footprint corner crosses a wall.
    assert s['outcome'] == 'REACHED' and s['success'], f'{s}\n{procs.dump()}'
