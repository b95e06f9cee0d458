"""Reserve a ROS_DOMAIN_ID no other test run on this machine is using.

Each reservation holds an exclusive ``flock`` on ``$TMPDIR/apf-ros-domain-<id>.lock`` for as long as
the returned handle is open (the whole process, for ``reserve_for_process``). Test processes that
run at the same time (parallel colcon packages, two checkouts, CI) therefore never share a DDS
domain, so one run's ``/cmd_vel`` cannot reach another run's nodes.
"""
from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path
from typing import IO

# Domain IDs 1..100 keep Fast DDS's UDP ports below the Linux ephemeral range (ROS 2 docs).
_FIRST, _LAST = 1, 100
_held: list[DomainReservation] = []  # held for the process's lifetime


class DomainReservation:
    """An exclusively held ROS domain ID; release() or process exit frees it."""

    def __init__(self, domain_id: int, handle: IO[str]) -> None:
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        """Free the domain ID for other test runs."""
        self._handle.close()


def reserve() -> DomainReservation:
    """Reserve a free domain ID, trying them in random order."""
    lock_dir = Path(os.environ.get('TMPDIR', tempfile.gettempdir()))
    ids = list(range(_FIRST, _LAST + 1))
    random.shuffle(ids)
    for domain_id in ids:
        handle = open(lock_dir / f'apf-ros-domain-{domain_id}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return DomainReservation(domain_id, handle)
    raise RuntimeError(f'all ROS domain IDs {_FIRST}..{_LAST} are held by other test runs')


def reserve_for_process() -> int:
    """Reserve a domain ID for this process's lifetime and export it as ROS_DOMAIN_ID."""
    reservation = reserve()
    _held.append(reservation)
    os.environ['ROS_DOMAIN_ID'] = str(reservation.domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return reservation.domain_id
