"""Pacing the host by the samples' clock: the phase-locked loop alone against a board whose clock is off by up to
2 %, then whole runs on the fake clock (the twin's sample clock off by +-3,000 ppm) on the thesis' rig at 100 Hz
and on the Humusoft CE 152 (tests/rigs, not bundled) at its 1 kHz, with the lock and without it; and the serial
backend's map of a drifting MCU clock onto the host's (the MCU's echo of the host frames)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maglab.rt import mcu_protocol, pacing
from maglab.rt.backends import HOST_PHASE
from maglab.rt.framing import encode_frame
from maglab.rt.log import COLUMN, read_log
from maglab.rt.pacing import MAX_RATE, SETTLE_CYCLES, PhaseLock
from maglab.rt.serial_backend import ECHO_WINDOW, McuInbox
from maglab.rt.session import execute, plan_run
from maglab.sim.scenario import load_scenario
from tests.conftest import RIGS_DIR, run_cli

PERIOD_NS = 1_000_000
LOCKED_CYCLES = SETTLE_CYCLES


def _board_run(ppm, start_error, cycles=2000, noise_ns=0, seed=0):
    """A host loop reading a board that samples every PERIOD_NS (1 + ppm 1e-6) on the host's clock (stamps with
    ``noise_ns`` of jitter), its first deadline ``start_error`` periods off its intended phase: the index of the
    sample each cycle read, the phase errors against the true sample instants (ns) and the lock."""
    rng = np.random.default_rng(seed)
    lock = PhaseLock(PERIOD_NS, int(HOST_PHASE * PERIOD_NS))
    board_period = PERIOD_NS * (1.0 + ppm * 1e-6)
    origin = round(start_error * PERIOD_NS) + int(HOST_PHASE * PERIOD_NS)
    read, errors, last = [], [], None
    for k in range(cycles):
        deadline = lock.deadline_ns(origin, k)
        j = math.floor(deadline / board_period)
        if j != last:
            jitter = round(rng.uniform(-noise_ns, noise_ns))
            errors.append(lock.observe(k, deadline, round(j * board_period) + jitter) + jitter)
            last = j
        read.append(j)
    return np.array(read), np.array(errors, dtype=float), lock


@settings(max_examples=60, deadline=None)
@given(ppm=st.floats(-MAX_RATE * 1e6, MAX_RATE * 1e6), start_error=st.floats(-0.2, 0.2))
def test_the_lock_reads_each_sample_once_and_settles_on_its_phase(ppm, start_error):
    read, errors, lock = _board_run(ppm, start_error)
    assert np.all(np.diff(read[1:]) == 1)          # from the second cycle on: no sample read twice, none skipped
    assert np.max(np.abs(errors[LOCKED_CYCLES:])) <= 2.0   # ns: rounding of the integer deadlines
    assert lock.clock_ppm == pytest.approx(ppm, abs=0.01)   # integer-ns stamps


def test_stamp_jitter_moves_the_deadlines_by_a_fraction_of_it():
    noise = 20_000   # +-2 % of the period, uniform: 11.5 us standard deviation
    _, errors, lock = _board_run(50.0, 0.0, cycles=5000, noise_ns=noise)
    assert np.std(errors[LOCKED_CYCLES:]) < 0.5 * noise / math.sqrt(3)
    assert lock.clock_ppm == pytest.approx(50.0, abs=10.0)


SCENARIOS = {"default": ("default", 5.0), "ce152": (str(RIGS_DIR / "humusoft-ce152-step.toml"), 3.0)}


def _dry_run(tmp_path, name, ppm):
    scenario, duration = SCENARIOS[name]
    plan = plan_run(load_scenario(scenario), duration_s=duration, twin_clock_ppm=ppm)
    result = execute(plan, "dry", log_dir=tmp_path / f"{name}{ppm:+g}")
    return plan, result, read_log(tmp_path / f"{name}{ppm:+g}")


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("ppm", [3000.0, -3000.0])
def test_a_run_follows_a_twin_whose_clock_is_off(tmp_path, name, ppm):
    plan, result, rows = _dry_run(tmp_path, name, ppm)
    period = plan.setup.period_s
    timing = result["timing"]
    assert timing["sample_clock_ppm"] == pytest.approx(ppm, abs=1e-3)
    assert timing["period_mean_s"] == pytest.approx(period * (1 + ppm * 1e-6), rel=1e-5)   # lock-in after warm-up
    age = rows[LOCKED_CYCLES:, COLUMN["sample_age_s"]]         # each deadline a quarter period after its sample
    assert np.max(np.abs(age - HOST_PHASE * period)) < 1e-3 * period
    assert result["cycles_held"] == 0 and not result["faults"] and result["samples_lost"] == 0
    _, nominal, _ = _dry_run(tmp_path, name, 0.0)   # the plant runs the same step, 0.3 % slower or faster
    assert result["metrics"]["settling_time_2pct_s"] == pytest.approx(nominal["metrics"]["settling_time_2pct_s"],
                                                                      rel=0.01)


@pytest.mark.parametrize("name", SCENARIOS)
def test_without_the_lock_the_host_slides_through_the_samples(tmp_path, monkeypatch, name):
    """The same drift on a fixed schedule (both gains 0): the deadlines cross the sample instants."""
    monkeypatch.setattr(pacing, "KP", 0.0)
    monkeypatch.setattr(pacing, "KI", 0.0)
    plan, result, rows = _dry_run(tmp_path, name, 3000.0)
    age = rows[LOCKED_CYCLES:, COLUMN["sample_age_s"]]
    assert np.ptp(age) > 0.9 * plan.setup.period_s and result["cycles_held"] > 0


@pytest.mark.parametrize("value", ["30000", "-20001", "nan"])
def test_a_clock_error_beyond_2_percent_is_refused(capsys, tmp_path, value):
    status, _, err = run_cli(capsys, "run", "--scenario", "default", "--twin-clock-ppm", value,
                             "--log-dir", str(tmp_path / "out"))
    assert status == 2 and "'--twin-clock-ppm' parameter of maglab run" in err and value in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def _mcu_us(host_ns, rate, origin_us):
    """The MCU's microsecond counter (wrapping at 2**32) at host time ``host_ns``, its clock running ``rate``."""
    return (origin_us + int(host_ns * rate) // 1000) % 2**32


@pytest.mark.parametrize("ppm", [2000.0, -2000.0])
def test_the_mcus_echo_maps_its_drifting_clock_onto_the_hosts(ppm):
    """An MCU whose clock runs ``ppm`` off (its counter near the 2**32 wrap) samples every 10 ms of its own time;
    the host sends a frame each period and reads the line only at its deadlines. The stamps mapped by the echo
    stay within a latency plus the echo window's lag of the true sample instants for 5 s (measured: -93 to -34 us
    at -2,000 ppm, +234 to +294 us at +2,000), where a fixed offset would have slid by ppm x 5 s = 10 ms."""
    rng = np.random.default_rng(1)
    rate, origin_us, period_ns = 1.0 + ppm * 1e-6, 2**32 - 2_000_000, 10_000_000
    inbox, errors = McuInbox(), []
    sent, host_seq, host_rx_us = [], 0, 0
    for j in range(500):
        sample_ns = round(j * period_ns / rate)            # the MCU's sample j, on the host's clock
        for seq, send_ns, arrive_ns in sent:                # host frames that reached the MCU before it
            if arrive_ns <= sample_ns:
                host_seq, host_rx_us = seq, _mcu_us(arrive_ns, rate, origin_us)
        sent = [s for s in sent if s[2] > sample_ns]
        payload = mcu_protocol.SAMPLE.pack(_mcu_us(sample_ns, rate, origin_us), 1.0, 0.5, 2.0,
                                           mcu_protocol.STATUS_RUNNING if j else 0, 0, 0, host_seq, host_rx_us)
        deadline_ns = sample_ns + period_ns // 4            # the host reads it at its deadline, not on arrival
        inbox.accept(encode_frame(mcu_protocol.KIND_SAMPLE, j, payload), deadline_ns)
        if j >= 20:
            errors.append(inbox.reading.stamp_ns - sample_ns)
        send_ns = deadline_ns + 50_000                       # the host's frame after its cycle's work
        inbox.sent(j, send_ns)
        sent.append((j, send_ns, send_ns + int(rng.uniform(20_000, 80_000))))   # 20-80 us on the line
    errors = np.array(errors)
    # the estimate trails the clock by up to the echo window (16 frames x ppm x T) and is early by a latency
    bound_ns = 80_000 + ECHO_WINDOW * abs(ppm) * 1e-6 * period_ns + 1_000
    assert inbox.echoes > 400 and np.max(np.abs(errors)) <= bound_ns
