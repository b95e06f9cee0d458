"""Start the moving world's clock now: set fake_camera_node's world_start_s once it renders.

Waits for the first /camera/camera_info (the camera is up and rendering), sets
``/fake_camera_node`` parameter ``world_start_s`` to the current ROS time plus the delay given as
the first argument [s], prints ``{"world_start_s": value}`` and exits 0 (3 on timeout, the
second argument [s]). The caller gives the mission monitor the same value.
"""
from __future__ import annotations

import json
import sys
import time

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo


def main() -> None:
    """Command line: delay [s], timeout [s]."""
    delay_s, timeout_s = float(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('set_world_start')
    seen: list[CameraInfo] = []
    node.create_subscription(CameraInfo, '/camera/camera_info', seen.append,
                             qos_profile_sensor_data)
    client = node.create_client(SetParameters, '/fake_camera_node/set_parameters')
    deadline = time.monotonic() + timeout_s
    while not seen and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not seen or not client.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic())):
        print(json.dumps({'error': 'no camera or no parameter service'}), flush=True)
        sys.exit(3)
    value = node.get_clock().now().nanoseconds * 1e-9 + delay_s
    req = SetParameters.Request(parameters=[Parameter(name='world_start_s', value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    future = client.call_async(req)
    while not future.done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    ok = future.done() and future.result() is not None and \
        all(r.successful for r in future.result().results)
    print(json.dumps({'world_start_s': value, 'ok': ok}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    sys.exit(0 if ok else 3)


if __name__ == '__main__':
    main()
