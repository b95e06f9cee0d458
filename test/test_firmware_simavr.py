"""The real firmware (.elf for the Uno, ATmega328P at 16 MHz) in simavr, spoken to over a pty.

``apf_simavr`` (firmware/sim/apf_simavr.c) runs the firmware in real time with USART0 on a
pseudo-terminal and records the step/dir/enable pins and the step interrupt in CPU cycles. The
tests speak PROTOCOL.md to it with apf_base_driver.protocol and check what a board would do:
HELLO, step counts for commanded rates (from STATUS and from the pins), pulse widths and DIR
setup, the watchdog stop (at STOP_DECEL; a normal stop ramps at MAX_STEP_ACCEL), ESTOP/ENABLE/NAK
rules, rate clamping and corrupted frames. Times are the firmware's own (STATUS.uptime_ms) or
simulated cycles, so a loaded machine only makes them slower, not wrong. Skipped only when
gcc-avr/simavr cannot be installed.
"""
from __future__ import annotations

import itertools
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from apf_base_driver import kinematics as kin
from apf_base_driver import protocol as p

REPO = Path(__file__).resolve().parents[1]
FIRMWARE = REPO / 'src' / 'apf_base_driver' / 'firmware'
sys.path.insert(0, str(FIRMWARE / 'sim'))

from procs import ProcessGroup, missing  # noqa: E402
from simavr_session import SimMcu, build  # noqa: E402

SCRIPTS = Path(__file__).resolve().parent / 'scripts'

F_CPU = 16_000_000  # [Hz]
MAX_STEP_RATE = 20_000  # [steps/s], config.h
MAX_STEP_ACCEL = 4_000  # [steps/s^2], config.h
STOP_DECEL = 40_000  # [steps/s^2], config.h: the ramp-down after a watchdog trip
WATCHDOG_MS = 300
TICK_S = 0.001  # the firmware's ramp and watchdog clock [s]
# simavr's UART hands received bytes to the firmware later than the runner feeds them (its
# last_rx_cycle): measured 2 ms for one 22-byte frame, more when the host's writes bunch. So
# times from the last byte fed get this allowance; times from the trip itself do not.
UART_LAG_S = 0.015
MIN_PULSE_CYCLES = 2 * F_CPU // 1_000_000  # 2 us (PROTOCOL.md, DIR_SETUP_US)
Rates = tuple[int, int, int, int]


@pytest.fixture(scope='module')
def elf() -> Path:
    res = subprocess.run([str(REPO / 'tools' / 'ensure_avr_toolchain.sh')], capture_output=True,
                         text=True, check=False)
    if res.returncode != 0:
        missing('gcc-avr/avr-libc/simavr not installed and cannot be installed here: '
                f'{res.stderr.strip()}')
    return build('uno')


@pytest.fixture
def mcu(elf: Path, tmp_path: Path) -> Iterator[SimMcu]:
    m = SimMcu(elf, tmp_path / 'stats.json')
    try:
        yield m
    finally:
        m.close()


def drive_until(m: SimMcu, rates: Rates, cond: Callable[[p.Status], bool], what: str,
                timeout_s: float = 20.0) -> p.Status:
    """Send SET_RATES at 50 Hz until a STATUS satisfies ``cond``."""
    n = len(m.statuses)
    for _ in range(int(timeout_s / 0.02)):
        m.drive(rates, 0.02)
        for s in m.statuses[n:]:
            if cond(s):
                return s
        n = len(m.statuses)
    raise AssertionError(f'timed out after {timeout_s} s of SET_RATES {rates} waiting for {what}; '
                         f'last STATUS {m.statuses[-1:]}')


