"""mission_monitor: judges a run from ground truth; exits 0 only if the target was reached safely.

Subscribes ``odom`` (nav_msgs/Odometry) and ``apf/status`` (apf_msgs/PlannerStatus); the world file
gives start pose, obstacles and target (world = start ∘ odom). When the planner reports REACHED,
TRAPPED or FAULT, the footprint touches an obstacle or leaves the arena, or ``timeout_s`` passes, it
keeps recording for ``settle_s``, prints a summary, writes ``summary.json`` and ``track.json`` to
``output_dir`` (if set), and exits: status 0 if REACHED without collision, 1 otherwise.

A moving world is judged where its objects are at each odometry stamp's world time: stamp −
``world_start_s`` (docs/CONTRACTS.md; 0 = the stamp of the first /odom received, as the fake
camera does). A collision is reported with who moved: ``caused_by_robot`` false when the robot
was already at rest. track.json then also holds the objects' paths.

    ros2 run apf_bringup mission_monitor --ros-args -p world_file:=/path/world.yaml \
        -p output_dir:=artifacts/demo -p timeout_s:=90.0

The stack's node idiom (:mod:`apf_common.node`): the parameters are the :class:`MonitorParams`
table (a misspelt name is refused naming the nearest valid one), ``main`` runs on ``run_nodes``.
Exit status: 0 the mission succeeded, 1 it did not (or the monitor was stopped by a signal before
the end), 2 invalid parameters or world file.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import ClassVar

from apf_common.node import (
    EXIT_FAILURE,
    EXIT_OK,
    CallbackGuard,
    ConfigError,
    ParamBinding,
    run_nodes,
)
from apf_common.params import ParamTable, param
from apf_common.world import WorldError, load_world
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from apf_bringup.mission import Footprint, MissionTracker, Outcome
from apf_common import jsonio
from apf_msgs.msg import PlannerStatus


@dataclass(frozen=True)
class MonitorParams(ParamTable):
    """The monitor's parameters (one table: description, range, read-only)."""

    TABLE_NAME: ClassVar[str] = 'mission_monitor'

    world_file: str = param('', 'World file (docs/CONTRACTS.md) the simulation runs',
                            read_only=True)
    output_dir: str = param('', 'Directory for summary.json and track.json; empty: write '
                            'nothing', read_only=True)
    timeout_s: float = param(120.0, 'Give up (TIMEOUT) this long after the first odometry [s]',
                             1.0, 3600.0)
    settle_s: float = param(0.5, 'Keep recording this long after the run ended, so the final '
                            'pose is at rest [s]', 0.0, 10.0)
    robot_length_m: float = param(0.32, 'Footprint length along x [m]', 0.01, 2.0)
    robot_width_m: float = param(0.36, 'Footprint width along y [m]', 0.01, 2.0)
    world_start_s: float = param(0.0, 'ROS time [s] of world time 0 for moving objects '
                                 '(docs/CONTRACTS.md); 0: the stamp of the first /odom received',
                                 0.0, 1e11)


