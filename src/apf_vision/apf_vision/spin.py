"""The Jazzy spin-and-shutdown idiom shared by the package's nodes."""
from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node


def spin_until_shutdown(node: Node) -> None:
    """Spin ``node`` until Ctrl-C or SIGTERM, then destroy it and shut rclpy down."""
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        if rclpy.ok():
            raise  # else: a publish raced the SIGTERM shutdown, which is not an error
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
