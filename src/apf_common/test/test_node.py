"""ParamBinding, CallbackGuard and run_nodes on a real rclpy graph (one process)."""
from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
import rclpy
from apf_common.node import EXIT_CONFIG, CallbackGuard, ParamBinding, descriptor
from apf_common.params import ParamError, ParamTable, param
from rclpy.node import Node
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class _Params(ParamTable):
    TABLE_NAME = 'demo'
    rate_hz: float = param(20.0, 'Rate [Hz].', 1.0, 200.0)
    max_speed_mps: float = param(0.25, 'Speed [m/s].', 0.0, 5.0)
    min_speed_mps: float = param(0.03, 'Speed floor [m/s].', 0.0, 5.0)
    cov: tuple[float, ...] = param((0.1, 0.1), 'Covariance.', 0.0, 1e3, length=2)
    frame: str = param('odom', 'Frame.', read_only=True)

    def cross_errors(self) -> list[str]:
        if self.min_speed_mps > self.max_speed_mps:
            return [f'min_speed_mps ({self.min_speed_mps}) > max_speed_mps '
                    f'({self.max_speed_mps})']
        return []


@pytest.fixture
def ros() -> Iterator[None]:
    rclpy.init()
    try:
        yield
    finally:
        rclpy.try_shutdown()


def _node(**overrides: object) -> Node:
    return Node('demo', allow_undeclared_parameters=True,
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def test_declared_with_descriptors_and_integer_for_float(ros: None) -> None:
    node = _node(rate_hz=20)
    try:
        changes: list[tuple[float, float]] = []
        b = ParamBinding(node, _Params, lambda old, new: changes.append((old.rate_hz,
                                                                        new.rate_hz)))
        assert b.values.rate_hz == 20.0 and isinstance(b.values.rate_hz, float)
        d = node.describe_parameter('rate_hz')
        assert d.description == 'Rate [Hz].' and d.floating_point_range[0].to_value == 200.0
        assert node.describe_parameter('frame').read_only
        ok = node.set_parameters([Parameter('rate_hz', value=50)])[0]
        assert ok.successful and b.values.rate_hz == 50.0 and changes == [(20.0, 50.0)]
    finally:
        node.destroy_node()


@pytest.mark.parametrize(('name', 'value', 'reason'), [
    ('rate', 5.0, r'unknown demo parameter\(s\): rate \(did you mean rate_hz\?\)'),
    ('rate_hz', 'fast', r'rate_hz: expected a number'),
    ('rate_hz', float('nan'), r'rate_hz: must be finite|rate_hz out of range'),
    ('min_speed_mps', 1.0, r'min_speed_mps \(1.0\) > max_speed_mps'),
    ('cov', [float('nan'), 1.0], r'cov: must be finite'),
])
def test_bad_sets_are_refused_with_a_reason(ros: None, name: str, value: object,
                                            reason: str) -> None:
    node = _node()
    try:
        b = ParamBinding(node, _Params)
        before = b.values
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful
        assert re.search(reason, result.reason), result.reason
        assert b.values == before
    finally:
        node.destroy_node()


def test_bad_start_values_raise(ros: None) -> None:
    node = _node(min_speed_mps=2.0, max_speed_mps=1.0)
    try:
        with pytest.raises(ParamError, match='min_speed_mps'):
            ParamBinding(node, _Params)
    finally:
        node.destroy_node()
    node = _node(rate=3.0)
    try:
        with pytest.raises(ParamError, match='did you mean rate_hz'):
            ParamBinding(node, _Params)
    finally:
        node.destroy_node()


def test_descriptor_types() -> None:
    specs = {s.name: s for s in _Params.specs()}
    assert descriptor(specs['rate_hz']).dynamic_typing
    assert descriptor(specs['frame']).read_only


def test_guard_catches_counts_and_sends_safe_output(ros: None) -> None:
    node = _node()
    stops: list[int] = []
    try:
        guard = CallbackGuard(node, on_fault=lambda: stops.append(1))

        def bad(x: int) -> int:
            return 1 // x

        f = guard.wrap('on_input', bad)
        assert f(1) == 1
        assert f(0) is None and f(0) is None
        assert guard.counts == {'on_input': 2} and guard.total == 2 and stops == [1, 1]
        assert 'ZeroDivisionError' in guard.last_error
    finally:
        node.destroy_node()


def test_guard_accounts_the_cpu_of_each_callback(ros: None) -> None:
    """cpu_report: calls, thread CPU per callback since the last report, and the process's."""
    node = _node()
    try:
        guard = CallbackGuard(node, cpu_min_window_s=0.0)

        def busy(n: int) -> int:
            return sum(i * i for i in range(n))

        heavy, light = guard.wrap('heavy', busy), guard.wrap('light', busy)
        guard.cpu_report()                               # the mark: from here
        for _ in range(5):
            heavy(200_000)
            light(1_000)
        rep = guard.cpu_report()
        pct = {k: float(v.split()[0]) for k, v in rep.items() if k.startswith('cpu_')}
        assert pct['cpu_heavy'] > 20 * pct['cpu_light'] > 0.0, rep
        assert pct['cpu_callbacks_pct'] == pytest.approx(pct['cpu_heavy'] + pct['cpu_light'],
                                                         abs=0.02)
        assert pct['cpu_process_pct'] >= 0.9 * pct['cpu_callbacks_pct'], rep
        assert '/s, ' in rep['cpu_heavy'] and rep['cpu_heavy'].endswith(' us)'), rep
        again = guard.cpu_report()                       # nothing ran since: no callback rows
        assert 'cpu_heavy' not in again and float(again['cpu_callbacks_pct']) == 0.0
    finally:
        node.destroy_node()


def test_a_cpu_report_right_after_the_last_repeats_it(ros: None) -> None:
    """A timer fired twice within a millisecond (rclpy's EventsExecutor, in a container) must
    not report rates over that millisecond ("76 % (1034/s)"): the last window's report stands."""
    node = _node()
    try:
        guard = CallbackGuard(node, cpu_min_window_s=0.2)
        tick = guard.wrap('tick', lambda: sum(i * i for i in range(20_000)))
        guard.cpu_report()
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            tick()
        first = guard.cpu_report()
        tick()
        assert guard.cpu_report() == first               # 1 ms later: the same report
        time.sleep(0.25)
        later = guard.cpu_report()                       # a window again: what ran since
        assert later != first and '(' in later['cpu_tick'], later
    finally:
        node.destroy_node()


def test_run_nodes_exit_code_on_bad_parameters(tmp_path: object) -> None:
    script = textwrap.dedent('''
        import sys
        from dataclasses import dataclass
        from apf_common.node import ParamBinding, main_for
        from apf_common.params import ParamTable, param
        from rclpy.node import Node

        @dataclass(frozen=True)
        class P(ParamTable):
            rate_hz: float = param(20.0, 'Rate [Hz].', 1.0, 200.0)

        class N(Node):
            def __init__(self):
                super().__init__('n', allow_undeclared_parameters=True)
                self.params = ParamBinding(self, P)
                self.stopped = False

            def stop_safely(self):
                print('SAFE STOP', flush=True)

        main_for(N, 'n')(sys.argv)
    ''')
    r = subprocess.run([sys.executable, '-c', script, '--ros-args', '-p', 'rate_hz:=500.0'],
                       check=False, capture_output=True, text=True, timeout=60)
    assert r.returncode == EXIT_CONFIG, r.stderr
    assert 'rate_hz out of range Min: 1.0, Max: 200.0, value: 500.0' in r.stderr
