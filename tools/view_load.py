"""Watchers of the live view, for the benchmark: Foxglove clients and open pages, in one process.

    python tools/view_load.py --foxglove-port 8765 --page-port 8080 --foxglove 1 --pages 1

Each Foxglove client subscribes to every advertised channel (images included) and reads all it
gets; each page client reads the page's state and JPEG frames as a browser would. On SIGTERM it
prints one JSON line: messages and bytes received per second, per kind. Used by
``tools/bench_e2e.py --view`` so the cost of a watched view is measured with real traffic.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys
import time
from collections import Counter

import websockets

COUNTS: Counter[str] = Counter()


async def foxglove_client(port: int) -> None:
    """Subscribe to every channel the server advertises; count what arrives."""
    while True:
        try:
            async with websockets.connect(f'ws://127.0.0.1:{port}', max_size=None,
                                          subprotocols=['foxglove.sdk.v1']) as ws:   # type: ignore[list-item]
                next_id = 1
                async for m in ws:
                    if isinstance(m, str):
                        op = json.loads(m)
                        if op.get('op') == 'advertise':
                            subs = [{'id': next_id + i, 'channelId': c['id']}
                                    for i, c in enumerate(op['channels'])]
                            next_id += len(subs)
                            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
                    else:
                        COUNTS['foxglove_msgs'] += 1
                        COUNTS['foxglove_bytes'] += len(m)
        except (OSError, websockets.ConnectionClosed, websockets.InvalidHandshake):
            await asyncio.sleep(0.2)   # not up yet, or restarted: connect again


async def page_client(port: int) -> None:
    """Read the page's socket like a browser tab."""
    while True:
        try:
            async with websockets.connect(f'ws://127.0.0.1:{port}/ws', max_size=None) as ws:
                async for m in ws:
                    kind = 'page_state' if isinstance(m, str) else 'page_jpeg'
                    COUNTS[f'{kind}_msgs'] += 1
                    COUNTS[f'{kind}_bytes'] += len(m)
        except (OSError, websockets.ConnectionClosed, websockets.InvalidHandshake):
            await asyncio.sleep(0.2)


async def run(ns: argparse.Namespace) -> None:
    """All clients until SIGTERM/SIGINT."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    tasks = [asyncio.create_task(foxglove_client(ns.foxglove_port)) for _ in range(ns.foxglove)]
    tasks += [asyncio.create_task(page_client(ns.page_port)) for _ in range(ns.pages)]
    t0 = time.monotonic()
    await stop.wait()
    for t in tasks:
        t.cancel()
    span = max(1e-3, time.monotonic() - t0)
    print(json.dumps({k: round(v / span, 1) for k, v in sorted(COUNTS.items())}
                     | {'seconds': round(span, 1)}), flush=True)


def main() -> int:
    """Run the watchers."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument('--foxglove-port', type=int, required=True)
    ap.add_argument('--page-port', type=int, required=True)
    ap.add_argument('--foxglove', type=int, default=1, help='Foxglove clients (default 1)')
    ap.add_argument('--pages', type=int, default=1, help='open pages (default 1)')
    asyncio.run(run(ap.parse_args()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
