"""No DDS (RTPS) packet leaves loopback while nodes talk with the stack's environment.

A passive AF_PACKET socket sees every frame on every interface; RTPS packets start their UDP payload
with the magic ``RTPS``. Needs CAP_NET_RAW (root, as in CI); skipped with a message otherwise.
"""
from __future__ import annotations

import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent / 'scripts'
ETH_P_ALL = 0x0003


def _rtps_sniffer(stop: threading.Event, seen: dict[str, int]) -> threading.Thread:
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(ETH_P_ALL))
    sock.settimeout(0.1)

    def run() -> None:
        while not stop.is_set():
            try:
                frame, addr = sock.recvfrom(65535)
            except TimeoutError:
                continue
            ifname = addr[0]
            # Ethernet header (14 bytes), IPv4 only; loopback frames carry a zero MAC header too.
            if len(frame) < 14 + 20 + 8 + 4 or struct.unpack('!H', frame[12:14])[0] != 0x0800:
                continue
            ihl = (frame[14] & 0x0F) * 4
            if frame[14 + 9] != 17:  # UDP
                continue
            payload = frame[14 + ihl + 8:]
            if payload[:4] == b'RTPS':
                seen[ifname] = seen.get(ifname, 0) + 1

        sock.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_no_rtps_outside_loopback(procs, ros_env) -> None:
    try:
        stop, seen = threading.Event(), {}
        sniffer = _rtps_sniffer(stop, seen)
    except PermissionError:
        # A privilege, not a tool the set-up can install: skipped even under make test.
        pytest.skip('AF_PACKET needs CAP_NET_RAW (run as root) to watch the interfaces')
    try:
        procs.start([sys.executable, SCRIPTS / 'detections_talker.py'], 'talker')
        listener = procs.start([sys.executable, SCRIPTS / 'detections_listener.py', '20', '15'],
                               'listener')
        try:
            assert listener.wait(timeout=20) == 0, procs.dump()
        except subprocess.TimeoutExpired:
            pytest.fail(f'listener hung\n{procs.dump()}')
    finally:
        stop.set()
        sniffer.join(timeout=2)
    assert seen.get('lo', 0) > 0, f'the sniffer saw no RTPS at all, so it proves nothing: {seen}'
    outside = {k: v for k, v in seen.items() if k != 'lo'}
    assert not outside, f'RTPS packets left loopback: {outside}'