class MissionMonitor(Node):
    """Feeds odometry and planner status into a :class:`MissionTracker`; ends the run."""

    def __init__(self, parameter_overrides: list[Parameter] | None = None,
                 on_done: Callable[[int], None] | None = None) -> None:
        """Declare the parameters, load the world, subscribe.

        Args:
            parameter_overrides: for tests.
            on_done: called with the exit code once the mission is judged (``main`` ends the
                process with it).

        Raises:
            ParamError: invalid parameters. WorldError: the world file is unusable.
        """
        # Undeclared names reach the binding's check, which names the nearest valid one.
        super().__init__('mission_monitor', parameter_overrides=parameter_overrides,
                         allow_undeclared_parameters=True)
        self._binding = ParamBinding(self, MonitorParams, on_change=self._apply_params)
        params = self._binding.values
        self._on_done = on_done
        self.timeout_s = params.timeout_s
        self.settle_s = params.settle_s

        world_file = params.world_file
        world = load_world(world_file)     # WorldError: main() reports it and exits 2
        fp = Footprint(params.robot_length_m, params.robot_width_m)
        self.tracker = MissionTracker(world, fp, Path(world_file).stem)
        out = params.output_dir
        self.output_dir = Path(out) if out else None
        self.t0 = time.monotonic()
        self.t_first_odom: float | None = None
        start = params.world_start_s
        self.world_start_s: float | None = start if start > 0.0 else None
        self.done = False
        self.exit_code = 1
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        # One odd message must not end the judging: logged (rate-limited), counted, ignored.
        self.guard = CallbackGuard(self)
        self.create_subscription(Odometry, 'odom', self.guard.wrap('odom', self._on_odom), qos)
        self.create_subscription(PlannerStatus, 'apf/status',
                                 self.guard.wrap('apf/status', self._on_status), qos)
        self.create_timer(0.1, self._on_timer)
        self.get_logger().info(f'monitoring {world_file}: timeout {self.timeout_s} s')

    def _apply_params(self, _old: MonitorParams, new: MonitorParams) -> None:
        """A validated change: timeouts and footprint take effect at once."""
        self.timeout_s, self.settle_s = new.timeout_s, new.settle_s
        self.tracker.footprint = replace(self.tracker.footprint, length_m=new.robot_length_m,
                                         width_m=new.robot_width_m)

    def _now(self) -> float:
        return time.monotonic() - self.t0

    def _on_odom(self, msg: Odometry) -> None:
        if self.t_first_odom is None:
            self.t_first_odom = self._now()
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        if not all(math.isfinite(v) for v in (p.x, p.y, yaw)):
            self.get_logger().warning('odometry with a non-finite pose: ignored')
            return
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if self.world_start_s is None:
            self.world_start_s = stamp
            if not self.tracker.world.is_static:
                self.get_logger().info(f'world time 0 = the first /odom stamp, {stamp:.3f} s')
        self.tracker.on_odom(self._now(), p.x, p.y, yaw, max(0.0, stamp - self.world_start_s))

    def _on_status(self, msg: PlannerStatus) -> None:
        f = ((msg.attractive.x, msg.attractive.y), (msg.repulsive.x, msg.repulsive.y),
             (msg.total.x, msg.total.y))
        self.tracker.on_status(self._now(), int(msg.state), msg.method, msg.detail, f)

    def _on_timer(self) -> None:
        now = self._now()
        start = self.t_first_odom if self.t_first_odom is not None else 0.0
        if now - start > self.timeout_s:
            self.tracker.on_timeout(now)
        end = self.tracker.t_end_s
        if end is None or now - end < self.settle_s or self.done:
            return
        self.done = True
        summary = self.tracker.summary()
        self.exit_code = 0 if summary.success else 1
        result = summary.to_json()
        ignored = sum(self.guard.counts.values())
        if ignored:
            result['ignored_messages'] = ignored
            result['ignored_last_error'] = self.guard.last_error
        print('MISSION ' + jsonio.dumps(result), flush=True)
        self.get_logger().info(
            f'{summary.outcome}: time {summary.time_s:.2f} s, path {summary.path_length_m:.2f} m,'
            f' min clearance {summary.min_clearance_m} m, final distance '
            f'{summary.final_distance_m:.3f} m')
        if self.output_dir is not None:
            track = {'path': [asdict(s) for s in self.tracker.path],
                     'forces': [asdict(s) for s in self.tracker.forces],
                     'status': [{'t_s': t, 'state': st, 'detail': d}
                                for t, st, d in self.tracker.status_changes],
                     'objects': self.tracker.objects}
            try:
                self.output_dir.mkdir(parents=True, exist_ok=True)
                (self.output_dir / 'summary.json').write_text(jsonio.dumps(result, indent=2) + '\n')
                (self.output_dir / 'track.json').write_text(jsonio.dumps(track) + '\n')
            except OSError as exc:  # judged, but the files are not there: not a success
                self.get_logger().error(f'cannot write the results to {self.output_dir}: {exc}')
                self.exit_code = EXIT_FAILURE
        c = self.tracker.contact
        if c is not None:
            who = (f'the robot was moving at {c.robot_speed_mps:.2f} m/s '
                   f'({c.robot_approach_mps:.2f} m/s towards it): the robot caused it') \
                if c.caused_by_robot else \
                ('the robot was at rest: the obstacle drove into it '
                 f'({c.obstacle_approach_mps:.2f} m/s), it could not avoid it')
            self.get_logger().error(f'collision with obstacle {c.obstacle} at world time '
                                    f'{c.world_time_s:.2f} s; {who}')
        if self.tracker.outcome is Outcome.TIMEOUT:
            self.get_logger().error(f'no end of mission within {self.timeout_s} s; last planner '
                                    f'state {summary.planner_state}: {summary.planner_detail}')
        if self._on_done is not None:
            self._on_done(self.exit_code)


def _end_process(code: int) -> None:
    raise SystemExit(code)  # through run_nodes' clean-up (destroy, shutdown) to the exit status


def _monitor() -> MissionMonitor:
    try:
        return MissionMonitor(on_done=_end_process)
    except WorldError as exc:
        raise ConfigError(str(exc)) from None


def main(args: list[str] | None = None) -> None:
    """Run the monitor until the mission ends; exit status 0 only on a safe REACHED."""
    code = run_nodes([_monitor], 'mission_monitor', args)  # SystemExit(verdict) at the end
    # Stopped by a signal before the mission was judged: it did not succeed.
    raise SystemExit(EXIT_FAILURE if code == EXIT_OK else code)


if __name__ == '__main__':
    main()
