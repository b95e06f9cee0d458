"""The live page's server: static files over HTTP and one WebSocket (``/ws``) per open page.

Runs its own asyncio loop in a thread (``websockets``), so nothing here ever blocks the ROS
executor. Over the socket the server pushes, at ``rate_hz``, the state as JSON (only the new
points of the driven path) and, when a new frame exists, the image as a binary JPEG message; the
page sends button requests and gets one result per request. Protocol (JSON text messages):

- server → page ``{"op": "hello", ...}`` once, ``{"op": "state", ...}`` at the page rate,
  ``{"op": "result", "id", "action", "ok", "message"}`` per request; binary: one JPEG frame.
- page → server ``{"op": "call", "id": N, "action": "pause|resume|estop|clear_estop",
  "token": "..."}``.

A request is checked by :class:`~apf_view.access.AccessPolicy` before anything is called; a
handshake from another web site (``Origin`` not this page) is refused. No ROS imports: the node is
behind :class:`PageBackend`.
"""
from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import logging
import mimetypes
import threading
import time
from collections.abc import Callable
from http import HTTPStatus
from pathlib import Path
from typing import Any, Protocol

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from apf_view.access import AccessPolicy, same_origin

CallResult = tuple[bool, str]
PROTOCOL_VERSION = 1
_STATIC = {'/': 'index.html', '/index.html': 'index.html', '/app.js': 'app.js',
           '/style.css': 'style.css'}
# The page loads nothing from anywhere else (it also works with no internet at all).
_CSP = ("default-src 'self'; img-src 'self' blob: data:; connect-src 'self'; "
        "style-src 'self'; script-src 'self'; frame-ancestors 'none'")


class PageBackend(Protocol):
    """What the page server needs from the node (every method is called off the ROS thread)."""

    def hello(self) -> dict[str, Any]:
        """Static facts for the page: state names, footprint, services, topics."""

    def snapshot(self) -> dict[str, Any]:
        """The scene now (:meth:`apf_view.scene.Scene.snapshot`), plus ``image_seq``."""

    def path_since(self, epoch: int, count: int) -> tuple[int, int, list[tuple[float, float]]]:
        """New driven-path points for a page holding ``count`` points of ``epoch``."""

    def latest_jpeg(self) -> tuple[int, bytes] | None:
        """``(seq, jpeg)`` of the newest frame (may encode; called in a worker thread)."""

    def call(self, action: str) -> concurrent.futures.Future[CallResult]:
        """Call the action's service; the future gets ``(success, message)``."""

    def pages_changed(self, opened: bool) -> None:
        """A page connected (True) or disconnected (False)."""


