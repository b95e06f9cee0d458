"""The integration tests' view of the stack's process harness (:mod:`apf_common.processes`).

A thin fixture: ``start`` returns the ``Popen`` (tests wait on it and read its status), every
process logs to ``<tmp_path>/<name>.log``, waits are condition-based with a bound, and
everything still running is stopped with SIGTERM, then SIGKILL, when the test ends.
"""
from __future__ import annotations

import os
import subprocess
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

import pytest
from apf_common.processes import Managed
from apf_common.processes import ProcessGroup as Harness


class ProcessGroup:
    """Processes started by one test; ``harness`` is the underlying :class:`Harness`."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env = env
        self.log_dir = log_dir
        self.harness = Harness(env, log_dir)

    def managed(self, proc: subprocess.Popen[bytes] | Managed) -> Managed:
        """The harness's record of ``proc``."""
        if isinstance(proc, Managed):
            return proc
        for m in self.harness.procs:
            if m.popen is proc:
                return m
        raise KeyError('not a process of this group')

    def start(self, args: Sequence[str | os.PathLike[str]], name: str,
              extra_env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        """Start ``args`` in its own process group; output goes to ``<log_dir>/<name>.log``."""
        return self.harness.start(args, name, env=extra_env).popen

    def log(self, proc: subprocess.Popen[bytes] | Managed) -> str:
        """What ``proc`` printed so far."""
        return self.managed(proc).output()

    def wait_for(self, condition: Callable[[], bool], timeout_s: float, what: str,
                 poll_s: float = 0.02) -> None:
        """Poll ``condition`` until it holds; fail with ``what`` and the logs after a timeout."""
        self.harness.wait_for(condition, timeout_s, what, poll_s)

    def dump(self) -> str:
        """All logs, for failure messages."""
        return self.harness.dump()

    def terminate(self, proc: subprocess.Popen[bytes] | Managed, timeout_s: float = 5.0) -> int:
        """SIGTERM the process's group (rclpy shuts down cleanly on it), SIGKILL after a timeout."""
        return self.harness.stop(self.managed(proc), timeout_s=timeout_s)

    def stop_all(self) -> None:
        """Stop every process still running, newest first."""
        self.harness.stop_all()


# make test (tools/run_tests.sh) sets this: the project's set-up installs every tool the tests
# need, so a missing one there is a failure, not a test silently left out.
REQUIRE_ALL = 'APF_REQUIRE_ALL_TESTS'


def missing(reason: str) -> NoReturn:
    """A tool or privilege the test needs is missing: skip, or fail under ``make test``."""
    if os.environ.get(REQUIRE_ALL) == '1':
        pytest.fail(f'{reason} ({REQUIRE_ALL}=1: make test runs every test)', pytrace=False)
    pytest.skip(reason)
