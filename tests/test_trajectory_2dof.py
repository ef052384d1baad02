"""Two-degree-of-freedom steps: the planned move (a minimum-time move with driver headroom) as feedforward, the
design's sampled loop correcting it. On the McGill twin at its 10 ms and on a rig that is not bundled (INTECO MLS
at 1 ms), the 2-DOF step is never faster than the rig's minimum-time bound, lands within 1.5x of it, and the
feedback loop keeps the margins it was designed with."""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from maglab.bound import BoundError, minimum_time_bound, reference_trajectory
from maglab.bound.trajectory import _lagged_at_samples, shrunk_driver_rig
from maglab.design.auto import auto_design
from maglab.design.specs import Specs
from maglab.judge import TwinLoop, trajectory_step, twin_step
from maglab.plant import MaglevPlant, linearize
from maglab.rig import load_rig
from tests.conftest import RIGS_DIR

STEP_M = 0.001


def _loop_design(rig, sensor_bandwidth_Hz):
    """Method B with integral action on the sampled loop at the rig's period: PM >= 35 deg, Ms <= 6 dB."""
    loop = TwinLoop(rig, STEP_M, sensor_bandwidth_Hz=sensor_bandwidth_Hz)
    low, high = loop.control_limits_V()
    specs = Specs(pm_min_deg=35.05, ms_max_db=5.98, steady_state_error=0.0, period_s=rig.sample_period_s,
                  sensor_bandwidth_Hz=sensor_bandwidth_Hz, peak_voltage_per_mm_V=min(-low, high))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = auto_design("bmethod-i", linearize(rig, rig.z0_m).tf, specs, seed=0, generations=40)
    return loop, result


@pytest.fixture(scope="module", params=["mcgill-2015", "inteco-mls"])
def case(request):
    rig = load_rig(request.param if request.param == "mcgill-2015" else RIGS_DIR / f"{request.param}.toml")
    loop, result = _loop_design(rig, 100.0 if request.param == "mcgill-2015" else None)
    bound = minimum_time_bound(rig, STEP_M)
    return rig, loop, result, bound, trajectory_step(loop, result.design)


def test_the_2dof_step_is_within_1_5x_of_the_bound_and_never_below_it(case):
    rig, loop, result, bound, step = case
    assert step["levitated"]
    assert bound.minimum_time_s < step["settling_time_s"] <= 1.5 * bound.minimum_time_s, rig.name
    assert step["overshoot_pct"] <= 2.0
    # no static error: the final gap is the target within 1.7 um, half the McGill ADC's 3.4 um step
    assert step["steady_state_error"] * STEP_M <= 1.7e-6
    # the same loop without the feedforward is much slower: the move, not the loop, makes the speed
    alone = twin_step(loop, result.design.controller)
    assert alone["settling_time_s"] is None or alone["settling_time_s"] > 2.0 * step["settling_time_s"]


def test_the_feedback_loop_keeps_its_designed_margins(case):
    _, _, result, _, _ = case
    assert result.sampled.frequency.phase_margin_deg >= 35.0
    assert result.sampled.frequency.Ms_db <= 6.0


def test_the_command_stays_inside_the_driver_range(case):
    rig, loop, _, _, step = case
    u = step["result"].series["driver_input_V"]
    u0 = loop.operating_input_V()
    low, high = loop.control_limits_V()
    assert np.all(u >= u0 + low - 1e-9) and np.all(u <= u0 + high + 1e-9)


def test_the_plan_uses_only_its_share_of_the_driver_range():
    rig = load_rig("mcgill-2015")
    shrunk = shrunk_driver_rig(rig, rig.z0_m, 0.5)
    w0 = MaglevPlant(rig).equilibrium(rig.z0_m).coil_voltage_V
    assert shrunk.driver.output_min_V == pytest.approx(0.5 * w0)
    assert shrunk.driver.output_max_V == pytest.approx(w0 + 0.5 * (24.0 - w0))
    plan = reference_trajectory(rig, STEP_M, input_fraction=0.5)
    coil = rig.driver.gain_V_per_V * plan.input_V + rig.driver.offset_V
    assert coil.min() >= shrunk.driver.output_min_V - 1e-6 and coil.max() <= shrunk.driver.output_max_V + 1e-6
    assert plan.at(-1) is None and plan.at(10**6) == (plan.final_input_V, plan.target_m)


def test_the_sensor_lag_of_the_plan_is_the_exact_first_order_response():
    t = np.linspace(0.0, 0.05, 37) ** 1.3 / 0.05**0.3          # uneven nodes
    z = 0.006 + 0.001 * np.sin(80.0 * t) * t / 0.05
    period, n, bandwidth = 0.002, 25, 100.0
    got = _lagged_at_samples(t, z, period, n, bandwidth)
    w = 2 * np.pi * bandwidth
    times = period * np.arange(n)
    ode = solve_ivp(lambda tt, y: w * (np.interp(tt, t, z) - y), (0.0, times[-1]), [z[0]], t_eval=times,
                    rtol=1e-12, atol=1e-15, max_step=2e-4)
    np.testing.assert_allclose(got, ode.y[0], atol=1e-10)


def test_bad_input_fraction_is_named():
    rig = load_rig("mcgill-2015")
    with pytest.raises(BoundError, match="input_fraction"):
        reference_trajectory(rig, STEP_M, input_fraction=1.5)