class PageServer:
    """HTTP + WebSocket server of the live page, in its own thread.

    Args:
        host: address to bind.
        port: TCP port (0: any free port; see :attr:`port` after :meth:`start`).
        web_dir: folder with index.html, app.js, style.css.
        backend: the node side.
        policy: who may press the buttons.
        rate_hz: state push rate [Hz] (a callable, so a parameter change applies at once).
        image_rate_hz: largest image rate [Hz] (callable).
        call_timeout_s: a button's service call fails after this long [s] (callable).
        log: warnings (refused requests, dropped connections).
    """

    def __init__(self, host: str, port: int, web_dir: Path, backend: PageBackend, *,
                 policy: AccessPolicy, rate_hz: Callable[[], float],
                 image_rate_hz: Callable[[], float], call_timeout_s: Callable[[], float],
                 log: Callable[[str], None]) -> None:
        self.host, self._port = host, port
        self.web_dir = web_dir
        self.backend = backend
        self.policy = policy
        self._rate_hz, self._image_rate_hz = rate_hz, image_rate_hz
        self._call_timeout_s = call_timeout_s
        self._log = log
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: Server | None = None
        self._thread: threading.Thread | None = None
        self._stopped: asyncio.Event | None = None
        self.refused = 0            # button requests refused (token, read-only, origin)
        for name in set(_STATIC.values()):
            if not (web_dir / name).is_file():
                raise FileNotFoundError(f'page asset {web_dir / name} is missing: rebuild '
                                        'apf_view (colcon build --packages-select apf_view)')

    @property
    def port(self) -> int:
        """The port the server listens on (after :meth:`start`)."""
        return self._port

    # --- life cycle ------------------------------------------------------------------------
    def start(self) -> None:
        """Bind and serve in a new thread; returns once listening.

        Raises:
            OSError: the address or port cannot be bound (in use, not an address here).
        """
        ready: concurrent.futures.Future[None] = concurrent.futures.Future()
        self._thread = threading.Thread(target=self._run, args=(ready,), name='apf-page',
                                        daemon=True)
        self._thread.start()
        ready.result(timeout=10.0)

    def _run(self, ready: concurrent.futures.Future[None]) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._serve(ready))
        except BaseException as exc:  # reported to start()
            if not ready.done():
                ready.set_exception(exc)
        finally:
            loop.close()

    async def _serve(self, ready: concurrent.futures.Future[None]) -> None:
        self._stopped = asyncio.Event()
        # compression=None: JPEG does not compress, and deflate would cost CPU per frame.
        async with serve(self._handle, self.host, self._port, process_request=self._http,
                         compression=None, max_size=64 * 1024, ping_interval=5.0,
                         ping_timeout=10.0, close_timeout=2.0,
                         logger=_forwarding_logger(self._log)) as server:
            self._server = server
            self._port = int(next(iter(server.sockets)).getsockname()[1])
            ready.set_result(None)
            await self._stopped.wait()

    def stop(self) -> None:
        """Close every page's connection and stop listening."""
        loop, stopped = self._loop, self._stopped
        if loop is not None and stopped is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(stopped.set)
        if self._thread is not None:
            self._thread.join(5.0)

    # --- HTTP -------------------------------------------------------------------------------
    def _http(self, connection: ServerConnection, request: Request) -> Response | None:
        path = request.path.split('?', 1)[0]
        if path == '/ws':
            if not same_origin(request.headers.get('Origin'), request.headers.get('Host')):
                self.refused += 1
                self._log(f'page socket refused: Origin {request.headers.get("Origin")!r} is '
                          'not this page')
                return _response(HTTPStatus.FORBIDDEN, b'cross-origin socket refused\n',
                                 'text/plain')
            return None  # the WebSocket handshake goes on
        if path == '/api/state':
            body = json.dumps({**self.backend.snapshot(), 'hello': self.backend.hello()},
                              allow_nan=False).encode()
            return _response(HTTPStatus.OK, body, 'application/json')
        name = _STATIC.get(path)
        if name is None:
            return _response(HTTPStatus.NOT_FOUND, b'not found\n', 'text/plain')
        ctype = mimetypes.guess_type(name)[0] or 'application/octet-stream'
        return _response(HTTPStatus.OK, (self.web_dir / name).read_bytes(), ctype)

    # --- one page ---------------------------------------------------------------------------
    async def _handle(self, ws: ServerConnection) -> None:
        self.backend.pages_changed(True)
        try:
            hello = {'op': 'hello', 'version': PROTOCOL_VERSION,
                     'controls': self.policy.controls_enabled,
                     'token_required': self.policy.token_required, **self.backend.hello()}
            await ws.send(json.dumps(hello, allow_nan=False))
            sender = asyncio.create_task(self._push(ws))
            try:
                async for raw in ws:
                    if isinstance(raw, str):
                        await self._request(ws, raw)
            finally:
                sender.cancel()
                with contextlib.suppress(asyncio.CancelledError, ConnectionClosed):
                    await sender
        except ConnectionClosed:
            pass
        finally:
            self.backend.pages_changed(False)

    async def _push(self, ws: ServerConnection) -> None:
        """State at the page rate, the image when a new one exists (newest only: no backlog)."""
        loop = asyncio.get_running_loop()
        epoch, count, image_seq = -1, 0, -1
        next_image = 0.0
        while True:
            t0 = time.monotonic()
            snap = self.backend.snapshot()
            epoch_now, start, pts = self.backend.path_since(epoch, count)
            snap['path'] = {'epoch': epoch_now, 'start': start,
                            'pts': [[round(x, 3), round(y, 3)] for x, y in pts]}
            epoch, count = epoch_now, start + len(pts)
            await ws.send(json.dumps({'op': 'state', **snap}, allow_nan=False))
            if t0 >= next_image and snap.get('image_seq', -1) != image_seq:
                frame = await loop.run_in_executor(None, self.backend.latest_jpeg)
                if frame is not None and frame[0] != image_seq:
                    image_seq = frame[0]
                    await ws.send(frame[1])        # waits while the page's link is full
                    next_image = t0 + 1.0 / self._image_rate_hz()
            await asyncio.sleep(max(0.0, 1.0 / self._rate_hz() - (time.monotonic() - t0)))

    async def _request(self, ws: ServerConnection, raw: str) -> None:
        try:
            req = json.loads(raw)
            if not isinstance(req, dict):
                raise ValueError('not an object')
        except ValueError:
            await ws.send(json.dumps({'op': 'error', 'message': 'requests are JSON objects'}))
            return
        if req.get('op') != 'call':
            await ws.send(json.dumps({'op': 'error', 'message': f'unknown op {req.get("op")!r}'}))
            return
        action, rid = str(req.get('action', '')), req.get('id')
        token = req.get('token')
        decision = self.policy.check(action, token if isinstance(token, str) else None)
        if not decision.allowed:
            self.refused += 1
            peer = ws.remote_address[0] if ws.remote_address else '?'
            self._log(f'button {action!r} from {peer} refused: {decision.reason}')
            ok, message = False, decision.reason
        else:
            try:
                ok, message = await asyncio.wait_for(
                    asyncio.wrap_future(self.backend.call(action)), self._call_timeout_s())
            except TimeoutError:
                ok, message = False, (f'no answer within {self._call_timeout_s():.1f} s '
                                      '(is the node running?)')
        await ws.send(json.dumps({'op': 'result', 'id': rid, 'action': action, 'ok': ok,
                                  'message': message}))


def _response(status: HTTPStatus, body: bytes, ctype: str) -> Response:
    headers = Headers([('Content-Type', ctype), ('Content-Length', str(len(body))),
                       ('Cache-Control', 'no-cache'), ('X-Content-Type-Options', 'nosniff'),
                       ('Content-Security-Policy', _CSP), ('Connection', 'close')])
    return Response(status.value, status.phrase, headers, body)


def _forwarding_logger(log: Callable[[str], None]) -> logging.Logger:
    """The logger handed to websockets: warnings and errors as one line each to ``log``."""
    logger = logging.getLogger(f'apf_view.page.{id(log)}')
    logger.propagate = False
    logger.setLevel(logging.WARNING)

    class _Forward(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            log(f'page server: {record.getMessage()}')

    logger.handlers = [_Forward()]
    return logger