def ramp_slopes(statuses: list[p.Status], motor: int) -> set[float]:
    """Rate change per ms [steps/s per ms] between consecutive STATUS frames on a ramp.

    Only pairs where the rate moved and the later rate is not zero (a ramp clipped at zero
    would give a smaller slope).
    """
    return {abs(b.rate[motor] - a.rate[motor]) / (b.uptime_ms - a.uptime_ms)
            for a, b in itertools.pairwise(statuses)
            if b.uptime_ms > a.uptime_ms and a.rate[motor] != b.rate[motor] != 0}


def ack(m: SimMcu, msg: p.Message) -> p.Ack:
    reply = m.request(msg).msg
    assert isinstance(reply, p.Ack), f'{msg} answered {reply}'
    return reply


def nak(m: SimMcu, msg: p.Message) -> p.NakError:
    reply = m.request(msg).msg
    assert isinstance(reply, p.Nak), f'{msg} answered {reply}'
    return p.NakError(reply.error)


def test_hello_and_the_50hz_status_stream(mcu: SimMcu) -> None:
    reply = mcu.request(p.Hello()).msg
    assert reply == p.HelloReply(p.PROTOCOL_VERSION, 4, MAX_STEP_RATE, MAX_STEP_ACCEL, WATCHDOG_MS)
    first = mcu.status()
    assert first.position == (0, 0, 0, 0) and first.rate == (0, 0, 0, 0)
    assert not first.status_flags & (p.StatusFlag.ENABLED | p.StatusFlag.ESTOP)
    n = len(mcu.statuses)
    mcu.wait_for(lambda f: isinstance(f.msg, p.Status) and f.msg.uptime_ms >= first.uptime_ms + 400,
                 20.0, '400 ms of STATUS stream')
    ups = [s.uptime_ms for s in mcu.statuses[n - 1:]]
    assert len(ups) >= 20
    assert all(19 <= b - a <= 21 for a, b in itertools.pairwise(ups)), ups
    assert (ups[-1] - ups[0]) / (len(ups) - 1) == pytest.approx(20.0, abs=0.2)
    assert mcu.stats()['enable_level'] == 1  # ~EN high: drivers released at power-up


