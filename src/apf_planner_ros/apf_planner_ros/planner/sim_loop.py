"""The closed-loop planner simulator (no ROS): Controller + the core's kinematic model + a camera.

Which simulation is which: this one closes the loop through the whole planner (world model,
navigator, command, safety filter) with a simulated camera view; the *open-loop paper
simulator* (:mod:`apf_planner_ros.core.simulator`, run by the ``python -m apf_planner_ros.sim``
CLI) moves a point along the navigator's direction only; the launched simulation runs the ROS
nodes (``apf_bringup``'s ``sim`` launch file).

The robot is the core's holonomic point (:func:`apf_planner_ros.core.motion.step_motion`) plus
an integrated yaw; the camera reports what :func:`~apf_planner_ros.planner.view_sim.detect` sees
at ``detection_rate_hz``, each frame delivered ``latency_s`` after its capture (its stamp), so the
world model's pose-at-stamp placement is exercised. Odometry is exact, at every control tick, or
(``odom_rate_hz`` > 0) sampled at that rate on its own clock and delivered ``odom_latency_s``
after its stamp, as the driver's is (25 Hz, a few ms): the pose at a sample's stamp is the robot's
path interpolated between ticks, so the planner's tick sees odometry 0–40 ms old.

World time is the loop's time (the robot at ``start`` at ``t = 0``): a moving world is seen and
judged where its objects are at that instant (``World.at(t)``). A contact is classified by what
the robot itself was doing (:class:`Contact`): moving (the robot caused it) or already at rest
(struck: it could not avoid it), and by whether the world model knew where the obstacle was.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from apf_common.geometry import Pose2D, wrap_angle
from apf_common.world import World

from apf_common import cli
from apf_planner_ros.core.motion import KinematicLimits, MotionState, step_motion
from apf_planner_ros.planner.command import ZERO
from apf_planner_ros.planner.controller import Controller, Decision, PlannerState
from apf_planner_ros.planner.params import PlannerParams
from apf_planner_ros.planner.view_sim import ViewModel, detect
from apf_planner_ros.planner.world_model import Detection

# Robot speed at or below which it counts as at rest [m/s]: a contact then is not its doing.
AT_REST_MPS = 0.02
# A contact is with a tracked obstacle when a track's circle held the obstacle's true circle
# (within TRACKED_WITHIN_M [m]) during the last TRACKED_WITHIN_S before it [s].
TRACKED_WITHIN_M = 0.1
TRACKED_WITHIN_S = 0.5
TRACKED_SEEN_S = 2.0   # ... and that track was detected within this long [s]


@dataclass(frozen=True)
class Contact:
    """The first touch between the robot's circle and an obstacle's (world frame).

    Attributes:
        time_s: when [s].
        obstacle: index of the obstacle in the world.
        robot_speed_mps: the robot's speed then [m/s].
        robot_approach_mps: the robot's own velocity component towards the obstacle [m/s].
        obstacle_approach_mps: the obstacle's velocity component towards the robot [m/s].
        tracked: the world model knew where it was: a track detected within the last
            ``TRACKED_SEEN_S`` whose circle held the obstacle's (within ``TRACKED_WITHIN_M``)
            during the last ``TRACKED_WITHIN_S`` (else it came unseen, from outside the camera's
            view or through its blind zone).
        ever_tracked: a track held it (within ``TRACKED_WITHIN_M``) at some time of the run:
            when not ``tracked``, the robot had seen it and lost it (else it never saw it).
    """

    time_s: float
    obstacle: int
    robot_speed_mps: float
    robot_approach_mps: float
    obstacle_approach_mps: float
    tracked: bool = True
    ever_tracked: bool = True

    @property
    def caused_by_robot(self) -> bool:
        """The robot was moving (a robot at rest that is struck could not avoid it)."""
        return self.robot_speed_mps > AT_REST_MPS

    @property
    def at_rest(self) -> bool:
        """The robot was standing still when it was struck."""
        return self.robot_speed_mps <= AT_REST_MPS


@dataclass(frozen=True)
class LoopResult:
    """Outcome of one closed-loop run (world frame).

    Attributes:
        state: the planner's state at the end (``REACHED`` on success).
        detail: the planner's last detail text.
        time_s: simulated time until the end [s].
        path: world positions (M, 2) at every tick [m].
        min_clearance_m: smallest robot-circle to obstacle-circle distance [m] (< 0: collision).
        final_distance_m: robot centre to target centre at the end [m].
        closest_obstacle: index of the obstacle the robot came closest to (-1: none) and
            whether the world model ever held a track within 0.1 m of it.
        zero_commands_after_arrival: zero commands published once ``REACHED`` (should be 1).
        commands_after_arrival: all commands published once ``REACHED``.
        states: the state sequence with the time each began, in order.
        contact: the first contact with an obstacle, None without one.
    """

    state: PlannerState
    detail: str
    time_s: float
    path: np.ndarray
    min_clearance_m: float
    final_distance_m: float
    # (index of the obstacle that came closest, whether the world model ever tracked it)
    closest_obstacle: tuple[int, bool]
    zero_commands_after_arrival: int
    commands_after_arrival: int
    states: list[tuple[float, PlannerState]] = field(default_factory=list)
    contact: Contact | None = None

    @property
    def path_length_m(self) -> float:
        """Length of the driven path [m]."""
        return float(np.sum(np.hypot(*np.diff(self.path, axis=0).T))) if len(self.path) > 1 \
            else 0.0


def run_closed_loop(world: World, params: PlannerParams, camera: ViewModel | None = None,
                    *, max_time_s: float = 60.0, detection_rate_hz: float = 15.0,
                    latency_s: float = 0.06, seed: int | None = None,
                    settle_s: float = 1.0,
                    on_tick: Callable[[float, Controller, Decision], None] | None = None,
                    odom_rate_hz: float = 0.0, odom_latency_s: float = 0.0
                    ) -> LoopResult:
    """Drive the planner in ``world`` until it stops (or ``max_time_s``).

    The run ends ``settle_s`` after the first tick in ``REACHED``, ``TRAPPED``, ``TARGET_LOST``
    or ``FAULT`` (so commands sent after arrival are counted), or at ``max_time_s``.
    ``on_tick(t, controller, decision)`` is called after every tick (for tests and plots).
    ``odom_rate_hz`` (0: exact odometry at every tick) and ``odom_latency_s``: see the module.
    """
    if not (math.isfinite(odom_rate_hz) and odom_rate_hz >= 0.0 and
            math.isfinite(odom_latency_s) and odom_latency_s >= 0.0):
        raise ValueError(f'run_closed_loop: odom_rate_hz {odom_rate_hz} and odom_latency_s '
                         f'{odom_latency_s} must be finite and >= 0')
    if world.target is None:
        raise ValueError('run_closed_loop: the world has no target to drive to')
    cam = camera or ViewModel.from_params(params)
    rng = np.random.default_rng(seed)
    ctl = Controller(params)
    dt = params.period_s
    limits = KinematicLimits(max_speed=params.max_speed_mps * 1.5,
                             max_accel=params.max_accel_mps2 * 1.5, dt=dt)
    motion = MotionState(np.array([world.start.x, world.start.y]), np.zeros(2))
    yaw = world.start.yaw
    held = ZERO
    frame_period = 1.0 / detection_rate_hz
    next_frame = 0.0
    in_flight: list[tuple[float, float, list[Detection]]] = []  # deliver at, stamp, detections
    path = [motion.position.copy()]
    states: list[tuple[float, PlannerState]] = []
    min_clear = math.inf
    closest = -1
    ever_tracked: set[int] = set()
    last_tracked: dict[int, float] = {}  # obstacle → last time a track was on it [s]
    end_at = math.inf
    zeros_after = cmds_after = 0
    contact: Contact | None = None
    t = 0.0
    last_state = PlannerState.IDLE
    detail = ''
    truth: list[tuple[float, Pose2D]] = []   # (tick time, world pose): odometry samples' source
    next_odom = 0.0
    for k in range(int(max_time_s / dt) + 1):
        t = k * dt
        pose_w = Pose2D(float(motion.position[0]), float(motion.position[1]), yaw)
        if odom_rate_hz <= 0.0:
            ctl.on_odometry(t, t, world.odom_pose(pose_w))
        else:
            truth.append((t, pose_w))
            del truth[:-max(2, math.ceil((odom_latency_s + 1.0 / odom_rate_hz) / dt) + 2)]
            while next_odom + odom_latency_s <= t + 1e-9:
                ctl.on_odometry(t, next_odom, world.odom_pose(_path_at(truth, next_odom)))
                next_odom += 1.0 / odom_rate_hz
        now_w = world.at(t)
        while next_frame <= t + 1e-9:
            # A frame is captured at this tick (15 Hz frames fall on 20 Hz ticks), stamped now.
            in_flight.append((t + latency_s, t, detect(now_w, pose_w, cam, rng)))
            next_frame += frame_period
        for item in [f for f in in_flight if f[0] <= t + 1e-9]:
            in_flight.remove(item)
            ctl.on_detections(t, item[1], item[2])
        d = ctl.tick(t)
        for ob in ctl.world.obstacles():
            ox, oy = world.start.to_world(ob.x_m, ob.y_m)
            # On it: the track's circle (inflated while it coasts) holds the obstacle's, within
            # TRACKED_WITHIN_M.
            on = [i for i, o in enumerate(now_w.obstacles)
                  if math.hypot(o.x - ox, o.y - oy) + o.radius
                  <= max(ob.radius_m, o.radius) + TRACKED_WITHIN_M
                  and t - ob.last_seen_s <= TRACKED_SEEN_S]
            ever_tracked.update(on)
            last_tracked.update(dict.fromkeys(on, t))
        if on_tick is not None:
            on_tick(t, ctl, d)
        if not states or states[-1][1] != d.state:
            states.append((t, d.state))
        last_state, detail = d.state, d.detail
        cmd = d.command if d.publish else None
        if last_state == PlannerState.REACHED and cmd is not None:
            cmds_after += 1
            zeros_after += int(cmd.is_zero())
        if d.state in (PlannerState.REACHED, PlannerState.TRAPPED, PlannerState.TARGET_LOST,
                       PlannerState.FAULT) and end_at == math.inf:
            end_at = t + settle_s
        if t >= end_at:
            break
        # The base keeps executing the last command it got (base_link) until a new one arrives.
        if cmd is not None:
            held = cmd
        c, s = math.cos(yaw), math.sin(yaw)
        vel_cmd = np.array([c * held.vx - s * held.vy, s * held.vx + c * held.vy])
        motion = step_motion(motion, vel_cmd, limits)
        yaw = wrap_angle(yaw + held.wz * dt)
        path.append(motion.position.copy())
        if world.obstacles:
            later = world.at(t + dt)
            gaps = [math.hypot(o.x - motion.position[0], o.y - motion.position[1]) - o.radius
                    - params.robot_radius_m for o in later.obstacles]
            i_min = min(range(len(gaps)), key=gaps.__getitem__)
            if gaps[i_min] < min_clear:
                min_clear, closest = gaps[i_min], i_min
            if gaps[i_min] <= 0.0 and contact is None:
                tracked = last_tracked.get(i_min, -math.inf) >= t - TRACKED_WITHIN_S
                contact = _contact(world, t + dt, i_min, motion, tracked=tracked,
                                   ever_tracked=i_min in ever_tracked)
    end_w = world.at(t)
    assert end_w.target is not None
    final = math.hypot(end_w.target.x - motion.position[0], end_w.target.y - motion.position[1])
    return LoopResult(last_state, detail, t, np.asarray(path), min_clear, final,
                      (closest, closest in ever_tracked), zeros_after, cmds_after, states,
                      contact)


def _path_at(truth: list[tuple[float, Pose2D]], t_s: float) -> Pose2D:
    """The robot's world pose at ``t_s``, interpolated between the ticks it moved between."""
    if t_s <= truth[0][0]:
        return truth[0][1]
    for (t0, a), (t1, b) in itertools.pairwise(truth):
        if t_s <= t1:
            u = (t_s - t0) / (t1 - t0)
            return Pose2D(a.x + u * (b.x - a.x), a.y + u * (b.y - a.y),
                          wrap_angle(a.yaw + u * wrap_angle(b.yaw - a.yaw)))
    return truth[-1][1]


