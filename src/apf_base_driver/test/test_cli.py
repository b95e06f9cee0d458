"""Every command-line argument of the package's tools is typed and ranged: one line, exit 2."""
from __future__ import annotations

import subprocess
import sys

import pytest
from apf_base_driver.mcu_sim import McuConfig
from apf_base_driver.mock_mcu import parse_args
from hypothesis import given
from hypothesis import strategies as st

from apf_base_driver import bench, bench_cpu


@pytest.mark.parametrize(('args', 'match'), [
    (['--max-step-rate', '-1'], '--max-step-rate: -1 outside 1..1000000'),
    (['--baud', '-5'], '--baud: -5 outside 300..4000000'),
    (['--baud', 'fast'], "--baud: expected an integer in 300..4000000, got 'fast'"),
    (['--latency-ms', 'nan'], "--latency-ms: must be a finite number, got 'nan'"),
    (['--state-rate-hz', 'inf'], "--state-rate-hz: must be a finite number, got 'inf'"),
    (['--state-rate-hz', '5'], '--state-rate-hz: 5 outside 20..1000'),
    (['--corrupt-rate', '1.5'], '--corrupt-rate: 1.5 outside 0..1'),
    (['--drop-rate', '-0.1'], '--drop-rate: -0.1 outside 0..1'),
    (['--watchdog-ms', '70000'], '--watchdog-ms: 70000 outside 10..65535'),
    (['--stop-decel', '0'], '--stop-decel: 0 outside 1..100000000'),
    (['--disconnect-after-s=-inf'], 'must be a finite number'),
    (['--link', ''], '--link: must not be empty'),
    (['--geometry', '/nonexistent/driver.yaml'], '--geometry: cannot read'),
])
def test_mock_mcu_refuses_bad_arguments_in_one_line(
        args: list[str], match: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        parse_args(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert match in err
    assert err.count('\n') == 1 and 'see mock_mcu --help' in err


def test_mock_mcu_geometry_file_with_a_misspelt_key(tmp_path: object,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from pathlib import Path
    path = Path(str(tmp_path)) / 'driver.yaml'
    path.write_text('driver_node:\n  ros__parameters:\n    wheel_radius: 0.04\n')
    with pytest.raises(SystemExit):
        parse_args(['--geometry', str(path)])
    assert 'wheel_radius (did you mean wheel_radius_m?)' in capsys.readouterr().err


def test_mock_mcu_process_exits_2_without_a_traceback() -> None:
    res = subprocess.run([sys.executable, '-m', 'apf_base_driver.mock_mcu', '--max-step-rate',
                          '-1'], capture_output=True, text=True, timeout=30, check=False)
    assert res.returncode == 2
    assert 'Traceback' not in res.stderr and res.stderr.count('\n') == 1


@given(st.integers(1, 1_000_000), st.floats(20.0, 1000.0), st.floats(0.0, 1.0))
def test_mock_mcu_accepts_every_value_in_range(rate: int, hz: float, corrupt: float) -> None:
    a = parse_args(['--max-step-rate', str(rate), '--state-rate-hz', repr(hz),
                    '--corrupt-rate', repr(corrupt)])
    assert (a.max_step_rate, a.state_rate_hz, a.corrupt_rate) == (rate, hz, corrupt)


@pytest.mark.parametrize('kw', [{'max_step_rate': -1}, {'max_step_accel': 0},
                                {'watchdog_ms': 70000}, {'stop_decel': -5},
                                {'status_period_s': float('nan')}])
def test_simulated_mcu_refuses_limits_no_firmware_could_have(kw: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=f'McuConfig.{next(iter(kw))}'):
        McuConfig(**kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(('main', 'args', 'match'), [
    (bench.main, ['--baud', '-5'], '--baud: -5 outside'),
    (bench.main, ['--fuzz', '-1'], '--fuzz: -1 outside'),
    (bench.main, ['--latency-ms', 'nan'], 'must be a finite number'),
    (bench_cpu.main, ['--window-s', 'inf'], 'must be a finite number'),
    (bench_cpu.main, ['--windows', '0'], '--windows: 0 outside 1..20'),
])
def test_benchmarks_refuse_bad_arguments(main: object, args: list[str], match: str,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(args)  # type: ignore[operator]
    assert exc.value.code == 2 and match in capsys.readouterr().err