def test_commanded_rates_make_the_expected_steps_and_pulses(mcu: SimMcu) -> None:
    ack(mcu, p.Enable(1))
    assert mcu.stats()['enable_level'] == 0  # ~EN low: drivers energised
    target: Rates = (1000, -2000, 3000, 4000)
    a = drive_until(mcu, target, lambda s: s.rate == target, 'the ramp to reach the targets')
    pins_a = mcu.stats(signal.SIGUSR2)  # step periods measured from here, at constant speed
    mcu.drive(target, 0.6)
    b = drive_until(mcu, target, lambda s: s.uptime_ms >= a.uptime_ms + 400, '400 ms at speed')
    pins_b = mcu.stats()
    assert b.rate == target
    tick = F_CPU // 40_000  # [cycles] step timer period
    # An edge may wait for one other interrupt or atomic block to end: the UART ISRs are 35-39
    # instructions (about 70 cycles with entry and exit), the rate update's atomic block copies
    # four 32-bit increments, and the step ISR's own path varies with which motors step. When
    # this was 64 cycles a make test measured a period 90 cycles short of its tick (a host byte
    # arrived just as the step interrupt fired): 160 cycles, 10 us.
    latency = 160
    for i, r in enumerate(target):
        # pulse timing on the pin: every period is F/r rounded to the 25 us tick grid (plus the
        # latency other interrupts may add to the step interrupt)
        m = pins_b['motors'][i]
        ideal = F_CPU / abs(r)
        assert m['periods'] > 0.3 * abs(r), m
        assert ideal - tick - latency <= m['min_period_cycles'] <= ideal, (i, m)
        assert ideal <= m['max_period_cycles'] <= ideal + tick + latency, (i, m)
    dt_s = (b.uptime_ms - a.uptime_ms) / 1000.0
    for i, r in enumerate(target):
        # STATUS counters: exactly rate * time, to a step and the 1 ms clock resolution
        assert b.position[i] - a.position[i] == pytest.approx(r * dt_s, abs=2 + abs(r) * 0.001)
        # the pins: rising edges per simulated second
        edges = pins_b['motors'][i]['rising'] - pins_a['motors'][i]['rising']
        seconds = (pins_b['cycle'] - pins_a['cycle']) / F_CPU
        assert edges / seconds == pytest.approx(abs(r), rel=0.01, abs=5)

    reversed_: Rates = (-1000, -2000, 3000, 4000)  # motor 0 changes direction while moving
    drive_until(mcu, reversed_, lambda s: s.rate == reversed_, 'motor 0 to reverse')
    stop: Rates = (0, 0, 0, 0)
    n_stop = len(mcu.statuses)
    drive_until(mcu, stop, lambda s: s.rate == stop, 'the ramp down to zero')
    # a normal SET_RATES to zero ramps at max_step_accel (4 steps/s per ms), not at STOP_DECEL
    on_ramp = [s for s in mcu.statuses[n_stop:] if 0 < s.rate[3] < target[3]]
    assert len(on_ramp) >= 40 and ramp_slopes(on_ramp, 3) == {MAX_STEP_ACCEL / 1000}
    mcu.drive(stop, 0.1)
    final = mcu.request(p.GetStatus()).msg
    assert isinstance(final, p.Status)
    pins = mcu.stats()
    for i, m in enumerate(pins['motors']):
        # the firmware's counters are exactly the edges on its STEP pin, signed by its DIR pin
        assert m['position'] == final.position[i], (i, m)
        assert m['min_high_cycles'] >= MIN_PULSE_CYCLES, (i, m)
        assert m['min_low_cycles'] >= MIN_PULSE_CYCLES, (i, m)
    for i in (0, 1):  # motors whose DIR pin changed before they stepped
        setup = pins['motors'][i]['min_dir_setup_cycles']
        assert setup >= MIN_PULSE_CYCLES, (i, pins['motors'][i])
    assert final.position[0] < pins['motors'][0]['rising']  # it went back some way
    assert final.flags == p.StatusFlag.ENABLED


def test_watchdog_stops_the_motors_when_the_host_goes_silent(mcu: SimMcu) -> None:
    ack(mcu, p.Enable(1))
    target: Rates = (4000, -4000, 4000, -4000)
    drive_until(mcu, target, lambda s: s.rate == target, 'the ramp to reach the targets')
    # silence: no frame at all from now on
    n_silent = len(mcu.statuses)
    stopped = mcu.wait_for(
        lambda f: isinstance(f.msg, p.Status) and f.msg.rate == (0, 0, 0, 0), 20.0,
        'the watchdog to bring the motors to rest').msg
    assert isinstance(stopped, p.Status)
    tripped = [s for s in mcu.statuses[n_silent:] if s.status_flags & p.StatusFlag.WATCHDOG_TRIPPED]
    assert len([s for s in tripped if s.rate[0] != 0]) >= 4
    for i in range(4):  # ramped down at stop_decel (40 steps/s per ms), not cut, not 4
        assert ramp_slopes(tripped, i) == {STOP_DECEL / 1000}, (i, tripped)
    assert stopped.status_flags & p.StatusFlag.WATCHDOG_TRIPPED
    assert stopped.status_flags & p.StatusFlag.ENABLED  # a trip stops, it does not release
    later = mcu.status()
    mcu.pump(0.2)
    assert mcu.statuses[-1].position == later.position  # at rest
    pins = mcu.stats()
    last_rx = pins['uart']['last_rx_cycle']
    last_step = max(m['last_edge_cycle'] for m in pins['motors'])
    # The trip instant [firmware ms] from the first tripped STATUS (slope exact, checked above):
    # its rate is 4000 - 40 per ramp tick since the trip, the trip's own tick included.
    moving = [s for s in tripped if s.rate[0] != 0]
    trip_ms = moving[0].uptime_ms + 1 - (4000 - moving[0].rate[0]) * 1000 // STOP_DECEL
    zero_ms = moving[-1].uptime_ms + moving[-1].rate[0] * 1000 // STOP_DECEL
    assert zero_ms - trip_ms + 1 <= (4000 / STOP_DECEL + TICK_S) * 1000  # ramp ticks to zero
    stop_s = (last_step - last_rx) / F_CPU
    after_trip_s = last_step / F_CPU - trip_ms / 1000
    print(f'firmware watchdog stop from 4000 steps/s: last STEP edge {stop_s:.4f} s after the '
          f'last byte fed, {after_trip_s:.4f} s after the trip; rates zero {zero_ms - trip_ms} '
          'ms after the trip tick')
    # trip watchdog_ms after the frame (to the 1 ms tick), then 4000 / stop_decel = 0.1 s of ramp
    ramp_s = 4000 / STOP_DECEL
    trip_after_rx_s = trip_ms / 1000 - last_rx / F_CPU
    assert WATCHDOG_MS / 1000 - TICK_S <= trip_after_rx_s <= WATCHDOG_MS / 1000 + UART_LAG_S
    assert 0.0 < after_trip_s <= ramp_s + TICK_S, after_trip_s
    assert WATCHDOG_MS / 1000 <= stop_s <= WATCHDOG_MS / 1000 + ramp_s + TICK_S + UART_LAG_S
    # the next valid SET_RATES clears the flag and resumes
    ack(mcu, p.SetRates(target))
    resumed = drive_until(mcu, target, lambda s: s.rate[0] > 0, 'the motors to resume')
    assert not resumed.status_flags & p.StatusFlag.WATCHDOG_TRIPPED


