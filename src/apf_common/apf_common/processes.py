"""The stack's one process harness: start nodes or a launch file, wait, stop in bounded time.

Used by the launch runner (:mod:`apf_bringup.launch`), the integration tests (``test/procs.py``)
and the package tests that start nodes, ``make demo`` (``tools/demo.py``), ``make bench``
(``tools/bench_e2e.py``, ``tools/bench_cpu.py``) and the packages' own benchmarks
(``apf_base_driver.bench``/``bench_cpu``, ``apf_vision.bench``/``bench_mission``). It lives in
apf_common, the package every other one depends on, so none of them starts processes its own way
(``src/apf_common/test/test_one_process_harness.py`` keeps it so)::

    with ProcessGroup(env, log_dir) as group:
        launch = group.start_launch(['sim', 'world:=/w.yaml', 'method:=robust'])
        group.wait_for(lambda: len(group.launched_pids(launch)) == 5, 20.0, 'the sim processes')
        ...
    # leaving the block: SIGTERM to every process, SIGKILL to those still alive after the bound

Every process gets its output in ``log_dir/<name>.log`` (or, with ``relay``, each line prefixed
``[name]`` on a shared stream, as ``ros2 launch`` prints). Waits are on conditions with a time
bound; a timeout raises :class:`WaitTimeoutError` carrying the tail of every log. No rclpy.

A program driven request/reply over its stdin/stdout (a *coprocess*: the firmware's C codec in
the tests and the driver's benchmark) is a :class:`Coprocess`, started and stopped the same way::

    with ProcessGroup(log_dir=tmp) as group:
        codec = group.start_coprocess([exe], 'codec_cli')
        crc = codec.request('crc 313233343536373839', timeout_s=30.0)  # one line each way
"""
from __future__ import annotations

import math
import os
import queue
import re
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, NoReturn

STOP_TIMEOUT_S = 5.0  # default bound between SIGTERM and SIGKILL [s]
REPLY_TIMEOUT_S = 30.0  # default bound for a coprocess to take a request and answer it [s]
_STARTED = re.compile(r'^\[launch\] started (\S+) pid (\d+):', re.M)


def unique_name(name: str, taken: Collection[str]) -> str:
    """``name``, or ``name-2``, ``name-3``, ... if it is taken (labels of processes and logs)."""
    if name not in taken:
        return name
    n = 2
    while f'{name}-{n}' in taken:
        n += 1
    return f'{name}-{n}'


class WaitTimeoutError(AssertionError):
    """A condition did not hold in time, or a process it needed exited first.

    An ``AssertionError``, so a test reports it plainly.
    """


