"""The page server with a stand-in backend: HTTP, the socket protocol, the button rules."""
from __future__ import annotations

import asyncio
import concurrent.futures
import json
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import websockets
from apf_view.access import AccessPolicy
from apf_view.page_server import PageServer
from apf_view.scene import DrivenPath

WEB = Path(__file__).resolve().parents[1] / 'web'


class FakeBackend:
    def __init__(self) -> None:
        self.path = DrivenPath(0.01, 1000)
        self.seq, self.jpeg_calls, self.pages = 0, 0, 0
        self.calls: list[str] = []
        self.answer: tuple[bool, str] | None = (True, 'paused: robot stopped')

    def hello(self) -> dict[str, Any]:
        return {'state_names': {'0': 'IDLE'}, 'actions': {'pause': '/planner_node/pause'}}

    def snapshot(self) -> dict[str, Any]:
        return {'status': None, 'image_seq': self.seq}

    def path_since(self, epoch: int, count: int) -> tuple[int, int, list[tuple[float, float]]]:
        return self.path.since(epoch, count)

    def latest_jpeg(self) -> tuple[int, bytes] | None:
        self.jpeg_calls += 1
        return (self.seq, b'\xff\xd8jpeg%d' % self.seq) if self.seq else None

    def call(self, action: str) -> concurrent.futures.Future[tuple[bool, str]]:
        self.calls.append(action)
        fut: concurrent.futures.Future[tuple[bool, str]] = concurrent.futures.Future()
        if self.answer is not None:
            fut.set_result(self.answer)
        return fut

    def pages_changed(self, opened: bool) -> None:
        self.pages += 1 if opened else -1


@pytest.fixture
def server(request: pytest.FixtureRequest) -> Iterator[tuple[PageServer, FakeBackend]]:
    token, loopback = getattr(request, 'param', ('', True))
    backend = FakeBackend()
    logs: list[str] = []
    srv = PageServer('127.0.0.1', 0, WEB, backend, policy=AccessPolicy(token, loopback),
                     rate_hz=lambda: 50.0, image_rate_hz=lambda: 50.0,
                     call_timeout_s=lambda: 0.5, log=logs.append)
    srv.start()
    try:
        yield srv, backend
    finally:
        srv.stop()


def _get(port: int, path: str) -> tuple[int, dict[str, str], bytes]:
    try:
        with urllib.request.urlopen(f'http://127.0.0.1:{port}{path}', timeout=5) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def test_static_files_and_state_over_http(server: tuple[PageServer, FakeBackend]) -> None:
    srv, _ = server
    status, headers, body = _get(srv.port, '/')
    assert status == 200 and headers['Content-Type'].startswith('text/html')
    assert b'<canvas id="topview"' in body
    assert "connect-src 'self'" in headers['Content-Security-Policy']
    status, headers, body = _get(srv.port, '/app.js?v=1')
    assert status == 200 and 'javascript' in headers['Content-Type']
    assert _get(srv.port, '/../setup.py')[0] == 404
    status, _, body = _get(srv.port, '/api/state')
    assert status == 200 and json.loads(body)['hello']['state_names'] == {'0': 'IDLE'}


def test_socket_pushes_state_path_increments_and_new_images_only(
        server: tuple[PageServer, FakeBackend]) -> None:
    srv, backend = server
    for k in range(5):
        backend.path.add(0.1 * k, 0.0)

    async def run() -> None:
        async with websockets.connect(f'ws://127.0.0.1:{srv.port}/ws') as ws:
            hello = json.loads(await ws.recv())
            assert hello['op'] == 'hello' and hello['controls'] and not hello['token_required']
            first = json.loads(await ws.recv())
            assert first['path'] == {'epoch': 0, 'start': 0,
                                     'pts': [[round(0.1 * k, 3), 0.0] for k in range(5)]}
            backend.path.add(1.0, 0.0)
            backend.seq = 1
            images, paths = [], []
            while len(images) < 1 or len(paths) < 3:
                m = await asyncio.wait_for(ws.recv(), 5)
                if isinstance(m, bytes):
                    images.append(m)
                else:
                    paths.append(json.loads(m)['path'])
            assert images == [b'\xff\xd8jpeg1']
            new = [p for p in paths if p['pts']]
            assert new == [{'epoch': 0, 'start': 5, 'pts': [[1.0, 0.0]]}]   # only the new point
            assert backend.pages == 1
    asyncio.run(run())
    deadline = time.monotonic() + 5.0                 # the server sees the close a bit later
    while backend.pages != 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert backend.pages == 0


