"""A kinematic stand-in for the base: integrates /cmd_vel (holonomic) into /odom at 50 Hz.

Used to make the sample bag (fake camera + detector + planner in a closed loop without the driver
and the mock microcontroller). A command older than 0.5 s counts as zero, like the driver's
timeout. Odometry starts at the origin of odom (the world's start pose, docs/CONTRACTS.md).
"""
from __future__ import annotations

import math

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile

PERIOD_S = 0.02  # [s]
CMD_TIMEOUT_S = 0.5  # [s]


def main() -> None:
    rclpy.init()
    node = rclpy.create_node('kinematic_base')
    pub = node.create_publisher(Odometry, '/odom', QoSProfile(depth=10))
    state = {'x': 0.0, 'y': 0.0, 'yaw': 0.0}
    last: dict[str, object] = {'cmd': Twist(), 't': -1e9}
    clock = node.get_clock()

    def on_cmd(msg: Twist) -> None:
        last['cmd'], last['t'] = msg, clock.now().nanoseconds * 1e-9

    def tick() -> None:
        now = clock.now()
        cmd = last['cmd'] if now.nanoseconds * 1e-9 - float(last['t']) < CMD_TIMEOUT_S \
            else Twist()
        assert isinstance(cmd, Twist)
        c, s = math.cos(state['yaw']), math.sin(state['yaw'])
        state['x'] += (c * cmd.linear.x - s * cmd.linear.y) * PERIOD_S
        state['y'] += (s * cmd.linear.x + c * cmd.linear.y) * PERIOD_S
        state['yaw'] += cmd.angular.z * PERIOD_S
        odom = Odometry(child_frame_id='base_link')
        odom.header.frame_id = 'odom'
        odom.header.stamp = now.to_msg()
        odom.pose.pose.position.x, odom.pose.pose.position.y = state['x'], state['y']
        odom.pose.pose.orientation.z = math.sin(state['yaw'] / 2)
        odom.pose.pose.orientation.w = math.cos(state['yaw'] / 2)
        odom.twist.twist = cmd
        pub.publish(odom)

    node.create_subscription(Twist, '/cmd_vel', on_cmd, QoSProfile(depth=1))
    node.create_timer(PERIOD_S, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
