"""The simulated robot as the integration tests start it: ``sim.launch.yaml`` through the runner.

What is tested is what a robot launches: the same launch file, the same runner, separate processes
(fake camera, detector, planner, driver, mock MCU on a pty) over real DDS on loopback.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from apf_common.processes import ProcessGroup as Harness
from procs import ProcessGroup

REPO = Path(__file__).resolve().parents[1]
SHARE = REPO / 'install' / 'apf_bringup' / 'share' / 'apf_bringup'
MONITOR = REPO / 'install' / 'apf_bringup' / 'lib' / 'apf_bringup' / 'mission_monitor'


def world_file(name: str) -> Path:
    """Path of one of apf_bringup's worlds."""
    return REPO / 'install' / 'apf_common' / 'share' / 'apf_common' / 'worlds' / f'{name}.yaml'


@dataclass
class SimStack:
    """One launched ``sim``: the runner, its children's pids, the mock MCU's frame log."""

    procs: ProcessGroup
    world: str
    runner: subprocess.Popen[bytes]
    frame_log: Path
    out_dir: Path
    namespace: str = ''
    monitor: subprocess.Popen[bytes] | None = None
    pids: dict[str, int] = field(default_factory=dict)
    monitor_args: list[str] = field(default_factory=list)  # more -p name:=value for the monitor
    probe: subprocess.Popen[bytes] | None = None            # a test's topic probe, if any

    @classmethod
    def launch(cls, procs: ProcessGroup, tmp: Path, world: str, method: str = 'robust', *,
               corrupt_rate: float = 0.0, on_exit: str = 'continue',
               namespace: str = '', extra_args: Sequence[str] = (),
               processes: int | None = None, container: bool = False) -> SimStack:
        """Start ``sim.launch.yaml`` on ``world`` with ``method``; wait until all started.

        ``extra_args``: more ``name:=value`` launch arguments (e.g. ``view:=true``);
        ``processes``: how many the launch starts with them (default: 5, or 3 with
        ``container``: detector, planner and driver in one ``robot_container`` process).
        """
        frame_log = tmp / 'set_rates.jsonl'
        expected = processes if processes is not None else (3 if container else 5)
        launch = procs.harness.start_launch([
            'sim', f'world:={world_file(world)}', f'method:={method}', f'mcu_link:={tmp / "mcu"}',
            f'mcu_corrupt_rate:={corrupt_rate}', f'mcu_frame_log:={frame_log}',
            f'namespace:={namespace}', f'container:={str(container).lower()}', *extra_args,
            '--on-exit', on_exit, '--sigterm-timeout', '3'])
        stack = cls(procs, world, launch.popen, frame_log, tmp / 'mission', namespace)
        procs.wait_for(lambda: len(stack._read_pids()) == expected, 20.0,
                       f'the {expected} processes of sim')
        return stack

    def _read_pids(self) -> dict[str, int]:
        self.pids.update(Harness.launched_pids(self.procs.managed(self.runner)))
        return self.pids

    def start_monitor(self, timeout_s: float) -> subprocess.Popen[bytes]:
        """Start mission_monitor on this world; it exits when the mission ends."""
        ns = ['-r', f'__ns:=/{self.namespace}'] if self.namespace else []
        self.monitor = self.procs.start([
            MONITOR, '--ros-args', '-p', f'world_file:={world_file(self.world)}',
            '-p', f'output_dir:={self.out_dir}', '-p', f'timeout_s:={timeout_s}',
            *self.monitor_args, *ns],
            'monitor')
        return self.monitor

    def wait_mission(self, timeout_s: float) -> dict[str, Any]:
        """Run the monitor until the mission ends; return its summary.json."""
        mon = self.start_monitor(timeout_s)
        self.procs.harness.wait_exit(self.procs.managed(mon), timeout_s + 25.0)
        summary = self.out_dir / 'summary.json'
        assert summary.is_file(), f'no summary (monitor rc {mon.returncode})\n{self.procs.dump()}'
        out = dict(json.loads(summary.read_text()))
        if out.get('outcome') != 'REACHED':  # the planner's story, for the failure report
            track = self.out_dir / 'track.json'
            history = json.loads(track.read_text()).get('status', []) if track.is_file() else []
            print(f'{self.world}: {out.get("outcome")}; planner status history:')
            for s in history:
                print(f'  {s["t_s"]:8.3f} {s["state"]}: {s["detail"]}')
        return out

    def kill(self, name: str, sig: int = signal.SIGKILL) -> float:
        """Send ``sig`` to one process of the launch; return the wall time just before it."""
        t = time.time()
        os.kill(self.pids[name], sig)
        return t

    def mcu_states(self) -> list[dict[str, Any]]:
        """The mock MCU's JSON state lines so far (20 Hz)."""
        out = []
        for line in self.procs.log(self.runner).splitlines():
            if line.startswith('[mock_mcu] {'):
                try:
                    out.append(json.loads(line.removeprefix('[mock_mcu] ')))
                except json.JSONDecodeError:
                    pass  # a line cut by the process being killed
        return out

    def set_rates(self) -> list[dict[str, Any]]:
        """Every SET_RATES frame the mock MCU received: wall time ``t``, ``rates`` [steps/s]."""
        if not self.frame_log.is_file():
            return []
        out = []
        for line in self.frame_log.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                pass
        return out

    def moving(self) -> bool:
        """The mock MCU's wheels turn at more than 200 steps/s (the robot is driving)."""
        states = self.mcu_states()
        return bool(states) and max(abs(r) for r in states[-1]['rate']) > 200.0

    def first_zero_set_rates_after(self, t: float) -> float | None:
        """Receive time of the first all-zero SET_RATES after wall time ``t``."""
        for f in self.set_rates():
            if f['t'] > t and all(r == 0 for r in f['rates']):
                return float(f['t'])
        return None


def wheels_at_rest(state: dict[str, Any]) -> bool:
    """All four step rates zero in one mock MCU state line."""
    return all(math.isclose(r, 0.0, abs_tol=1e-6) for r in state['rate'])
