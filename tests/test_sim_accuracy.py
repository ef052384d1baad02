"""Must-show of issue 5: the twin's trajectory stays within 1 um of a tight-tolerance solve_ivp reference."""

import numpy as np
import pytest

from maglab.sim import kernel as K
from maglab.sim.loops import replay_intervals, run_compiled, run_python
from maglab.sim.scenario import load_scenario, scenario_from_dict
from maglab.sim.setup import prepare

ONE_UM = 1e-6


@pytest.fixture(scope="module")
def default_setup():
    return prepare(load_scenario("default"))


def test_default_scenario_each_interval_matches_solve_ivp_with_the_same_held_inputs(default_setup):
    record, _ = run_compiled(default_setup)
    reached = replay_intervals(default_setup, record, rtol=1e-10)
    gap_error = np.abs(reached[:, 0] - record[1:, K.R_Z])
    assert record[:, K.R_Z].max() - record[:, K.R_Z].min() > 1e-3  # the step did move the ball
    assert gap_error.max() < ONE_UM
    # The current is integrated just as well (relative to its 0.5 A scale).
    assert np.abs(reached[:, 2] - record[1:, K.R_I]).max() < 1e-6


def test_default_scenario_closed_loop_matches_the_solve_ivp_loop_without_quantizers():
    """With ADC and DAC quantization off, the whole closed-loop trajectory can be compared point by point."""
    scenario = load_scenario("default").replace(sensor={"adc_bits": 0}, dac={"bits": 0})
    setup = prepare(scenario)
    twin, _ = run_compiled(setup)
    reference, _ = run_python(setup, rtol=1e-10, atol_m=1e-13)
    assert np.abs(twin[:, K.R_Z] - reference[:, K.R_Z]).max() < ONE_UM
    assert np.abs(twin[:, K.R_U_IN] - reference[:, K.R_U_IN]).max() < 1e-4  # same held inputs (V)
    assert twin[:, K.R_Z].max() > 0.0075  # the run is the large-overshoot step, not a trivial one


def _closed_loop_gap_error(scenario):
    setup = prepare(scenario)
    twin, _ = run_compiled(setup)
    reference, _ = run_python(setup, rtol=1e-10, atol_m=1e-13)
    return np.abs(twin[:, K.R_Z] - reference[:, K.R_Z]).max(), twin


def test_every_augmented_state_matches_the_reference():
    """Driver bandwidth, sensor lag, 60 Hz ripple, force step, impulse and added mass, quantizers off."""
    scenario = load_scenario("disturbances").replace(sensor={"noise_rms_V": 0.0, "adc_bits": 0}, dac={"bits": 0},
                                                     driver={"bandwidth_Hz": 200.0})
    error, twin = _closed_loop_gap_error(scenario)
    assert error < ONE_UM
    assert np.ptp(twin[:, K.R_Z]) > 1e-3 and np.ptp(twin[:, K.R_U_FILT]) > 0.1


def test_current_driver_rig_matches_the_reference():
    """Mudry's rig: current amplifier with a 500 Hz current loop, 1 mm step at z0 = 17 mm."""
    scenario = scenario_from_dict({
        "scenario": {"name": "heig", "rig": "heig-vd-2008", "duration_s": 0.6}, "controller": {"design": "pd"},
        "operating_point": {"z0_m": 0.017}, "sampling": {"period_s": 0.001}, "sensor": {"kind": "laser"},
        "dac": {"bits": 0}, "reference": {"kind": "step", "step_m": 0.001, "time_s": 0.05}})
    error, twin = _closed_loop_gap_error(scenario)
    assert error < ONE_UM
    assert twin[:, K.R_Z].max() > 0.0175


def test_step_doubling_controls_the_error_where_a_fixed_step_fails():
    """One RK4 step per 10 ms sample is unstable for the 628 rad/s sensor lag (h * rate = 6.3); with a
    tolerance the kernel doubles the substeps until two solutions agree, and lands on the reference."""
    base = load_scenario("default").replace(sensor={"adc_bits": 0}, dac={"bits": 0}, integration={"substeps": 1})
    fixed = prepare(base)
    fixed_record, _ = run_compiled(fixed)
    reference, _ = run_python(fixed, rtol=1e-10, atol_m=1e-13)
    assert not np.all(np.abs(fixed_record[:, K.R_Z] - reference[:, K.R_Z]) < 1e-4)  # wrong or blown up
    controlled = prepare(base.replace(integration={"tolerance_m": 1e-9}))
    record, _ = run_compiled(controlled)
    assert np.abs(record[:, K.R_Z] - reference[:, K.R_Z]).max() < ONE_UM
    assert record[:, K.R_SUBSTEPS].max() >= 16  # it had to refine once the ball moved
    assert 0.0 <= record[:, K.R_ERR_EST].max() < 1e-9