def _contact(world: World, t: float, i: int, motion: MotionState, *, tracked: bool,
             ever_tracked: bool) -> Contact:
    """The contact with obstacle ``i`` at time ``t``: who was moving towards whom."""
    o = world.obstacles[i]
    ox, oy = world.obstacle_motions[i].position(o.x, o.y, t)
    ux, uy = world.obstacle_motions[i].velocity_at(o.x, o.y, t)
    dx, dy = float(motion.position[0]) - ox, float(motion.position[1]) - oy
    d = max(math.hypot(dx, dy), 1e-9)
    nx, ny = dx / d, dy / d                      # obstacle → robot
    vx, vy = float(motion.velocity[0]), float(motion.velocity[1])
    return Contact(t, i, math.hypot(vx, vy), -(nx * vx + ny * vy), nx * ux + ny * uy, tracked,
                   ever_tracked)


PROG = 'python -m apf_planner_ros.planner.sim_loop'
MAX_SCENES = 100_000  # --random, bench_moving --scenes: bounded work [scenes]
MAX_SEED = 2**63 - 1
MAX_NOISE_M = 1.0  # detection position noise σ [m]
MAX_LATENCY_S = 10.0  # detection latency [s]
MAX_ODOM_RATE_HZ = 1000.0  # --odom-rate-hz


