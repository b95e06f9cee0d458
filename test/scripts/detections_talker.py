"""Publish a fixed apf_msgs/Detections on /apf/detections at 20 Hz until SIGTERM."""
from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException

from apf_msgs.msg import DetectedObject, Detections


def make_detections() -> Detections:
    msg = Detections()
    msg.header.frame_id = 'base_link'
    for kind, x, y, r in ((DetectedObject.TARGET, 2.5, -0.25, 0.05),
                          (DetectedObject.OBSTACLE, 1.25, 0.5, 0.1)):
        obj = DetectedObject(kind=kind, radius=r, confidence=0.75)
        obj.position.x, obj.position.y = x, y
        obj.pixel.x, obj.pixel.y = 320.0 + 100 * y, 240.0 - 10 * x
        msg.objects.append(obj)
    return msg


def main() -> None:
    rclpy.init()
    node = rclpy.create_node('detections_talker')
    pub = node.create_publisher(Detections, '/apf/detections', 10)
    msg = make_detections()
    seq = 0

    def tick() -> None:
        nonlocal seq
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.objects[0].position.z = float(seq)  # lets the listener see distinct messages
        seq += 1
        pub.publish(msg)

    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
