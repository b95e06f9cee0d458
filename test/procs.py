"""Start and stop node processes for integration tests, with bounded, condition-based waits."""
from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path


class ProcessGroup:
    """Processes started by one test; each one's stdout/stderr go to a log file in ``log_dir``."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env = env
        self.log_dir = log_dir
        self._procs: list[tuple[subprocess.Popen[bytes], Path]] = []

    def start(self, args: Sequence[str | os.PathLike[str]], name: str,
              extra_env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        """Start ``args`` in its own process group; output goes to ``<log_dir>/<name>.log``."""
        log = self.log_dir / f'{name}.log'
        env = dict(self.env, **(extra_env or {}))
        with log.open('wb') as out:
            proc = subprocess.Popen([str(a) for a in args], env=env, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        self._procs.append((proc, log))
        return proc

    def log(self, proc: subprocess.Popen[bytes]) -> str:
        """What ``proc`` printed so far."""
        for p, log in self._procs:
            if p is proc:
                return log.read_text(errors='replace')
        raise KeyError('not a process of this group')

    def wait_for(self, condition: Callable[[], bool], timeout_s: float, what: str,
                 poll_s: float = 0.02) -> None:
        """Poll ``condition`` until it holds; fail with ``what`` and the logs after a timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return
            time.sleep(poll_s)
        raise AssertionError(f'timed out after {timeout_s} s waiting for {what}\n{self.dump()}')

    def dump(self) -> str:
        """All logs, for failure messages."""
        return '\n'.join(
            f'--- {log.name} (rc={p.poll()}) ---\n{log.read_text(errors="replace")[-4000:]}'
            for p, log in self._procs)

    @staticmethod
    def terminate(proc: subprocess.Popen[bytes], timeout_s: float = 5.0) -> int:
        """SIGTERM the process's group (rclpy shuts down cleanly on it), SIGKILL after a timeout."""
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        return proc.returncode

    def stop_all(self) -> None:
        """Stop every process still running, newest first."""
        for proc, _ in reversed(self._procs):
            try:
                self.terminate(proc)
            except ProcessLookupError:
                pass