def add_loop_arguments(ap: cli.Parser, seed: int) -> None:
    """The options ``sim_loop`` and ``bench_moving`` share, typed and ranged."""
    ap.add_argument('--methods', nargs='+', default=['robust'])
    ap.add_argument('--drive-modes', nargs='+', default=['holonomic', 'differential'])
    ap.add_argument('--seed', type=cli.int_in(0, MAX_SEED), default=seed)
    ap.add_argument('--noise-m', type=cli.float_in(0.0, MAX_NOISE_M), default=0.01,
                    help='detection position noise σ [m]')
    ap.add_argument('--latency-s', type=cli.float_in(0.0, MAX_LATENCY_S), default=0.06)
    ap.add_argument('--odom-rate-hz', type=cli.float_in(0.0, MAX_ODOM_RATE_HZ), default=0.0,
                    help='odometry sampled at this rate on its own clock (the driver: 25); '
                         '0 = exact at every tick (default)')
    ap.add_argument('--odom-latency-s', type=cli.float_in(0.0, MAX_LATENCY_S), default=0.0,
                    help='with --odom-rate-hz: each sample delivered this long after its stamp')


def checked_params(methods: list[str], drive_modes: list[str], overrides: dict[str, Any]
                   ) -> None:
    """Refuse, before any run, a method, drive mode or ``--set`` the planner does not take.

    Raises:
        ParamError: naming the parameter and the accepted values.
    """
    for method in methods:
        for drive in drive_modes:
            PlannerParams.from_mapping({**overrides, 'method': method, 'drive_mode': drive})


