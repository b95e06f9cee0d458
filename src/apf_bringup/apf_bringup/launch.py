"""Run a ROS 2 YAML launch file here, where ``ros2 launch`` is not installed.

Usage::

    python -m apf_bringup.launch sim world:=/path/world.yaml method:=robust
    python -m apf_bringup.launch apf_bringup sim.launch.yaml namespace:=robot1
    python -m apf_bringup.launch ./my.launch.yaml --print      # show the command lines only

``FILE_OR_NAME`` is a path, a name of apf_bringup's launch files (``sim``, ``robot``,
``replay``), or ``PACKAGE FILE`` as with ``ros2 launch``. Every node and executable starts as a
separate process (output prefixed ``[name]``); SIGINT/SIGTERM stop them all with SIGTERM, then
SIGKILL after ``--sigterm-timeout``. When a process exits on its own, the others are stopped too
(``--on-exit shutdown``, the default) and the runner exits 1 if that process failed (non-zero
status or killed by a signal), 0 if it finished cleanly; ``--on-exit continue`` keeps the others
running.
"""
from __future__ import annotations

import argparse
import shlex
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from apf_common.processes import ProcessGroup

from apf_bringup.errors import LaunchFileError
from apf_bringup.launch_file import LaunchPlan, read_launch_file
from apf_bringup.substitutions import Context, ament_package_prefix


def resolve_launch_file(words: Sequence[str], ctx: Context) -> tuple[Path, list[str]]:
    """Find the launch file named by the first one or two ``words``; return it and the rest."""
    if not words:
        raise LaunchFileError('give a launch file: a path, a name (sim, robot, replay) or PKG FILE')
    first = words[0]
    if Path(first).is_file():
        return Path(first), list(words[1:])
    if len(words) > 1 and ':=' not in first and ':=' not in words[1] and (
            words[1].endswith('.launch.yaml')):
        path = Path(ctx.package_prefix(first)) / 'share' / first / 'launch' / words[1]
        if not path.is_file():
            raise LaunchFileError(f'package {first!r} has no launch file {words[1]!r} ({path})')
        return path, list(words[2:])
    name = first if first.endswith('.launch.yaml') else f'{first}.launch.yaml'
    path = Path(ctx.package_prefix('apf_bringup')) / 'share' / 'apf_bringup' / 'launch' / name
    if not path.is_file():
        raise LaunchFileError(f'no launch file {first!r}: not a file, and not {path}')
    return path, list(words[1:])


def parse_launch_arguments(words: Sequence[str]) -> dict[str, str]:
    """``name:=value`` words into a dict."""
    out: dict[str, str] = {}
    for w in words:
        name, sep, value = w.partition(':=')
        if not sep or not name:
            raise LaunchFileError(f'launch arguments are NAME:=VALUE, got {w!r}')
        out[name] = value
    return out


class Runner:
    """Starts the processes of a plan, relays their output, and stops them (one ProcessGroup)."""

    def __init__(self, plan: LaunchPlan, out: IO[str], sigterm_timeout_s: float = 5.0) -> None:
        self.plan = plan
        self.sigterm_timeout_s = sigterm_timeout_s
        # Children stay in the runner's process group: a terminal's Ctrl-C reaches every node,
        # and whoever kills the runner's group kills the whole launch, as with ros2 launch.
        self.group = ProcessGroup(relay=out, own_groups=False, keep_output=False)
        self.stop_requested = threading.Event()

    def say(self, text: str) -> None:
        """One line of the runner's own output."""
        self.group.say('launch', text)

    def start(self) -> None:
        """Start every process of the plan, in file order."""
        for spec in self.plan.processes:
            proc = self.group.start(spec.cmd, spec.name, env=dict(spec.env), cwd=spec.cwd)
            self.say(f'started {proc.name} pid {proc.pid}: {shlex.join(spec.cmd)}')

    def supervise(self, on_exit: str, poll_s: float = 0.05) -> int:
        """Wait until a stop request, a process exit (``shutdown``) or all exits; return status."""
        reported: set[int] = set()
        while not self.stop_requested.wait(poll_s):
            alive = 0
            for proc in self.group.procs:
                rc = proc.returncode
                if rc is None:
                    alive += 1
                    continue
                if proc.pid in reported:
                    continue
                reported.add(proc.pid)
                failed = rc != 0
                how = f'killed by signal {-rc}' if rc < 0 else f'exit status {rc}'
                self.say(f'process {proc.name} (pid {proc.pid}) '
                         f'{"died" if failed else "finished"}: {how}')
                if on_exit == 'shutdown':
                    if failed:
                        self.say(f'required process {proc.name} died: stopping the launch')
                    return 1 if failed else 0
            if alive == 0:
                return 0
        return 0

    def stop(self) -> None:
        """SIGTERM every running process, SIGKILL the ones still alive after the timeout."""
        self.group.stop_all(signal.SIGTERM, self.sigterm_timeout_s)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog='python -m apf_bringup.launch',
        description='Start the processes of a ROS 2 YAML launch file.')
    parser.add_argument('launch', nargs='+',
                        help='FILE | NAME | PACKAGE FILE, then NAME:=VALUE launch arguments')
    parser.add_argument('--print', action='store_true', dest='print_only',
                        help='print the command lines and exit')
    parser.add_argument('--show-args', action='store_true',
                        help='print the launch arguments and their values, then exit')
    parser.add_argument('--on-exit', choices=('shutdown', 'continue'), default='shutdown',
                        help='when one process exits: stop the others (default) or keep going')
    parser.add_argument('--sigterm-timeout', type=float, default=5.0, metavar='S',
                        help='seconds between SIGTERM and SIGKILL on shutdown (default 5)')
    ns = parser.parse_args(argv)
    ctx = Context(package_prefix=ament_package_prefix)
    try:
        path, rest = resolve_launch_file(ns.launch, ctx)
        plan = read_launch_file(path, parse_launch_arguments(rest), ctx)
    except LaunchFileError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if ns.show_args:
        for name, value in plan.arguments.items():
            print(f'{name}:={value}')
        return 0
    if ns.print_only:
        for spec in plan.processes:
            env = ''.join(f'{k}={shlex.quote(v)} ' for k, v in spec.env)
            print(f'{spec.name}: {env}{shlex.join(spec.cmd)}')
        return 0

    runner = Runner(plan, sys.stdout, ns.sigterm_timeout)

    def on_signal(signum: int, _frame: object) -> None:
        runner.stop_requested.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    runner.say(f'{path} with {" ".join(f"{k}:={v}" for k, v in plan.arguments.items())}')
    status = 0
    try:
        runner.start()
        status = runner.supervise(ns.on_exit)
    except OSError as exc:
        runner.say(f'cannot start a process: {exc}')
        status = 1
    finally:
        runner.stop()
    runner.say(f'all processes stopped; exit status {status}')
    return status


if __name__ == '__main__':
    sys.exit(main())
