"""Clients of the live view for the tests: a Foxglove WebSocket client and a page-socket client.

The Foxglove client implements the public protocol (github.com/foxglove/ws-protocol): JSON text
ops ``serverInfo``/``advertise`` from the server, ``subscribe`` from the client, binary
``MessageData`` frames (opcode 0x01, uint32 subscription id, uint64 log time [ns], payload). It
decodes the CDR payload with nothing but the schema the server advertised (``mcap_ros2``), as a
Foxglove app with no ROS installed would.
"""
from __future__ import annotations

import asyncio
import contextlib
import json
import os
import socket
import struct
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import websockets
from mcap_ros2._dynamic import generate_dynamic

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
OP_MESSAGE_DATA = 0x01


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


@dataclass
class Received:
    """One decoded message."""

    topic: str
    log_time_ns: int
    msg: Any
    size: int


@dataclass
class FoxgloveClient:
    """A minimal Foxglove WebSocket client (asyncio)."""

    url: str
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[int, dict[str, Any]] = field(default_factory=dict)
    subprotocol: str = ''
    _ws: Any = None
    _subs: dict[int, dict[str, Any]] = field(default_factory=dict)
    _decoders: dict[int, Callable[[bytes], Any]] = field(default_factory=dict)

    async def connect(self, timeout_s: float = 20.0) -> None:
        """Connect (retrying until the server listens) and read serverInfo."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self._ws = await websockets.connect(self.url, subprotocols=SUBPROTOCOLS,
                                                    max_size=None, open_timeout=5)
                break
            except (OSError, websockets.InvalidHandshake):
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.2)
        self.subprotocol = str(self._ws.subprotocol)
        while not self.server_info:
            await self._read_one(deadline)

    async def close(self) -> None:
        """Close the connection."""
        if self._ws is not None:
            await self._ws.close()

    def channel_for(self, topic: str) -> dict[str, Any] | None:
        """The advertised channel of ``topic``."""
        return next((c for c in self.channels.values() if c['topic'] == topic), None)

    async def subscribe(self, topics: Iterable[str], timeout_s: float = 20.0) -> None:
        """Wait until every topic is advertised, then subscribe to each."""
        deadline = time.monotonic() + timeout_s
        wanted = list(topics)
        while any(self.channel_for(t) is None for t in wanted):
            await self._read_one(deadline)
        subs = []
        for i, t in enumerate(wanted, start=1):
            ch = self.channel_for(t)
            assert ch is not None
            self._subs[i] = ch
            name, text = ch['schemaName'], ch['schema']
            self._decoders[i] = generate_dynamic(name, text)[name]
            subs.append({'id': i, 'channelId': ch['id']})
        await self._ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    async def next_message(self, timeout_s: float) -> Received:
        """The next subscribed message, decoded with its advertised schema."""
        deadline = time.monotonic() + timeout_s
        while True:
            got = await self._read_one(deadline)
            if got is not None:
                return got

    async def _read_one(self, deadline: float) -> Received | None:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError('no message from the Foxglove server in time')
        raw = await asyncio.wait_for(self._ws.recv(), remaining)
        if isinstance(raw, str):
            op = json.loads(raw)
            if op.get('op') == 'serverInfo':
                self.server_info = op
            elif op.get('op') == 'advertise':
                for ch in op['channels']:
                    self.channels[int(ch['id'])] = ch
            elif op.get('op') == 'unadvertise':
                for cid in op['channelIds']:
                    self.channels.pop(int(cid), None)
            return None
        if raw[0] != OP_MESSAGE_DATA:
            return None
        sub_id, log_time = struct.unpack_from('<IQ', raw, 1)
        payload = bytes(raw[13:])
        ch = self._subs[sub_id]
        return Received(ch['topic'], log_time, self._decoders[sub_id](payload), len(payload))


class PageSocket:
    """The page's own WebSocket (``/ws``), as a non-browser client would use it."""

    def __init__(self, port: int, origin: str | None = None) -> None:
        self.url = f'ws://127.0.0.1:{port}/ws'
        self.origin = origin
        self.hello: dict[str, Any] = {}
        self.last_state: dict[str, Any] = {}
        self._ws: Any = None

    async def connect(self, timeout_s: float = 20.0) -> None:
        """Connect (retrying until the page listens) and read hello."""
        deadline = time.monotonic() + timeout_s
        headers = {'Origin': self.origin} if self.origin else None
        while True:
            try:
                self._ws = await websockets.connect(self.url, additional_headers=headers,
                                                    max_size=None, open_timeout=5)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.2)
        self.hello = json.loads(await asyncio.wait_for(self._ws.recv(), timeout_s))

    async def close(self) -> None:
        """Close the socket."""
        if self._ws is not None:
            await self._ws.close()

    async def call(self, action: str, token: str | None = None, rid: int = 1,
                   timeout_s: float = 10.0) -> dict[str, Any]:
        """Press a button; return the server's result."""
        req: dict[str, Any] = {'op': 'call', 'id': rid, 'action': action}
        if token is not None:
            req['token'] = token
        await self._ws.send(json.dumps(req))
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f'page socket: condition not met in {timeout_s} s '
                                   f'(last state: {self.last_state.get("status")})')
            raw = await asyncio.wait_for(self._ws.recv(), remaining)
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg.get('op') == 'state':
                    self.last_state = msg
                elif msg.get('op') == 'result' and msg.get('id') == rid:
                    return dict(msg)

    async def state_until(self, cond: Callable[[dict[str, Any]], bool],
                          timeout_s: float) -> dict[str, Any]:
        """Read state messages until ``cond`` holds for one; return it."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f'page socket: condition not met in {timeout_s} s '
                                   f'(last state: {self.last_state.get("status")})')
            raw = await asyncio.wait_for(self._ws.recv(), remaining)
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg.get('op') == 'state':
                    self.last_state = msg
                    if cond(msg):
                        return dict(msg)


# --- the real browser ------------------------------------------------------------------------
# Debian's chromium, never a browser download (there is no internet here, and `playwright
# install` is not used): tools/ensure_chromium.sh installs it.
CHROMIUM_FLAGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic',
                  '--no-first-run', '--disable-background-networking',
                  '--disable-component-update', '--disable-sync']


def chromium_path() -> str | None:
    """Debian's chromium, if installed (``tools/ensure_chromium.sh`` installs it)."""
    for p in ('/usr/bin/chromium', '/usr/bin/chromium-browser'):
        if os.access(p, os.X_OK):
            return p
    return None


def port_open(port: int) -> bool:
    """Whether something accepts TCP connections on 127.0.0.1:``port``."""
    try:
        with socket.create_connection(('127.0.0.1', port), timeout=0.5):
            return True
    except OSError:
        return False


@contextlib.contextmanager
def chromium(profile_dir: Path) -> Iterator[Any]:
    """A Playwright context of Debian's chromium with a new, empty profile in ``profile_dir``."""
    from playwright.sync_api import sync_playwright
    exe = chromium_path()
    assert exe is not None, 'Debian chromium is not installed: run tools/ensure_chromium.sh'
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(profile_dir), executable_path=exe, headless=True, args=CHROMIUM_FLAGS,
            viewport={'width': 1280, 'height': 1000})
        try:
            yield ctx
        finally:
            ctx.close()
