"""view_node in a real rclpy graph (one process): subscribes only what is watched, forwards CDR
unchanged to Foxglove, feeds the page, and the page's buttons call the services."""
from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import rclpy
import websockets
from apf_view.view_node import ViewNode
from mcap_ros2._dynamic import generate_dynamic
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger

from apf_msgs.msg import PlannerStatus

WEB = Path(__file__).resolve().parents[1] / 'web'


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def _until(cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.02)


@pytest.fixture
def graph() -> Iterator[dict[str, Any]]:
    fox, page = _free_port(), _free_port()
    rclpy.init(args=['--ros-args', '-p', f'page_port:={page}', '-p', f'foxglove_port:={fox}'])
    view = ViewNode(web_dir=WEB)
    robot = Node('fake_robot')
    calls: list[str] = []

    def on_pause(_req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        calls.append('pause')
        resp.success, resp.message = True, 'paused: robot stopped'
        return resp

    robot.create_service(Trigger, '/planner_node/pause', on_pause)
    status_pub = robot.create_publisher(PlannerStatus, 'apf/status', 10)
    odom_pub = robot.create_publisher(Odometry, 'odom', 10)

    def publish() -> None:
        s = PlannerStatus(state=PlannerStatus.MOVING, method='robust', detail='driving')
        s.attractive.x = 1.0
        s.distance_to_goal = 1.5
        status_pub.publish(s)
        o = Odometry()
        o.header.frame_id = 'odom'
        o.pose.pose.position.x = 0.5
        o.pose.pose.orientation.w = 1.0
        odom_pub.publish(o)

    robot.create_timer(0.05, publish)
    cam_pub = robot.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
    dbg_pub = robot.create_publisher(Image, 'apf/debug_image', qos_profile_sensor_data)
    frame = [0]

    def publish_images() -> None:                     # a 30 Hz camera, 64x48 bgr8
        frame[0] += 1
        img = Image(width=64, height=48, encoding='bgr8', step=192)
        img.header.frame_id = f'frame{frame[0]}'
        img.data = bytes([frame[0] % 256]) * (192 * 48)
        cam_pub.publish(img)
        dbg_pub.publish(img)

    robot.create_timer(1.0 / 30.0, publish_images)
    ex = EventsExecutor()              # as view_node's main() runs it (run_nodes: spin_once)
    ex.add_node(view)
    ex.add_node(robot)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.1)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        yield {'view': view, 'robot': robot, 'page': page, 'fox': fox, 'calls': calls}
    finally:
        stop.set()
        spinner.join(5.0)
        ex.shutdown()
        view.destroy_node()
        robot.destroy_node()
        rclpy.try_shutdown()


def _subscribers(node: Node, topic: str) -> int:
    return int(node.count_subscribers(topic))


def test_page_subscribes_while_open_and_its_button_calls_the_service(graph: dict[str, Any]
                                                                     ) -> None:
    robot = graph['robot']
    # The view is discovered (its button clients are seen) and subscribes to nothing.
    _until(lambda: robot.count_clients('/planner_node/pause') == 1, 10.0, 'the view node')
    assert _subscribers(robot, '/apf/status') == 0, 'nobody watches: no status subscription'
    assert _subscribers(robot, '/odom') == 0, 'nobody watches: no odometry subscription'

    async def page() -> tuple[dict[str, Any], dict[str, Any]]:
        async with websockets.connect(f'ws://127.0.0.1:{graph["page"]}/ws') as ws:
            json.loads(await ws.recv())
            path: list[list[float]] = []          # the page gets only the new points each time
            while True:
                raw = await asyncio.wait_for(ws.recv(), 10)
                if isinstance(raw, bytes):
                    continue                        # a JPEG frame
                state = json.loads(raw)
                if state.get('op') == 'state':
                    path += state['path']['pts']
                    if state['status'] is not None and path:
                        break
            state['path']['pts'] = path
            await asyncio.to_thread(_until, lambda: _subscribers(robot, '/apf/status') == 1,
                                    5.0, 'the status subscription while the page is open')
            await ws.send(json.dumps({'op': 'call', 'id': 3, 'action': 'pause'}))
            while True:
                raw = await asyncio.wait_for(ws.recv(), 10)
                m = json.loads(raw) if isinstance(raw, str) else {}
                if m.get('op') == 'result':
                    return state, m

    state, result = asyncio.run(page())
    assert state['status']['state_name'] == 'MOVING' and state['status']['detail'] == 'driving'
    assert state['pose']['x'] == 0.5 and state['path']['pts'][0] == [0.5, 0.0]
    assert result == {'op': 'result', 'id': 3, 'action': 'pause', 'ok': True,
                      'message': 'paused: robot stopped'}
    assert graph['calls'] == ['pause']
    _until(lambda: _subscribers(robot, '/apf/status') == 0, 5.0,
           'the status subscription to go when the page closes')


