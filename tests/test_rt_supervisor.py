"""The safety supervisor cycle by cycle on a fake clock: each fault reaches the safe state within a stated
number of cycles, the command stays inside its limits, the fault is latched and logged until reset."""

import math

import pytest

from maglab.rt.clock import FakeClock
from maglab.rt.errors import RealTimeError
from maglab.rt.supervisor import FRESH, HOLD, SAFE, SafetyLimits, Supervisor

PERIOD_NS = 1_000_000
SAFE_V = -0.0014
LIMITS = dict(gap_min_m=0.0, gap_max_m=0.02, command_min_V=-1.0, command_max_V=2.0, safe_command_V=SAFE_V,
              max_slew_V_per_s=500.0, max_rate_m_per_s=0.5, stuck_cycles=100, stuck_tolerance_m=5e-6,
              stuck_accel_m_per_s2_per_V=42.0, stuck_lag_s=0.0054, stuck_expected_m=1e-4, stale_max_cycles=3,
              max_age_s=0.003, max_tracking_error_m=0.002, tracking_cycles=5, continuous_current_A=1.0,
              i2t_limit_A2s=0.01)


def run(supervisor, clock, readings, commands, currents=None):
    """Feed (gap, seq, age_ns) readings and requested commands; returns (verdicts, written commands)."""
    verdicts, written = [], []
    for k, ((gap, seq, age), u) in enumerate(zip(readings, commands)):
        clock.sleep_until((k + 1) * PERIOD_NS)
        now = clock.now_ns()
        verdict = supervisor.check_reading(k, now, gap, seq, now - age, 0.006)
        if verdict == FRESH:
            out = supervisor.limit_command(k, now, u, 0.5 if currents is None else currents[k])
        elif verdict == HOLD:
            out = supervisor.hold_command()
        else:
            out = supervisor.limit_command(k, now, u, math.nan)
        verdicts.append(verdict)
        written.append(out)
    return verdicts, written


def nominal(n, start=0):
    return [(0.006 + 1e-6 * ((k % 7) - 3), k, 0) for k in range(start, start + n)]


def fresh_supervisor():
    clock = FakeClock()
    sup = Supervisor(SafetyLimits(**LIMITS), PERIOD_NS * 1e-9)
    sup.reset(start_ns=0, command_V=0.46)
    return sup, clock


def assert_faulted_at(sup, written, verdicts, kind, fault_cycle, within):
    """Latched at the first SAFE verdict, no later than ``within`` cycles after ``fault_cycle``; every written
    command inside the limits; the safe command from the detecting cycle on."""
    assert all(LIMITS["command_min_V"] <= u <= LIMITS["command_max_V"] for u in written)
    assert sup.latched and sup.events and sup.events[0].kind == kind
    event = sup.events[0]
    assert fault_cycle <= event.cycle <= fault_cycle + within
    assert event.safe_state_cycle == event.cycle
    assert event.time_s == pytest.approx((event.cycle + 1) * PERIOD_NS * 1e-9)
    assert all(u == SAFE_V for u in written[event.cycle:])
    assert all(v == SAFE for v in verdicts[event.cycle + 1:])  # checks after the command may trip the cycle itself


def test_nominal_readings_never_trip():
    sup, clock = fresh_supervisor()
    verdicts, written = run(sup, clock, nominal(500), [0.46 + 0.01 * math.sin(k / 10) for k in range(500)])
    assert set(verdicts) == {FRESH} and not sup.events
    assert written[-1] == pytest.approx(0.46 + 0.01 * math.sin(499 / 10))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_reading_trips_in_the_same_cycle(bad):
    sup, clock = fresh_supervisor()
    readings = nominal(100)
    readings[40] = (bad, 40, 0)
    verdicts, written = run(sup, clock, readings, [0.46] * 100)
    assert_faulted_at(sup, written, verdicts, "nan", 40, 0)


def test_out_of_range_reading_trips_in_the_same_cycle():
    sup, clock = fresh_supervisor()
    readings = nominal(100)
    readings[30:] = [(0.0596, k, 0) for k in range(30, 100)]  # sensor dropout: 0 V reads as 59.6 mm
    verdicts, written = run(sup, clock, readings, [0.46] * 100)
    assert_faulted_at(sup, written, verdicts, "range", 30, 0)


def test_jump_faster_than_the_ball_trips_rate():
    sup, clock = fresh_supervisor()
    readings = nominal(100)
    readings[50:] = [(0.0075, k, 0) for k in range(50, 100)]  # 1.5 mm in 1 ms = 1.5 m/s
    verdicts, written = run(sup, clock, readings, [0.46] * 100)
    assert_faulted_at(sup, written, verdicts, "rate", 50, 0)