def test_estop_enable_and_nak_rules(mcu: SimMcu) -> None:
    assert nak(mcu, p.SetRates((100, 0, 0, 0))) == p.NakError.NOT_ENABLED  # power-up: disabled
    ack(mcu, p.SetRates((0, 0, 0, 0)))  # zero rates are fine while disabled
    assert nak(mcu, p.Enable(2)) == p.NakError.BAD_PAYLOAD
    ack(mcu, p.Enable(1))
    target: Rates = (3000, -3000, 3000, -3000)
    drive_until(mcu, target, lambda s: s.rate == target, 'the ramp to reach the targets')
    ack(mcu, p.Estop())
    s = mcu.status()
    assert s.rate == (0, 0, 0, 0)  # at once, no ramp
    assert s.status_flags & p.StatusFlag.ESTOP and not s.status_flags & p.StatusFlag.ENABLED
    mcu.pump(0.1)
    assert mcu.statuses[-1].position == s.position
    assert mcu.stats()['enable_level'] == 1
    assert nak(mcu, p.SetRates(target)) == p.NakError.ESTOP_ACTIVE
    assert nak(mcu, p.Enable(1)) == p.NakError.ESTOP_ACTIVE
    ack(mcu, p.ClearEstop())
    assert not mcu.status().status_flags & (p.StatusFlag.ESTOP | p.StatusFlag.ENABLED)
    assert nak(mcu, p.SetRates(target)) == p.NakError.NOT_ENABLED  # still released
    ack(mcu, p.Enable(1))
    assert mcu.status().status_flags & p.StatusFlag.ENABLED


def test_rates_over_the_limit_are_scaled_together(mcu: SimMcu) -> None:
    ack(mcu, p.Enable(1))
    # peak 30000 > 20000: all four scaled by 2/3, directions kept
    want: Rates = (20000, 2000, 0, -1000)
    s = drive_until(mcu, (30000, 3000, 0, -1500),
                    lambda s: s.rate[1] == want[1] and s.rate[3] == want[3], 'the scaled rates')
    assert s.status_flags & p.StatusFlag.RATE_CLAMPED
    s = drive_until(mcu, (1000, 0, 0, 0), lambda s: s.rate[1] == 0, 'an unclamped command')
    assert not s.status_flags & p.StatusFlag.RATE_CLAMPED


