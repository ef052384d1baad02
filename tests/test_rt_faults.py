"""Each injected fault on the dry backend (the twin in simulated time, fake clock): the safe state is reached
within the stated number of cycles, the written command never leaves its limits, the fault is latched and
logged, and the log is complete up to the fault (and after it: the loop keeps logging in the safe state)."""

import json

import numpy as np
import pytest

from maglab.rt.log import COLUMN, read_log
from maglab.rt.session import execute, plan_run
from maglab.sim.scenario import load_scenario

ONSET_S = 0.3
# fault -> (scenario, detecting check, cycles allowed from the onset cycle to the safe state)
DETECTED = {
    "dropout": ("default", "range", 0),         # 0 V reads as a 59.6 mm gap
    "rail": ("default", "range", 0),            # +5 V reads as a negative gap
    "nan": ("default", "nan", 0),
    "stuck": ("default", "stuck", 20),          # stuck_cycles = max(20, 0.1 s / T) while the command moves
    "noise": ("default", "rate", 5),            # 0.5 V RMS burst: a jump faster than 0.5 m/s
    "lost": ("default", "stale", 4),            # 3 held cycles (stale_max_cycles), then the safe state
    "corrupted": ("default", "stale", 4),       # the CRC rejects every frame: nothing fresh arrives
    "delayed": ("default", "stale", 4),         # 50 ms old samples: older than max_age_s = 3 T
    "link": ("default", "stale", 4),
    "exception": ("default", "controller_exception", 0),
    "stall": ("default-1khz", "watchdog", 11),  # 20 ms stall at 1 kHz: the 10 ms watchdog fires during it
    "mass": ("default", "tracking", 20),        # +50 % mass: the ball drops, |r - z| > 3 mm + step for 5 cycles
    "amp_gain": ("default", "tracking", 20),    # driver gain x 0.3: the ball drops
    "bias@0.3:3": ("default", "tracking", 20),  # 3 V/s sensor drift pushes the ball onto the support
    "gain@0.3:3": ("default", "tracking", 20),
    "reordered": ("default", "tracking", 20),   # every other cycle holds: the marginal 100 Hz loop is lost
}


def run(tmp_path, scenario, fault, duration_s=1.0):
    plan = plan_run(load_scenario(scenario), duration_s=duration_s, faults=[fault] if fault else [])
    result = execute(plan, "dry", log_dir=tmp_path / "log")
    return plan, result, read_log(tmp_path / "log")


@pytest.mark.parametrize("fault", sorted(DETECTED))
def test_fault_reaches_the_safe_state(tmp_path, fault):
    scenario, kind, allowed = DETECTED[fault]
    spec = fault if "@" in fault else f"{fault}@{ONSET_S}"
    plan, result, rows = run(tmp_path, scenario, spec)
    period = plan.setup.period_s
    onset = round(ONSET_S / period)
    assert result["faults"], f"{fault}: no fault latched"
    first = result["faults"][0]
    assert first["kind"] == kind
    assert onset <= first["cycle"] <= onset + allowed
    assert first["safe_state_cycle"] == first["cycle"] and result["safe_state"]
    limits = plan.limits
    command = rows[:, COLUMN["command_V"]]
    assert np.all((command >= limits.command_min_V) & (command <= limits.command_max_V))
    cycles = rows[:, COLUMN["cycle"]].astype(int)
    after = cycles >= first["cycle"]
    assert np.all(command[after] == limits.safe_command_V)  # coil off from the detecting cycle on
    assert np.all(rows[after, COLUMN["verdict"]][1:] == 2)
    expected = np.arange(plan.options.n_cycles)
    if result["timing"]["missed_cycles"] == 0:
        assert np.array_equal(cycles, expected)            # every cycle logged, before and after the fault
    else:
        assert np.all(np.diff(cycles) >= 1) and cycles[0] == 0 and cycles.size == expected.size - \
            result["timing"]["missed_cycles"]
    assert result["samples_lost"] == 0 and result["samples_logged"] == cycles.size
    events = json.loads((tmp_path / "log" / "events.json").read_text())
    assert events[0]["kind"] == kind and events[0]["cycle"] == first["cycle"]


def test_link_loss_turns_the_coil_off_on_the_twin_side_too(tmp_path):
    _, result, _ = run(tmp_path, "default", "link@0.3")
    assert result["backend_health"]["twin_host_silent"]  # the twin's own host-silence timeout fired


def test_corrupted_frames_are_counted(tmp_path):
    _, result, _ = run(tmp_path, "default", "corrupted@0.3")
    assert result["backend_health"]["frames_rejected"] >= 4


@pytest.mark.parametrize("fault", ["duplicated@0.3", "bias@0.3", "gain@0.3"])
def test_tolerated_faults_ride_through(tmp_path, fault):
    """Duplicates are dropped by their sequence number; a slow sensor drift (0.5 V/s, or 0.5/s of gain, over 0.7 s)
    moves the ball with it and stays inside every check (undetectable from the sensor alone)."""
    _, result, rows = run(tmp_path, "default", fault)
    assert result["faults"] == [] and not result["safe_state"]
    assert result["metrics"]["levitated"]
    if fault.startswith("duplicated"):
        _, _, nominal_rows = run(tmp_path / "nominal", "default", None)
        assert np.array_equal(rows[:, COLUMN["true_gap_m"]], nominal_rows[:, COLUMN["true_gap_m"]])
        assert result["backend_health"]["samples_repeated"] >= 10


def test_stall_under_the_watchdog_is_skipped_not_burst(tmp_path):
    """20 ms at 100 Hz is two periods, under the 50 ms watchdog: the loop skips to the next aligned deadline (two
    missed cycles, one overrun, no catch-up burst) and acts on the fresh sample there, never on the stale one.
    The thesis' marginal 100 Hz loop does not survive the 30 ms of held command: the tracking check trips later."""
    _, result, rows = run(tmp_path, "default", "stall@0.3")
    assert result["timing"]["missed_cycles"] == 2 and result["timing"]["overruns"] == 1
    assert result["timing"]["missed_cycles_after_warmup"] == 0       # cycle 30, inside the 100-cycle warm-up
    cycles = rows[:, COLUMN["cycle"]].astype(int)
    assert 31 not in cycles and 32 not in cycles and 33 in cycles
    after = rows[cycles == 33][0]
    assert after[COLUMN["sample_seq"]] == 33 and after[COLUMN["verdict"]] == 0
    assert [f["kind"] for f in result["faults"]] == ["tracking"] and result["faults"][0]["cycle"] > 33


def test_settled_quantized_reading_is_not_stuck(tmp_path):
    """The noise-free 1 kHz run settles on one ADC code for 100+ cycles while the command dithers by tens of
    millivolts (the false 'stuck' of the quiet-machine benchmark, reproduced here at 1.95 s by the old check):
    no fault now, and the reading does stay on one code while the command spans more than 50 mV."""
    plan, result, rows = run(tmp_path, "default-1khz", None, duration_s=2.5)
    assert result["faults"] == [] and not result["safe_state"]
    gap, command = rows[:, COLUMN["measured_gap_m"]], rows[:, COLUMN["command_V"]]
    window = plan.limits.stuck_cycles
    spans = [np.ptp(command[k:k + window]) for k in range(window, gap.size - window)
             if np.ptp(gap[k:k + window]) == 0.0]
    assert spans and max(spans) >= 0.05