def test_stuck_reading_while_actuating_trips_after_the_window():
    """The reading freezes at cycle 60 while the controller hunts (0.2 V at 5 Hz: millimetres of motion for a
    free ball): latched once the window of stuck_cycles is full, at the latest a quarter window later."""
    sup, clock = fresh_supervisor()
    readings = nominal(400)
    readings[60:] = [(0.0061, k, 0) for k in range(60, 400)]
    commands = [0.46] * 60 + [0.46 + 0.2 * math.sin(2 * math.pi * 5.0 * (k - 60) * 1e-3) for k in range(60, 400)]
    verdicts, written = run(sup, clock, readings, commands)
    window = LIMITS["stuck_cycles"]
    assert_faulted_at(sup, written, verdicts, "stuck", 60, window + window // 4)
    assert sup.events[0].cycle >= 60 + window


@pytest.mark.parametrize("flicker", [False, True])
def test_quantized_settled_reading_with_a_dithering_command_is_not_stuck(flicker):
    """A settled ball on one ADC code (3.4 um at 6 mm on the rig's 16-bit ADC), or flickering to the next code,
    while the command dithers by 0.2 V at 250 Hz (a quantization limit cycle): the old check (no change for the
    window while the command spans 50 mV) latched 'stuck' here; a 0.2 V dither at 250 Hz moves a free ball by
    well under a micrometre, so the constant reading is what it should be."""
    sup, clock = fresh_supervisor()
    code_m = 3.4e-6
    readings = [(0.00700116 + (code_m if flicker and k % 3 == 0 else 0.0), k, 0) for k in range(1000)]
    commands = [0.486 + (0.1 if (k // 2) % 2 else -0.1) for k in range(1000)]
    assert max(commands) - min(commands) >= 0.05
    verdicts, written = run(sup, clock, readings, commands)
    assert set(verdicts) == {FRESH} and not sup.events
    assert written[-1] == commands[-1]


def test_constant_reading_with_constant_command_is_not_stuck():
    sup, clock = fresh_supervisor()
    verdicts, _ = run(sup, clock, [(0.006, k, 0) for k in range(300)], [0.46] * 300)
    assert set(verdicts) == {FRESH} and not sup.events


def test_repeated_sequence_holds_then_trips_stale():
    sup, clock = fresh_supervisor()
    readings = nominal(100)
    readings[20:] = [(0.006, 19, 0)] * 80  # the link delivers nothing new after cycle 19
    verdicts, written = run(sup, clock, readings, [0.5] * 100)
    assert verdicts[20:23] == [HOLD] * 3 and written[20:23] == [written[19]] * 3  # no step on stale data
    assert_faulted_at(sup, written, verdicts, "stale", 20, LIMITS["stale_max_cycles"])


def test_old_or_reordered_sequence_is_not_fresh():
    sup, clock = fresh_supervisor()
    readings = nominal(30) + [(0.006, 10, 0)]
    verdicts, _ = run(sup, clock, readings, [0.46] * 31)
    assert verdicts[-1] == HOLD


def test_old_timestamp_is_stale():
    sup, clock = fresh_supervisor()
    readings = nominal(100)
    readings[10:] = [(0.006, k, 5 * PERIOD_NS) for k in range(10, 100)]  # 5 ms old, limit 3 ms
    verdicts, written = run(sup, clock, readings, [0.46] * 100)
    assert_faulted_at(sup, written, verdicts, "stale", 10, LIMITS["stale_max_cycles"])


def test_tracking_error_trips_after_its_cycles():
    sup, clock = fresh_supervisor()
    readings = [(0.006 + min(k, 80) * 4e-5, k, 0) for k in range(150)]  # drifts away 40 um per cycle
    verdicts, written = run(sup, clock, readings, [0.46] * 150)
    first_out = next(k for k, (g, _, _) in enumerate(readings) if abs(g - 0.006) > 0.002)
    assert_faulted_at(sup, written, verdicts, "tracking", first_out, LIMITS["tracking_cycles"])


def test_i2t_trips_when_the_coil_is_overdriven():
    sup, clock = fresh_supervisor()
    currents = [0.5] * 50 + [2.0] * 100  # (4 - 1) A2 * 1 ms per cycle: 0.01 A2s after 4 cycles
    verdicts, written = run(sup, clock, nominal(150), [0.46] * 150, currents)
    assert_faulted_at(sup, written, verdicts, "i2t", 50, 4)


def test_non_finite_command_trips_command():
    sup, clock = fresh_supervisor()
    commands = [0.46] * 40 + [math.nan] * 10
    verdicts, written = run(sup, clock, nominal(50), commands)
    assert sup.events[0].kind == "command" and sup.events[0].cycle == 40
    assert all(u == SAFE_V for u in written[40:])


def test_clamp_and_slew_keep_the_command_inside_its_limits():
    sup, clock = fresh_supervisor()
    commands = [50.0] * 20 + [-50.0] * 40
    _, written = run(sup, clock, nominal(60), commands)
    step = LIMITS["max_slew_V_per_s"] * PERIOD_NS * 1e-9
    assert all(LIMITS["command_min_V"] <= u <= LIMITS["command_max_V"] for u in written)
    assert max(abs(b - a) for a, b in zip(written, written[1:])) <= step + 1e-12
    assert written[0] == pytest.approx(0.46 + step) and written[-1] == LIMITS["command_min_V"]
    assert not sup.events


def test_latch_holds_until_reset_then_clears():
    sup, clock = fresh_supervisor()
    readings = nominal(50)
    readings[10] = (math.nan, 10, 0)
    verdicts, _ = run(sup, clock, readings, [0.46] * 50)
    assert verdicts[10:] == [SAFE] * 40 and len(sup.events) == 1
    sup.reset()
    assert not sup.latched and sup.command_V == SAFE_V and len(sup.events) == 1  # the log keeps the fault
    verdicts, _ = run(sup, clock, nominal(10, start=100), [0.0] * 10)
    assert set(verdicts) == {FRESH}


def test_trip_from_another_thread_latches():
    sup, _ = fresh_supervisor()
    assert sup.trip("deadline_watchdog", 7, 8_000_000) == SAFE_V
    assert sup.latched and sup.events[0].kind == "deadline_watchdog" and sup.events[0].time_s == 0.008


def test_bad_limits_are_one_clear_message():
    with pytest.raises(RealTimeError, match="'safe_command_V' parameter of SafetyLimits"):
        SafetyLimits(**{**LIMITS, "safe_command_V": 5.0})
    with pytest.raises(RealTimeError, match="'gap_min_m'"):
        SafetyLimits(**{**LIMITS, "gap_min_m": 0.03})
    with pytest.raises(RealTimeError, match="'max_rate_m_per_s'"):
        SafetyLimits(**{**LIMITS, "max_rate_m_per_s": -1.0})