def test_corrupted_frames_are_counted_and_never_acted_on(mcu: SimMcu) -> None:
    ack(mcu, p.Enable(1))
    bad = bytearray(p.encode(p.SetRates((5000, 5000, 5000, 5000)), 77))
    bad[6] ^= 0x10  # one bit of the payload
    mcu.write_raw(bytes([0x00, 0xA5, 0xA5, 0x13]) + bytes(bad) + bytes([0xA5, 0x02]))
    mcu.pump(0.1)
    s = mcu.request(p.GetStatus()).msg
    assert isinstance(s, p.Status)
    assert s.crc_errors == 1
    assert s.rate == (0, 0, 0, 0) and s.position == (0, 0, 0, 0)
    assert not any(isinstance(f.msg, p.Ack | p.Nak) and f.msg.seq == 77 for f in mcu.frames)
    ack(mcu, p.SetRates((500, 0, 0, 0)))  # the stream resynchronised
    moving = drive_until(mcu, (500, 0, 0, 0), lambda s: s.rate[0] == 500, 'the valid command')
    assert moving.crc_errors == 1


def test_set_rates_cut_to_its_header_then_estop_then_silence_stops_at_the_timeout(
        mcu: SimMcu) -> None:
    """The ESTOP behind an unfinished frame is acted on after the inter-byte timeout (10 ms),
    long before the 300 ms watchdog would have stopped the motors."""
    ack(mcu, p.Enable(1))
    drive_until(mcu, (2000, 2000, 2000, 2000), lambda s: s.rate[0] == 2000, 'moving')
    cut = p.encode(p.SetRates((0, 0, 0, 0)), mcu.seq)[:4]
    mcu.seq = (mcu.seq + 1) & 0xFF
    estop_seq = mcu.send_raw_frame(p.Estop(), prefix=cut)
    f = mcu.wait_for(lambda f: isinstance(f.msg, p.Ack) and f.msg.seq == estop_seq, 2.0,
                     'the ESTOP ACK')
    first = mcu.wait_for(lambda f: isinstance(f.msg, p.Status), 2.0, 'a STATUS').msg
    assert isinstance(f.msg, p.Ack) and isinstance(first, p.Status)
    assert first.status_flags & p.StatusFlag.ESTOP and first.rate == (0, 0, 0, 0)
    # Stopped by the ESTOP, not by the watchdog (which would also set WATCHDOG_TRIPPED).
    assert not first.status_flags & p.StatusFlag.WATCHDOG_TRIPPED


def test_a_duplicated_or_stale_set_rates_is_not_applied(mcu: SimMcu) -> None:
    ack(mcu, p.Enable(1))
    seq_fast = ack(mcu, p.SetRates((3000, 0, 0, 0))).seq
    ack(mcu, p.SetRates((500, 0, 0, 0)))
    mcu.seq = seq_fast  # replay the older command with its SEQ
    assert nak(mcu, p.SetRates((3000, 0, 0, 0))) is p.NakError.STALE_SEQ
    mcu.seq = (seq_fast + 2) & 0xFF
    s = drive_until(mcu, (500, 0, 0, 0), lambda s: s.rate[0] == 500, 'the newer command')
    assert s.rate[0] == 500


def test_driver_node_drives_the_simulated_board_and_its_death_trips_the_watchdog(
        elf: Path, tmp_path: Path, procs: ProcessGroup) -> None:
    """driver_node on the firmware's pty, as on a real board: /cmd_vel moves the STEP pins."""
    link = tmp_path / 'apf_base'  # procs' processes get the test's private ROS_DOMAIN_ID
    with SimMcu(elf, tmp_path / 'stats.json', link=link, connect=False) as mcu:
        run_driver_node_against(mcu, link, procs)