async def _fox_subscribe(ws: Any, topic: str, sub_id: int) -> dict[str, Any]:
    """Wait for ``topic``'s channel to be advertised, subscribe as ``sub_id``; the channel."""
    channels: dict[str, Any] = {}
    while topic not in channels:
        m = await asyncio.wait_for(ws.recv(), 10)
        if isinstance(m, str) and json.loads(m)['op'] == 'advertise':
            channels.update({c['topic']: c for c in json.loads(m)['channels']})
    ch = channels[topic]
    await ws.send(json.dumps({'op': 'subscribe',
                              'subscriptions': [{'id': sub_id, 'channelId': ch['id']}]}))
    return ch


def test_foxglove_gets_the_cdr_bytes_while_subscribed(graph: dict[str, Any]) -> None:
    robot = graph['robot']

    async def fox() -> Any:
        async with websockets.connect(f'ws://127.0.0.1:{graph["fox"]}',
                                      subprotocols=['foxglove.sdk.v1']) as ws:
            ch = await _fox_subscribe(ws, '/apf/status', 9)
            while True:
                m = await asyncio.wait_for(ws.recv(), 10)
                if isinstance(m, bytes) and m[0] == 1:
                    assert struct.unpack_from('<I', m, 1)[0] == 9
                    await asyncio.to_thread(
                        _until, lambda: _subscribers(robot, '/apf/status') == 1, 5.0,
                        'the status subscription while Foxglove watches')
                    decode = generate_dynamic(ch['schemaName'], ch['schema'])[ch['schemaName']]
                    return decode(m[13:])

    msg = asyncio.run(fox())
    assert (msg.state, msg.method, msg.attractive.x) == (PlannerStatus.MOVING, 'robust', 1.0)
    _until(lambda: _subscribers(robot, '/apf/status') == 0, 5.0,
           'the status subscription to go when the client leaves')


def test_a_namespaced_view_watches_its_robot() -> None:
    rclpy.init(args=['--ros-args', '-r', '__ns:=/robot1', '-p', f'page_port:={_free_port()}',
                     '-p', f'foxglove_port:={_free_port()}'])
    try:
        view = ViewNode(web_dir=WEB)
        hello = view.hello()
        assert hello['actions']['pause'] == '/robot1/planner_node/pause'
        assert hello['actions']['estop'] == '/robot1/driver_node/estop'
        assert {'/robot1/apf/status', '/robot1/odom', '/diagnostics'} <= set(hello['topics'])
        assert hello['image_topic'] == '/robot1/apf/debug_image'
        view.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_images_go_out_at_image_rate_hz_and_as_jpeg_to_the_page(graph: dict[str, Any]) -> None:
    async def fox() -> list[tuple[int, Any]]:
        async with websockets.connect(f'ws://127.0.0.1:{graph["fox"]}',
                                      subprotocols=['foxglove.sdk.v1']) as ws:
            ch = await _fox_subscribe(ws, '/camera/image_raw', 1)
            decode = generate_dynamic(ch['schemaName'], ch['schema'])[ch['schemaName']]
            got: list[tuple[int, Any]] = []
            while len(got) < 12:
                m = await asyncio.wait_for(ws.recv(), 10)
                if isinstance(m, bytes) and m[0] == 1:
                    got.append((struct.unpack_from('<Q', m, 5)[0], decode(m[13:])))
            return got

    got = asyncio.run(fox())
    span_s = (got[-1][0] - got[2][0]) * 1e-9
    rate = (len(got) - 3) / span_s
    assert 4.0 < rate < 5.6, f'{rate:.2f} Hz from a 30 Hz camera, image_rate_hz 5'
    assert all((m.width, m.height, len(m.data)) == (64, 48, 192 * 48) for _, m in got)
    assert len({m.header.frame_id for _, m in got}) == len(got)      # newest frames, no repeats

    async def page() -> list[bytes]:
        async with websockets.connect(f'ws://127.0.0.1:{graph["page"]}/ws') as ws:
            frames: list[bytes] = []
            while len(frames) < 3:
                m = await asyncio.wait_for(ws.recv(), 10)
                if isinstance(m, bytes):
                    frames.append(m)
            return frames

    frames = asyncio.run(page())
    assert all(f[:2] == b'\xff\xd8' for f in frames)                 # JPEG
