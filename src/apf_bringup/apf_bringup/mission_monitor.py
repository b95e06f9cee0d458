"""mission_monitor: judges a run from ground truth; exits 0 only if the target was reached safely.

Subscribes ``odom`` (nav_msgs/Odometry) and ``apf/status`` (apf_msgs/PlannerStatus); the world file
gives start pose, obstacles and target (world = start ∘ odom). When the planner reports REACHED,
TRAPPED or FAULT, the footprint touches an obstacle or leaves the arena, or ``timeout_s`` passes, it
keeps recording for ``settle_s``, prints a summary, writes ``summary.json`` and ``track.json`` to
``output_dir`` (if set), and exits: status 0 if REACHED without collision, 1 otherwise.

    ros2 run apf_bringup mission_monitor --ros-args -p world_file:=/path/world.yaml \
        -p output_dir:=artifacts/demo -p timeout_s:=90.0
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import rclpy
from apf_common.world import WorldError, load_world
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from apf_bringup.mission import Footprint, MissionTracker, Outcome
from apf_msgs.msg import PlannerStatus


def _float_param(description: str, lo: float, hi: float) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, floating_point_range=[
        FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


class MissionMonitor(Node):
    """Feeds odometry and planner status into a :class:`MissionTracker`; ends the run."""

    def __init__(self, parameter_overrides: list[Parameter] | None = None) -> None:
        super().__init__('mission_monitor', parameter_overrides=parameter_overrides)
        self.declare_parameter('world_file', '', ParameterDescriptor(
            description='World file (docs/CONTRACTS.md) the simulation runs', read_only=True))
        self.declare_parameter('output_dir', '', ParameterDescriptor(
            description='Directory for summary.json and track.json; empty: write nothing',
            read_only=True))
        self.declare_parameter('timeout_s', 120.0, _float_param(
            'Give up (TIMEOUT) this long after the first odometry [s]', 1.0, 3600.0))
        self.declare_parameter('settle_s', 0.5, _float_param(
            'Keep recording this long after the run ended, so the final pose is at rest [s]',
            0.0, 10.0))
        self.declare_parameter('robot_length_m', 0.32, _float_param(
            'Footprint length along x [m]', 0.01, 2.0))
        self.declare_parameter('robot_width_m', 0.36, _float_param(
            'Footprint width along y [m]', 0.01, 2.0))
        self.timeout_s = float(self.get_parameter('timeout_s').value)
        self.settle_s = float(self.get_parameter('settle_s').value)

        world_file = str(self.get_parameter('world_file').value)
        world = load_world(world_file)     # WorldError: main() reports it and exits 2
        fp = Footprint(float(self.get_parameter('robot_length_m').value),
                       float(self.get_parameter('robot_width_m').value))
        self.tracker = MissionTracker(world, fp, Path(world_file).stem)
        out = str(self.get_parameter('output_dir').value)
        self.output_dir = Path(out) if out else None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.t0 = time.monotonic()
        self.t_first_odom: float | None = None
        self.done = False
        self.exit_code = 1
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos)
        self.create_subscription(PlannerStatus, 'apf/status', self._on_status, qos)
        self.create_timer(0.1, self._on_timer)
        self.get_logger().info(f'monitoring {world_file}: timeout {self.timeout_s} s')

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name == 'timeout_s':
                self.timeout_s = float(p.value)
            elif p.name == 'settle_s':
                self.settle_s = float(p.value)
            elif p.name == 'robot_length_m':
                self.tracker.footprint = replace(self.tracker.footprint, length_m=float(p.value))
            elif p.name == 'robot_width_m':
                self.tracker.footprint = replace(self.tracker.footprint, width_m=float(p.value))
        return SetParametersResult(successful=True)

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
        self.tracker.on_odom(self._now(), p.x, p.y, yaw)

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
        print('MISSION ' + json.dumps(summary.to_json()), flush=True)
        self.get_logger().info(
            f'{summary.outcome}: time {summary.time_s:.2f} s, path {summary.path_length_m:.2f} m,'
            f' min clearance {summary.min_clearance_m} m, final distance '
            f'{summary.final_distance_m:.3f} m')
        if self.output_dir is not None:
            self.output_dir.mkdir(parents=True, exist_ok=True)
            (self.output_dir / 'summary.json').write_text(
                json.dumps(summary.to_json(), indent=2) + '\n')
            track = {'path': [asdict(s) for s in self.tracker.path],
                     'forces': [asdict(s) for s in self.tracker.forces]}
            (self.output_dir / 'track.json').write_text(json.dumps(track) + '\n')
        if self.tracker.outcome is Outcome.TIMEOUT:
            self.get_logger().error(f'no end of mission within {self.timeout_s} s; last planner '
                                    f'state {summary.planner_state}: {summary.planner_detail}')


def main(args: list[str] | None = None) -> None:
    """Run the monitor until the mission ends; exit status 0 only on a safe REACHED."""
    rclpy.init(args=args)
    try:
        node = MissionMonitor()
    except WorldError as exc:
        print(f'mission_monitor: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    code = 1
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == '__main__':
    main()