def run_driver_node_against(mcu: SimMcu, link: Path, procs: ProcessGroup) -> None:
    # The ROS side runs in its own process (test/scripts/drive_until_rates.py): an rclpy node in
    # this pytest process crashed Fast DDS when destroyed after the driver was SIGKILLed.
    driver = procs.start([sys.executable, '-m', 'apf_base_driver.driver_node', '--ros-args',
                          '-p', f'port:={link}'], 'driver_node')
    cmd = kin.Twist2D(0.2, 0.0, 0.0)
    want = kin.twist_to_step_rates(kin.KinematicsParams(), cmd).rates
    drive = procs.start([sys.executable, SCRIPTS / 'drive_until_rates.py', str(cmd.vx), '60',
                         *(str(r) for r in want)], 'drive_until_rates')
    deadline = time.monotonic() + 75
    while '"done": true' not in procs.log(drive):
        if drive.poll() is not None and '"done": true' not in procs.log(drive):
            pytest.fail(f'driver_node never reached the kinematics rates {want}\n'
                        f'{procs.dump()}\n{mcu.log[-2000:]}')
        assert time.monotonic() < deadline, f'drive_until_rates hung\n{procs.dump()}'
        time.sleep(0.05)
    moving = mcu.stats()
    for i, r in enumerate(want):
        m = moving['motors'][i]
        assert m['rising'] > 0 and (m['position'] > 0) == (r > 0), (i, r, m)
    # driver_node dies without a word: the firmware's watchdog must stop the motors
    procs.managed(driver).signal(signal.SIGKILL)
    driver.wait(10)

    def at_rest() -> bool:
        st = mcu.stats()
        return st['cycle'] - max(m['last_edge_cycle'] for m in st['motors']) > F_CPU // 5
    deadline = time.monotonic() + 30.0
    while not at_rest():
        assert time.monotonic() < deadline, f'motors still stepping\n{mcu.log[-2000:]}'
        time.sleep(0.1)
    pins = mcu.stats()
    stop_s = (max(m['last_edge_cycle'] for m in pins['motors'])
              - pins['uart']['last_rx_cycle']) / F_CPU
    peak = max(abs(r) for r in want)
    print(f'driver_node SIGKILL at {peak} steps/s: firmware stop {stop_s:.4f} s after the '
          'last byte')
    assert WATCHDOG_MS / 1000 <= stop_s <= (WATCHDOG_MS / 1000 + peak / STOP_DECEL + TICK_S
                                            + UART_LAG_S), stop_s
    mcu.connect()  # the board is still up: it tells why it stopped
    s = mcu.request(p.GetStatus()).msg
    assert isinstance(s, p.Status)
    assert s.rate == (0, 0, 0, 0) and s.status_flags & p.StatusFlag.WATCHDOG_TRIPPED


def test_mega2560_build_steps_on_its_cnc_shield_pins(tmp_path: Path) -> None:
    """The second target: the same firmware on an ATmega2560, CNC Shield V3 on Mega pins."""
    elf = build('mega2560')
    with SimMcu(elf, tmp_path / 'stats.json', board='mega2560') as m:
        reply = m.request(p.Hello()).msg
        assert reply == p.HelloReply(p.PROTOCOL_VERSION, 4, MAX_STEP_RATE, MAX_STEP_ACCEL,
                                     WATCHDOG_MS)
        ack(m, p.Enable(1))
        assert m.stats()['enable_level'] == 0
        target: Rates = (1500, -1500, 750, -3000)
        drive_until(m, target, lambda s: s.rate == target, 'the ramp to reach the targets')
        drive_until(m, (0, 0, 0, 0), lambda s: s.rate == (0, 0, 0, 0), 'the ramp down')
        m.drive((0, 0, 0, 0), 0.1)
        final = m.request(p.GetStatus()).msg
        assert isinstance(final, p.Status)
        pins = m.stats()
    for i, r in enumerate(target):
        assert pins['motors'][i]['position'] == final.position[i] != 0
        assert (final.position[i] > 0) == (r > 0)