@cli.guard_main(PROG)
def main(argv: list[str] | None = None) -> int:
    """``python -m apf_planner_ros.planner.sim_loop``: the scaled paper worlds, closed loop."""
    from apf_planner_ros.planner.world_gen import scaled_paper_worlds  # noqa: PLC0415

    ap = cli.Parser(prog=PROG, description='Planner closed loop in the scaled paper worlds.')
    add_loop_arguments(ap, seed=7)
    ap.add_argument('--random', type=cli.int_in(0, MAX_SCENES), default=0, metavar='N',
                    help='instead: N seeded random arena scenes (world_gen.random_arena_world)')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    type=cli.name_value,
                    help='override a planner parameter, e.g. --set apf_frame_yaw_rad=0.785')
    ap.add_argument('--moving', action='store_true',
                    help='with --random: scenes whose obstacles move (bench_moving, issue 17)')
    ap.add_argument('--moving-target', action='store_true',
                    help='with --random --moving: the target walks away too')
    args = ap.parse_args(argv)
    overrides = dict(args.set)
    checked_params(args.methods, args.drive_modes, overrides)
    if args.random and args.moving:
        from apf_planner_ros.planner import bench_moving  # noqa: PLC0415 (imports this module)

        bad, lines = bench_moving.run(
            args.random, methods=args.methods, drive_modes=args.drive_modes, seed=args.seed,
            noise_m=args.noise_m, latency_s=args.latency_s, overrides=overrides,
            moving_target=args.moving_target, speed_mps=(0.05, 0.3),
            odom=(args.odom_rate_hz, args.odom_latency_s))
        print('\n'.join(lines))
        return 1 if bad else 0
    if args.random:
        # Issue 12: the same count of scenes again with the arena as the planner's boundary,
        # forward and facing anywhere (planner/perception_worlds.py).
        from apf_planner_ros.planner.perception_worlds import perception_summary  # noqa: PLC0415

        return max(_random_summary(args, overrides), perception_summary(args, overrides))
    worlds = scaled_paper_worlds()
    print('| world | method | drive | result | time s | path m | min clearance m | final m |')
    print('|---|---|---|---|---:|---:|---:|---:|')
    failures = 0
    for name, world in worlds.items():
        for method in args.methods:
            for drive in args.drive_modes:
                p = PlannerParams.from_mapping(
                    {**overrides, 'method': method, 'drive_mode': drive})
                cam = ViewModel.from_params(p, args.noise_m)
                r = run_closed_loop(world, p, cam, seed=args.seed, latency_s=args.latency_s,
                                    odom_rate_hz=args.odom_rate_hz,
                                    odom_latency_s=args.odom_latency_s)
                ok = r.state == PlannerState.REACHED and r.min_clearance_m > 0.0
                failures += not ok
                print(f'| {name} | {method} | {drive} | {r.state.name} | {r.time_s:.1f} | '
                      f'{r.path_length_m:.2f} | {r.min_clearance_m:.3f} | '
                      f'{r.final_distance_m:.3f} |')
    return 1 if failures else 0


