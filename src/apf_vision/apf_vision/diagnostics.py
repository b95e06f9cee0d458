"""Building diagnostic_msgs/DiagnosticArray messages for the vision nodes."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def status_array(node: Node, name: str, level: bytes, message: str,
                 values: dict[str, object]) -> DiagnosticArray:
    """One DiagnosticStatus named ``<node>: <name>``, stamped now."""
    st = DiagnosticStatus(level=level, name=f'{node.get_name()}: {name}', message=message,
                          hardware_id=node.get_name())
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    arr.status = [st]
    return arr
