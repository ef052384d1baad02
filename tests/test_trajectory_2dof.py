"""Two-degree-of-freedom steps: the planned move (a minimum-time move with driver headroom) as feedforward, the
design's sampled loop correcting it. On the McGill twin at its 10 ms and on a rig that is not bundled (INTECO MLS
at 1 ms), the 2-DOF step is never faster than the rig's minimum-time bound, lands within 1.5x of it, and the
feedback loop keeps the margins it was designed with."""

import functools
import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from maglab.bound import BoundError, minimum_time_bound, reference_trajectory
from maglab.bound.trajectory import _lagged_at_samples, shrunk_driver_rig
from maglab.cli.main import main
from maglab.judge import TwinLoop
from maglab.judge.trajectory import track_step
from maglab.plant import MaglevPlant
from maglab.rig import load_rig
from tests.conftest import RIGS_DIR

STEP_M = 0.001


@functools.cache
def _case(name):
    """(rig, TrackedStep, the rig's bound): Method B with integral action designed on the sampled loop at the
    rig's period (PM >= 35 deg, Ms <= 6 dB), the planned move with 0.8 of the driver's range."""
    rig = load_rig(name if name == "mcgill-2015" else RIGS_DIR / f"{name}.toml")
    tracked = track_step(rig, STEP_M, sensor_bandwidth_Hz=100.0 if name == "mcgill-2015" else None)
    return rig, tracked, minimum_time_bound(rig, STEP_M)


@pytest.fixture(params=["mcgill-2015", "inteco-mls"])
def case(request):
    return _case(request.param)


def test_the_2dof_step_is_within_1_5x_of_the_bound_and_never_below_it(case):
    rig, tracked, bound = case
    step = tracked.tracked
    assert step["levitated"]
    assert tracked.bound_s == bound.minimum_time_s
    assert bound.minimum_time_s < step["settling_time_s"] <= 1.5 * bound.minimum_time_s, rig.name
    assert step["overshoot_pct"] <= 2.0
    # no static error: the final gap is the target within 1.7 um, half the McGill ADC's 3.4 um step
    assert step["steady_state_error"] * STEP_M <= 1.7e-6
    # the same loop without the feedforward is much slower: the move, not the loop, makes the speed
    alone = tracked.loop_alone["settling_time_s"]
    assert alone is None or alone > 2.0 * step["settling_time_s"]


def test_the_feedback_loop_keeps_its_designed_margins(case):
    _, tracked, _ = case
    assert tracked.loop.meets
    assert tracked.loop.sampled.frequency.phase_margin_deg >= 35.0
    assert tracked.loop.sampled.frequency.Ms_db <= 6.0


def test_the_command_stays_inside_the_driver_range(case):
    rig, tracked, _ = case
    loop = TwinLoop(rig, STEP_M)
    u = tracked.tracked["result"].series["driver_input_V"]
    u0 = loop.operating_input_V()
    low, high = loop.control_limits_V()
    assert np.all(u >= u0 + low - 1e-9) and np.all(u <= u0 + high + 1e-9)


def test_maglab_track_prints_the_same_step_and_writes_its_plot(capsys, tmp_path):
    """One CLI run, on the INTECO rig (not bundled): the same numbers as the library's track_step."""
    _, tracked, _ = _case("inteco-mls")
    plot = tmp_path / "track.png"
    assert main(["track", "--rig", str(RIGS_DIR / "inteco-mls.toml"), "--json", "--plot", str(plot)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["tracked"]["settling_time_s"] == pytest.approx(tracked.tracked["settling_time_s"], rel=1e-12)
    assert printed["ratio_to_bound"] == pytest.approx(tracked.ratio_to_bound, rel=1e-12)
    assert printed["loop"]["meets"] and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv, field", [(["--input-fraction", "0"], "--input-fraction"),
                                         (["--plot", "x.pdf"], "--plot"), (["--step", "0.05"], "step_m")])
def test_maglab_track_bad_input_is_one_line(capsys, tmp_path, argv, field):
    assert main(["track", *argv]) == 2
    err = capsys.readouterr().err
    assert field in err and err.count("\n") == 1 and "Traceback" not in err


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