def _random_summary(args: Any, overrides: dict[str, Any]) -> int:
    from apf_planner_ros.planner.world_gen import random_arena_world  # noqa: PLC0415

    print('| method | drive | scenes | reached | collision, obstacle tracked | '
          'collision, obstacle never seen | other end | mean time s |')
    print('|---|---|---:|---:|---:|---:|---:|---:|')
    bad = 0
    for method in args.methods:
        for drive in args.drive_modes:
            rng = np.random.default_rng(args.seed)
            counts = {'reached': 0, 'tracked': 0, 'unseen': 0, 'other': 0}
            times = []
            for k in range(args.random):
                world = random_arena_world(rng)
                p = PlannerParams.from_mapping(
                    {**overrides, 'method': method, 'drive_mode': drive})
                cam = ViewModel.from_params(p, args.noise_m)
                r = run_closed_loop(world, p, cam, seed=k, latency_s=args.latency_s,
                                    odom_rate_hz=args.odom_rate_hz,
                                    odom_latency_s=args.odom_latency_s)
                if r.min_clearance_m <= 0.0:
                    counts['tracked' if r.closest_obstacle[1] else 'unseen'] += 1
                elif r.state == PlannerState.REACHED:
                    counts['reached'] += 1
                    times.append(r.time_s)
                else:
                    counts['other'] += 1
            bad += counts['tracked']
            mean_t = float(np.mean(times)) if times else math.nan
            print(f"| {method} | {drive} | {args.random} | {counts['reached']} | "
                  f"{counts['tracked']} | {counts['unseen']} | {counts['other']} | {mean_t:.1f} |")
    return 1 if bad else 0


if __name__ == '__main__':
    raise SystemExit(main())