class Managed:
    """One started process: its name, ``Popen`` and where its output goes."""

    def __init__(self, name: str, popen: subprocess.Popen[bytes], log_path: Path | None,
                 own_group: bool) -> None:
        self.name = name
        self.popen = popen
        self.log_path = log_path
        self.own_group = own_group
        self.relay: threading.Thread | None = None
        self.lines: list[str] = []  # relayed output kept in memory when there is no log file

    @property
    def pid(self) -> int:
        """Process id."""
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        """Exit status (negative: killed by that signal), or None while it runs."""
        return self.popen.poll()

    def alive(self) -> bool:
        """Still running."""
        return self.popen.poll() is None

    def output(self) -> str:
        """Everything it printed so far."""
        if self.log_path is not None and self.log_path.is_file():
            return self.log_path.read_text(errors='replace')
        return ''.join(self.lines)

    def lines_since(self, cursor: int = 0) -> tuple[list[str], int]:
        """The complete lines printed after ``cursor`` (without newlines) and the next cursor.

        ``cursor`` is 0 (the start) or what the previous call returned. Only the new part is
        read, so a caller can follow a chatty process cheaply; a line still being written comes
        with a later call.
        """
        if self.log_path is None:
            n = len(self.lines)
            return [line.rstrip('\n') for line in self.lines[cursor:n]], n
        try:
            with self.log_path.open('rb') as f:
                f.seek(cursor)
                data = f.read()
        except FileNotFoundError:
            return [], cursor
        end = data.rfind(b'\n') + 1
        return data[:end].decode(errors='replace').split('\n')[:-1], cursor + end

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the process (to its whole group when it has its own)."""
        if self.popen.poll() is not None:
            return
        try:
            if self.own_group:
                os.killpg(self.popen.pid, sig)
            else:
                self.popen.send_signal(sig)
        except ProcessLookupError:
            pass

    def _release(self) -> None:
        """After the process exited: let its output thread finish (bounded)."""
        if self.relay is not None:
            self.relay.join(1.0)


class Coprocess(Managed):
    """A process driven request/reply: one line to its stdin, one line back from its stdout.

    Started by :meth:`ProcessGroup.start_coprocess`; the group stops it like every other process,
    or :meth:`close` ends its input first. Its stderr is its :meth:`output` (the log file, the
    relay; kept in memory when the group has no log directory), and comes with every error.
    """

    def __init__(self, name: str, popen: subprocess.Popen[bytes], log_path: Path | None,
                 own_group: bool) -> None:
        super().__init__(name, popen, log_path, own_group)
        assert popen.stdin is not None
        os.set_blocking(popen.stdin.fileno(), False)  # a request is written under its bound
        self._replies: queue.Queue[str | None] = queue.Queue()  # None: its stdout closed
        self._out_of_step: str | None = None  # why the replies no longer match the requests
        self._reader = threading.Thread(target=self._read_replies, daemon=True)
        self._reader.start()

    def _read_replies(self) -> None:
        stream = self.popen.stdout
        assert stream is not None
        try:
            for raw in iter(stream.readline, b''):
                self._replies.put(raw.decode(errors='replace').rstrip('\n'))
        finally:
            stream.close()
            self._replies.put(None)

    def request(self, line: str, timeout_s: float = REPLY_TIMEOUT_S) -> str:
        """Send ``line`` (a newline is added); return the line it prints in reply (no newline).

        ``timeout_s`` bounds writing the request and waiting for the reply together.

        Raises:
            ValueError: ``line`` has a newline in it (it would be two requests).
            WaitTimeoutError: no reply within ``timeout_s``, or the process exited (or closed
                its stdout) first; the message has its exit status and stderr. The replies are
                then out of step with the requests, so every later request raises at once.
        """
        if '\n' in line:
            raise ValueError(f'a request is one line: {line[:80]!r}')
        if self._out_of_step is not None:
            raise WaitTimeoutError(f'{self.name} is out of step since: {self._out_of_step}\n'
                                   f'{self._stderr()}')
        what = f'the reply of {self.name} to {_abridged(line)}'
        deadline = time.monotonic() + timeout_s
        if not self._write((line + '\n').encode(), deadline):
            if self.popen.poll() is None:
                self._out_of_step = (f'timed out after {timeout_s} s: {self.name} did not read '
                                     f'{_abridged(line)}')
                raise WaitTimeoutError(f'{self._out_of_step}\n{self._stderr()}')
            self._gone(what)
        try:
            reply = self._replies.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            self._out_of_step = f'timed out after {timeout_s} s waiting for {what}'
            raise WaitTimeoutError(f'{self._out_of_step}\n{self._stderr()}') from None
        if reply is None:
            self._gone(what)
        return reply

    def close(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """End its input (EOF) and wait until it exits; return its status.

        Raises:
            WaitTimeoutError: still running after ``timeout_s`` (the group stops it).
        """
        self._close_input()
        try:
            code = self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise WaitTimeoutError(f'{self.name} still running {timeout_s} s after the end of '
                                   f'its input\n{self._stderr()}') from None
        self._release()
        return code

    def _write(self, data: bytes, deadline: float) -> bool:
        """Write all of ``data`` by ``deadline``; False if it cannot (gone, or not reading)."""
        stdin = self.popen.stdin
        if stdin is None or stdin.closed:
            return False
        fd = stdin.fileno()
        view = memoryview(data)
        while view:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            _, writable, _ = select.select([], [fd], [], min(remaining, 0.5))
            if not writable:
                continue
            try:
                view = view[os.write(fd, view):]
            except BlockingIOError:
                continue
            except (BrokenPipeError, ConnectionResetError):
                return False
        return True

    def _gone(self, what: str) -> NoReturn:
        self._close_input()
        try:
            code: int | None = self.popen.wait(1.0)
        except subprocess.TimeoutExpired:
            code = None
        if self.relay is not None:
            self.relay.join(1.0)  # the rest of its stderr
        state = 'closed its stdout' if code is None else f'exited (rc={code})'
        self._out_of_step = f'{self.name} {state} while waiting for {what}'
        raise WaitTimeoutError(f'{self._out_of_step}\n{self._stderr()}')

    def _stderr(self, tail_chars: int = 4000) -> str:
        return f'--- {self.name} stderr (pid {self.pid}) ---\n{self.output()[-tail_chars:]}'

    def _close_input(self) -> None:
        if self.popen.stdin is not None and not self.popen.stdin.closed:
            try:
                self.popen.stdin.close()
            except OSError:
                pass

    def _release(self) -> None:
        self._close_input()
        self._reader.join(1.0)
        super()._release()


def _abridged(text: str, limit: int = 120) -> str:
    return repr(text if len(text) <= limit else text[:limit] + '...')


class ProcessGroup:
    """Processes started together and stopped together.

    Args:
        env: environment of every process (default: this process's).
        log_dir: directory for ``<name>.log`` files (created); None with ``relay``: memory only.
        relay: stream that gets every output line as ``[name] line`` (the launch runner's
            console), in addition to the log file.
        own_groups: start each process in its own session and signal its whole process group
            (tests, tools); False keeps them in this process's group, so a terminal's Ctrl-C
            reaches them as with ``ros2 launch``.
        keep_output: with ``relay`` and no ``log_dir``, keep the output in memory for
            :meth:`log` (False for long runs: the launch runner).
    """

    def __init__(self, env: Mapping[str, str] | None = None, log_dir: Path | None = None, *,
                 relay: IO[str] | None = None, own_groups: bool = True,
                 keep_output: bool = True) -> None:
        self.env = dict(os.environ if env is None else env)
        self.log_dir = log_dir
        if log_dir is not None:
            log_dir.mkdir(parents=True, exist_ok=True)
        self.relay = relay
        self.own_groups = own_groups
        self.keep_output = keep_output
        self.procs: list[Managed] = []
        self._lock = threading.Lock()

    # --- starting ----------------------------------------------------------------------------
    def start(self, cmd: Sequence[str | os.PathLike[str]], name: str, *,
              env: Mapping[str, str] | None = None, cwd: str | os.PathLike[str] | None = None,
              ) -> Managed:
        """Start ``cmd``; its output goes to ``<log_dir>/<name>.log`` and/or the relay.

        Raises:
            OSError: the executable cannot be started (missing, not executable).
        """
        name, argv, full_env, log_path = self._prepare(cmd, name, env)
        if self.relay is None:
            out: IO[bytes] | int = log_path.open('wb') if log_path else subprocess.DEVNULL
            try:
                popen = subprocess.Popen(argv, env=full_env, cwd=cwd, stdin=subprocess.DEVNULL,
                                         stdout=out, stderr=subprocess.STDOUT,
                                         start_new_session=self.own_groups)
            finally:
                if not isinstance(out, int):
                    out.close()
            proc = Managed(name, popen, log_path, self.own_groups)
        else:
            popen = subprocess.Popen(argv, env=full_env, cwd=cwd, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=self.own_groups)
            proc = Managed(name, popen, log_path, self.own_groups)
            proc.relay = threading.Thread(target=self._relay, args=(proc,), daemon=True)
            proc.relay.start()
        self.procs.append(proc)
        return proc

    def start_coprocess(self, cmd: Sequence[str | os.PathLike[str]], name: str, *,
                        env: Mapping[str, str] | None = None,
                        cwd: str | os.PathLike[str] | None = None) -> Coprocess:
        """Start ``cmd`` to be driven with :meth:`Coprocess.request` over its stdin/stdout.

        Its stderr goes to ``<log_dir>/<name>.log`` and/or the relay (in memory without a log
        directory).

        Raises:
            OSError: the executable cannot be started (missing, not executable).
        """
        name, argv, full_env, log_path = self._prepare(cmd, name, env)
        if log_path is not None:
            log_path.write_bytes(b'')
        popen = subprocess.Popen(argv, env=full_env, cwd=cwd, stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0,
                                 start_new_session=self.own_groups)
        proc = Coprocess(name, popen, log_path, self.own_groups)
        proc.relay = threading.Thread(target=self._relay, args=(proc, popen.stderr, True),
                                      daemon=True)
        proc.relay.start()
        self.procs.append(proc)
        return proc

    def _prepare(self, cmd: Sequence[str | os.PathLike[str]], name: str,
                 env: Mapping[str, str] | None,
                 ) -> tuple[str, list[str], dict[str, str], Path | None]:
        """A name not taken in the group, the argv, the environment and the log file."""
        name = unique_name(name, {p.name for p in self.procs})
        full_env = dict(self.env, PYTHONUNBUFFERED='1', **(env or {}))
        log_path = self.log_dir / f'{name}.log' if self.log_dir is not None else None
        return name, [str(a) for a in cmd], full_env, log_path

    def start_launch(self, words: Sequence[str], name: str = 'launch', *,
                     env: Mapping[str, str] | None = None) -> Managed:
        """Start the launch runner: ``python -m apf_bringup.launch WORDS...``."""
        return self.start([sys.executable, '-m', 'apf_bringup.launch', *words], name, env=env)

    def say(self, name: str, text: str) -> None:
        """One line on the relay stream as ``[name] text``."""
        if self.relay is not None:
            with self._lock:
                self.relay.write(f'[{name}] {text}\n')
                self.relay.flush()

    def _relay(self, proc: Managed, stream: IO[bytes] | None = None, keep: bool = False,
               ) -> None:
        """Copy ``stream`` (default: its stdout) line by line to its log and the relay.

        Without a log file the lines are kept in memory if ``keep`` or :attr:`keep_output`.
        """
        stream = proc.popen.stdout if stream is None else stream
        assert stream is not None
        log = proc.log_path.open('a', errors='replace') if proc.log_path else None
        try:
            for raw in iter(stream.readline, b''):
                line = raw.decode(errors='replace').rstrip('\n')
                if log is not None:
                    log.write(line + '\n')
                    log.flush()
                elif keep or self.keep_output:
                    proc.lines.append(line + '\n')
                self.say(proc.name, line)
        finally:
            stream.close()
            if log is not None:
                log.close()

    # --- waiting -----------------------------------------------------------------------------
    def wait_for(self, condition: Callable[[], bool], timeout_s: float, what: str,
                 poll_s: float = 0.02, *, needs: Sequence[Managed] = ()) -> None:
        """Poll ``condition`` until it holds.

        ``needs``: processes the condition depends on; when one of them has exited (and the
        condition still does not hold) the wait ends at once instead of at the timeout.

        Raises:
            WaitTimeoutError: it did not hold within ``timeout_s``, or a process of ``needs``
                exited first (the message has the logs).
        """
        deadline = time.monotonic() + timeout_s
        while True:
            if condition():
                return
            gone = [p for p in needs if not p.alive()]
            if gone:
                if condition():  # it may have done its part just before exiting
                    return
                raise WaitTimeoutError(f'{gone[0].name} exited (rc={gone[0].returncode}) while '
                                       f'waiting for {what}\n{self.dump()}')
            if time.monotonic() >= deadline:
                raise WaitTimeoutError(f'timed out after {timeout_s} s waiting for {what}\n'
                                  f'{self.dump()}')
            time.sleep(poll_s)

    def wait_for_line(self, proc: Managed, match: Callable[[str], bool], timeout_s: float,
                      what: str, poll_s: float = 0.02) -> str:
        """Wait until ``proc`` prints a complete line for which ``match`` holds; return it.

        For a process that announces itself (a port, a path, "ready"): the first such line,
        without its newline.

        Raises:
            WaitTimeoutError: no such line within ``timeout_s``, or ``proc`` exited first (the
                message has the logs).
        """
        found: list[str] = []
        cursor = 0

        def printed() -> bool:
            nonlocal cursor
            lines, cursor = proc.lines_since(cursor)
            found.extend(line for line in lines if match(line))
            return bool(found)

        self.wait_for(printed, timeout_s, what, poll_s, needs=[proc])
        return found[0]

    def wait_exit(self, proc: Managed, timeout_s: float) -> int:
        """Wait until ``proc`` exits; return its status.

        Raises:
            WaitTimeoutError: still running after ``timeout_s``.
        """
        try:
            return proc.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise WaitTimeoutError(f'{proc.name} still running after {timeout_s} s\n'
                              f'{self.dump()}') from None

    def wait_any_exit(self, procs: Sequence[Managed] | None = None, poll_s: float = 0.05,
                      timeout_s: float | None = None) -> Managed | None:
        """Block until one of ``procs`` (default: every process of the group) has exited.

        Returns the first of them (in their order) that has, at once if one already has; None
        when ``timeout_s`` passes first.

        Raises:
            ValueError: nothing to wait for (no processes).
        """
        watched = self.procs if procs is None else procs
        if not watched:
            raise ValueError('wait_any_exit: no processes to wait for')
        deadline = math.inf if timeout_s is None else time.monotonic() + timeout_s
        while True:
            for p in watched:
                if p.popen.poll() is not None:
                    return p
            if time.monotonic() >= deadline:
                return None
            time.sleep(poll_s)

    # --- stopping ----------------------------------------------------------------------------
    def stop(self, proc: Managed, sig: int = signal.SIGTERM,
             timeout_s: float = STOP_TIMEOUT_S) -> int:
        """Send ``sig``; SIGKILL after ``timeout_s`` if still running. Returns the exit status."""
        return self.stop_many([proc], sig, timeout_s)[proc.name]

    def stop_many(self, procs: Sequence[Managed], sig: int = signal.SIGTERM,
                  timeout_s: float = STOP_TIMEOUT_S) -> dict[str, int]:
        """Signal all of ``procs`` at once, then wait for them under one shared bound."""
        for p in procs:
            p.signal(sig)
        deadline = time.monotonic() + timeout_s
        codes: dict[str, int] = {}
        for p in procs:
            try:
                codes[p.name] = p.popen.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.say('launch', f'{p.name} ignored signal {sig} for {timeout_s} s: SIGKILL')
                p.signal(signal.SIGKILL)
                codes[p.name] = p.popen.wait()
        for p in procs:
            p._release()
        return codes

    def stop_all(self, sig: int = signal.SIGTERM, timeout_s: float = STOP_TIMEOUT_S,
                 ) -> dict[str, int]:
        """Stop every process of the group (newest first); return their exit statuses."""
        return self.stop_many(list(reversed(self.procs)), sig, timeout_s)

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop_all()

    # --- logs --------------------------------------------------------------------------------
    def get(self, name: str) -> Managed:
        """The process started as ``name``.

        Raises:
            KeyError: no such process in this group.
        """
        for p in self.procs:
            if p.name == name:
                return p
        raise KeyError(f'no process {name!r} in this group: {[p.name for p in self.procs]}')

    def log(self, proc: Managed) -> str:
        """What ``proc`` printed so far."""
        return proc.output()

    def dump(self, tail_chars: int = 4000) -> str:
        """The tail of every log, for failure messages."""
        return '\n'.join(f'--- {p.name} (pid {p.pid}, rc={p.popen.poll()}) ---\n'
                         f'{p.output()[-tail_chars:]}' for p in self.procs)

    @staticmethod
    def launched_pids(launch: Managed) -> dict[str, int]:
        """Name → pid of every process the launch runner ``launch`` reported as started."""
        return {m.group(1): int(m.group(2)) for m in _STARTED.finditer(launch.output())}
