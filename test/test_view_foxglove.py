"""The Foxglove bridge in the launched simulation, seen by a Foxglove WebSocket client.

``sim.launch.yaml view:=true`` starts view_node with the five processes of the robot. A client
that knows only the public protocol and the schemas the server advertises subscribes to
``/apf/status`` and ``/apf/detections`` (and the camera image), decodes the CDR and watches the
planner reach the target.
"""
from __future__ import annotations

import asyncio
import math
import re
from pathlib import Path

from sim_stack import SimStack
from view_clients import FoxgloveClient, Received, free_port


def _constant(schema: str, name: str, section: str = '') -> int:
    """The value of ``uint8 NAME=V`` in a ros2msg schema: the top-level part or ``MSG: section``."""
    parts = schema.split('=' * 80)
    text = parts[0] if not section else next(
        p for p in parts[1:] if p.lstrip('\n').startswith(f'MSG: {section}\n'))
    m = re.search(rf'^\s*uint8\s+{name}\s*=\s*(\d+)', text, re.M)
    assert m, f'{name} is not a constant of the advertised schema'
    return int(m.group(1))


def test_foxglove_client_sees_the_mission_reach_the_target(procs, tmp_path: Path) -> None:
    fox_port, page_port = free_port(), free_port()
    stack = SimStack.launch(procs, tmp_path, 'fig10', extra_args=[
        'view:=true', f'foxglove_port:={fox_port}', f'view_port:={page_port}'], processes=6)
    assert 'view_node' in stack.pids

    async def watch() -> tuple[FoxgloveClient, list[Received]]:
        client = FoxgloveClient(f'ws://127.0.0.1:{fox_port}')
        await client.connect(timeout_s=30.0)
        await client.subscribe(['/apf/status', '/apf/detections', '/camera/image_raw'],
                               timeout_s=20.0)
        reached = _constant(client.channel_for('/apf/status')['schema'], 'REACHED')
        got: list[Received] = []
        try:
            while True:
                r = await client.next_message(timeout_s=60.0)
                got.append(r)
                if r.topic == '/apf/status' and r.msg.state == reached:
                    # a little more, so the image rate is measured over a longer span
                    loop = asyncio.get_running_loop()
                    end = loop.time() + 1.0
                    while loop.time() < end:
                        got.append(await client.next_message(timeout_s=5.0))
                    return client, got
        finally:
            await client.close()

    client, got = asyncio.run(asyncio.wait_for(watch(), 120.0))
    assert client.subprotocol == 'foxglove.sdk.v1'
    status_ch = client.channel_for('/apf/status')
    assert status_ch is not None
    assert (status_ch['encoding'], status_ch['schemaEncoding'], status_ch['schemaName']) == (
        'cdr', 'ros2msg', 'apf_msgs/msg/PlannerStatus')
    det_schema = client.channel_for('/apf/detections')['schema']
    assert 'MSG: apf_msgs/msg/DetectedObject' in det_schema  # nested types travel with it

    statuses = [r.msg for r in got if r.topic == '/apf/status']
    states = [s.state for s in statuses]
    reached = _constant(status_ch['schema'], 'REACHED')
    moving = _constant(status_ch['schema'], 'MOVING')
    assert states[-1] == reached, states[-20:]
    assert moving in states, 'never saw MOVING before REACHED'
    assert statuses[-1].method == 'robust'
    assert statuses[-1].distance_to_goal < 1.0

    dets = [r.msg for r in got if r.topic == '/apf/detections']
    target = _constant(det_schema, 'TARGET', 'apf_msgs/msg/DetectedObject')
    assert dets and all(d.header.frame_id == 'base_link' for d in dets)
    seen = [o for d in dets for o in d.objects if o.kind == target]
    assert seen, 'no detection of the target decoded'
    # decoded values are the detector's: finite, in front of the camera, confidence in [0, 1]
    bad = [(o.position.x, o.position.y, o.radius, o.confidence) for o in seen
           if not (math.isfinite(o.radius) and o.radius > 0.0 and 0.0 < o.position.x < 50.0
                   and 0.0 <= o.confidence <= 1.0)]
    assert not bad, bad[:10]

    # Images: decoded from CDR like the rest, throttled from the camera's 15 Hz to 5 Hz.
    images = [r for r in got if r.topic == '/camera/image_raw']
    assert len(images) >= 5, f'only {len(images)} images'
    assert (images[0].msg.width, images[0].msg.height, images[0].msg.encoding) == (
        640, 480, 'bgr8')
    assert len(images[0].msg.data) == 640 * 480 * 3
    span_s = (images[-1].log_time_ns - images[0].log_time_ns) * 1e-9
    rate = (len(images) - 1) / span_s
    assert 3.0 < rate < 5.5, f'image rate {rate:.2f} Hz, expected ≤ 5 Hz (image_rate_hz)'
