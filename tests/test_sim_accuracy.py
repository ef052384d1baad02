"""Must-show of issue 5: the twin's trajectory stays within 1 um of a tight-tolerance solve_ivp reference."""

import numpy as np
import pytest

from maglab.sim import kernel as K
from maglab.sim.loops import replay_intervals, run_compiled, run_python
from maglab.sim.scenario import load_scenario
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
