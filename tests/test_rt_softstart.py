"""Soft start, landing and stop signals on the dry backend (the twin in simulated time, fake clock): the ball
lifts off its support along the reference ramp without a kick, lands on it before the coil goes off, and a
SIGTERM mid-run gives the safe state at the next cycle and a complete log."""

import json
import os
import signal

import numpy as np
import pytest

from maglab.discrete import DifferenceEquationRunner
from maglab.rt import session
from maglab.rt.backends import DryBackend
from maglab.rt.log import COLUMN, read_log
from maglab.rt.session import execute, plan_run
from maglab.rt.softstart import SoftStart, support_hold_input_V
from maglab.sim.scenario import load_scenario

LIFT_OFF_BAND_M = 2.5e-3   # the thesis loop, designed at 6 mm, lags a 14 mm ramp by up to 2 mm (1.97 mm here)
SUPPORT_START = {"start": "support"}


class RecordingDry(DryBackend):
    """The dry twin that records every command written (the loop's, the watchdog's and the final coil-off), and
    sends itself ``signum`` after the write of ``signal_cycle``."""

    writes: list = []
    signal_cycle = None
    signum = signal.SIGTERM

    def write(self, command_V, cycle, now_ns):
        super().write(command_V, cycle, now_ns)
        RecordingDry.writes.append((cycle, command_V))
        if cycle == RecordingDry.signal_cycle:
            RecordingDry.signal_cycle = None
            os.kill(os.getpid(), RecordingDry.signum)


@pytest.fixture
def recording(monkeypatch):
    RecordingDry.writes = []
    monkeypatch.setattr(session, "DryBackend", RecordingDry)
    return RecordingDry


def support_run(tmp_path, soft_start=None, duration_s=3.0):
    scenario = load_scenario("default").replace(operating_point=SUPPORT_START)
    plan = plan_run(scenario, duration_s=duration_s, soft_start=soft_start)
    result = execute(plan, "dry", log_dir=tmp_path / "log")
    return plan, result, read_log(tmp_path / "log")


def test_lift_off_follows_the_ramp_without_a_kick(tmp_path):
    plan, result, rows = support_run(tmp_path)
    assert plan.soft_start == SoftStart(lift_off_s=2.0, landing_s=2.0)   # the default when starting on the support
    assert result["faults"] == [] and not result["safe_state"] and result["metrics"]["levitated"]
    limits, period = plan.limits, plan.setup.period_s
    z, r, u = rows[:, COLUMN["true_gap_m"]], rows[:, COLUMN["reference_m"]], rows[:, COLUMN["command_V"]]
    assert np.all((u >= limits.command_min_V) & (u <= limits.command_max_V))
    lift = round(plan.soft_start.lift_off_s / period)
    hold_V = support_hold_input_V(plan.setup.plant, plan.setup.rig)
    assert r[0] == plan.setup.rig.z_max_m and u[0] == pytest.approx(hold_V, abs=0.1)   # the pre-loaded output
    assert np.max(u[:lift]) < hold_V + 0.1 and np.min(u[:lift]) > 0.0                  # no kick
    assert np.max(np.abs(z[:lift] - r[:lift])) <= LIFT_OFF_BAND_M
    left = int(np.argmax(z < plan.setup.rig.z_max_m - 1e-4))
    assert 0 < left * period <= 0.2                                  # off the support within 0.2 s
    assert np.max(np.abs(np.diff(z[:lift]))) / period < 0.05         # and never faster than 5 cm/s
    scenario_end = plan.setup.n_samples - 1
    assert abs(z[scenario_end] - r[scenario_end]) < 20e-6            # settled on the scenario's 7 mm


def test_without_the_soft_start_the_controller_kicks(tmp_path):
    """The same start from rest with the 14 mm error at once: the command jumps to 9.5 V and the ball is lost."""
    _, result, rows = support_run(tmp_path, soft_start=SoftStart())
    assert rows[0, COLUMN["command_V"]] > 5.0
    assert result["faults"] and result["faults"][0]["kind"] == "tracking"


def test_stop_ramps_down_and_lands_before_the_coil_goes_off(tmp_path, recording):
    plan, result, rows = support_run(tmp_path)
    assert result["faults"] == [] and not result["safe_state"]
    period, support = plan.setup.period_s, plan.setup.rig.z_max_m
    n = plan.setup.n_samples
    cycles = rows[:, COLUMN["cycle"]].astype(int)
    assert np.array_equal(cycles, np.arange(plan.options.n_cycles)) and plan.options.n_cycles > n
    z, r, contact = rows[:, COLUMN["true_gap_m"]], rows[:, COLUMN["reference_m"]], rows[:, COLUMN["contact"]]
    assert np.all(np.diff(r[n - 1:]) >= 0.0) and r[-1] == support          # the reference ramps down to it
    settle = round(plan.soft_start.settle_s / period)
    assert np.all(contact[-settle:] == 1) and np.all(z[-settle:] == support)   # resting on the support
    touch = n + int(np.argmax(contact[n:] == 1))
    speed = (z[touch] - z[touch - 1]) / period
    assert speed < 0.05       # a coil-off drop from 7 mm hits the support at 0.5 m/s
    last_cycle, last_command = recording.writes[-1]
    assert last_command == plan.limits.safe_command_V and last_cycle == cycles[-1]   # then the coil off
    assert all(command != plan.limits.safe_command_V for _, command in recording.writes[:-1])
    assert result["metrics"]["levitated"] and result["samples_logged"] == plan.options.n_cycles


def test_sigterm_mid_run_gives_the_safe_state_then_a_complete_log(tmp_path, recording):
    previous = signal.getsignal(signal.SIGTERM)
    recording.signal_cycle = 50
    plan = plan_run(load_scenario("default"), duration_s=1.0)
    result = execute(plan, "dry", log_dir=tmp_path / "log")
    assert signal.getsignal(signal.SIGTERM) is previous                  # the handler is restored
    assert result["stopped_by"] == "SIGTERM" and result["safe_state"]
    fault = result["faults"][0]
    assert fault["kind"] == "signal" and fault["cycle"] == 51 and fault["safe_state_cycle"] == 51
    rows = read_log(tmp_path / "log")
    cycles = rows[:, COLUMN["cycle"]].astype(int)
    assert np.array_equal(cycles, np.arange(52)) and result["samples_lost"] == 0   # every cycle up to the stop
    assert rows[-1, COLUMN["command_V"]] == plan.limits.safe_command_V and rows[-1, COLUMN["verdict"]] == 2
    safe = [command for cycle, command in recording.writes if cycle >= 51]
    assert safe and all(command == plan.limits.safe_command_V for command in safe)
    events = json.loads((tmp_path / "log" / "events.json").read_text())
    assert events[0]["kind"] == "signal"


def test_preload_gives_the_output_at_once_and_holds_it():
    """The thesis controller's slow lag (0.019 rad/s) holds a pre-load within 3 % over a second of zero error;
    an exact integrator would hold it exactly."""
    plan = plan_run(load_scenario("default"), duration_s=1.0)
    runner = DifferenceEquationRunner(plan.setup.difference_equation)
    runner.preload(0.3)
    outputs = [runner.step(0.0) for _ in range(100)]
    assert outputs[0] == pytest.approx(0.3, rel=1e-12)
    assert all(abs(u - 0.3) < 0.009 for u in outputs)