def test_button_allowed_on_loopback(server: tuple[PageServer, FakeBackend]) -> None:
    srv, backend = server

    async def run() -> dict[str, Any]:
        async with websockets.connect(f'ws://127.0.0.1:{srv.port}/ws') as ws:
            await ws.recv()
            await ws.send(json.dumps({'op': 'call', 'id': 7, 'action': 'pause'}))
            while True:
                m = json.loads(await asyncio.wait_for(ws.recv(), 5))
                if m['op'] == 'result':
                    return dict(m)
    r = asyncio.run(run())
    assert r == {'op': 'result', 'id': 7, 'action': 'pause', 'ok': True,
                 'message': 'paused: robot stopped'}
    assert backend.calls == ['pause']


async def _press(port: int, req: dict[str, Any], origin: str | None = None) -> dict[str, Any]:
    headers = {'Origin': origin} if origin else None
    async with websockets.connect(f'ws://127.0.0.1:{port}/ws', additional_headers=headers) as ws:
        hello = json.loads(await ws.recv())
        await ws.send(json.dumps({'op': 'call', 'id': 1, **req}))
        while True:
            m = json.loads(await asyncio.wait_for(ws.recv(), 5))
            if m['op'] in ('result', 'error'):
                return {'hello': hello, **m}


@pytest.mark.parametrize('server', [('s3cret', False)], indirect=True)
def test_token_required_refuses_without_calling(server: tuple[PageServer, FakeBackend]) -> None:
    srv, backend = server
    for req in ({'action': 'resume'}, {'action': 'resume', 'token': 'wrong'},
                {'action': 'resume', 'token': 42}):
        r = asyncio.run(_press(srv.port, req))
        assert r['hello']['token_required'] and not r['ok'] and 'token' in r['message']
    assert backend.calls == [] and srv.refused == 3
    r = asyncio.run(_press(srv.port, {'action': 'resume', 'token': 's3cret'}))
    assert r['ok'] and backend.calls == ['resume']


@pytest.mark.parametrize('server', [('', False)], indirect=True)
def test_network_without_token_is_read_only(server: tuple[PageServer, FakeBackend]) -> None:
    srv, backend = server
    r = asyncio.run(_press(srv.port, {'action': 'estop', 'token': 'x'}))
    assert not r['hello']['controls'] and not r['ok'] and 'read-only' in r['message']
    assert backend.calls == []


def test_cross_origin_socket_refused(server: tuple[PageServer, FakeBackend]) -> None:
    srv, backend = server
    with pytest.raises(websockets.InvalidStatus) as exc:
        asyncio.run(_press(srv.port, {'action': 'estop'}, origin='http://evil.example'))
    assert exc.value.response.status_code == 403 and backend.calls == []
    r = asyncio.run(_press(srv.port, {'action': 'estop'},
                           origin=f'http://127.0.0.1:{srv.port}'))
    assert r['ok'] and backend.calls == ['estop']


def test_unanswered_call_times_out_and_bad_requests_get_errors(
        server: tuple[PageServer, FakeBackend]) -> None:
    srv, backend = server
    backend.answer = None
    r = asyncio.run(_press(srv.port, {'action': 'pause'}))
    assert not r['ok'] and 'no answer within 0.5 s' in r['message']
    r = asyncio.run(_press(srv.port, {'op': 'drive', 'action': 'pause'}))
    assert r['op'] == 'error' and 'unknown op' in r['message']
