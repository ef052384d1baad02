"""The sampled loop: sign convention, stability, margins via the w-plane (checked by gain/delay perturbation),
step metrics on the samples, convergence to the continuous metrics, and float32 coefficient sensitivity."""

import math
import warnings

import control
import numpy as np
import pytest

from maglab.discrete import DifferenceEquation, DifferenceEquationRunner, SamplingRuleWarning, Section, discretize
from maglab.discrete.loop import analyze_discrete_loop, closed_loop_statespace
from maglab.discrete.sensitivity import coefficient_sensitivity
from maglab.errors import DiscretizationError
from maglab.lti import frequency_metrics, step_metrics
from maglab.lti.zpk import as_zpk, closed_loop

s = control.tf("s")
C488 = -6100 * (1 + s / 3) / (1 + s / 0.019) * (1 + s / 70) / (1 + s / 100) * (1 / (1 + s / 3000)) ** 3 \
    * (1 + s / 31.34) * (1 + s / 181.13)
P361 = -7817.5 / ((s - 30.5122) * (s + 31.3407) * (s + 184.378))


def quiet(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingRuleWarning)
        return discretize(*args, **kwargs)


def scaled(deq, factor):
    return DifferenceEquation(deq.period_s, deq.gain * factor, deq.sections)


def max_pole(deq, delay=0):
    A, _, _, _ = closed_loop_statespace(deq, P361, delay)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


@pytest.fixture(scope="module")
def tustin_1ms():
    deq = quiet(C488, 0.001, "tustin")
    return deq, analyze_discrete_loop(deq, P361)


def test_the_thesis_sign_is_the_stabilizing_one():
    """With J = C P and unity negative feedback the printed +6100 is unstable and -6100 stable."""
    assert frequency_metrics(as_zpk(C488) * as_zpk(P361)).closed_loop_stable
    assert not frequency_metrics(as_zpk(-C488) * as_zpk(P361)).closed_loop_stable


def test_fast_sampling_converges_to_the_continuous_metrics(tustin_1ms):
    J = as_zpk(C488) * as_zpk(P361)
    fc = frequency_metrics(J)
    sc = step_metrics(closed_loop(J)[0])
    # thesis Table 4.4, column J21: PM 60.3 deg, GM -4.78 dB, Ms 3.26 dB, ts 461 ms, overshoot 96 %
    assert fc.phase_margin_deg == pytest.approx(60.3, abs=0.6)
    assert fc.gain_margin_db == pytest.approx(-4.78, abs=0.05)
    _, a = tustin_1ms
    assert a.stable and a.frequency.closed_loop_stable
    assert a.frequency.phase_margin_deg == pytest.approx(fc.phase_margin_deg, abs=2.0)
    assert a.frequency.w_c_rad_s == pytest.approx(fc.w_c_rad_s, rel=0.01)
    assert a.frequency.Ms_db == pytest.approx(fc.Ms_db, abs=0.1)
    assert a.step.settling_time_s == pytest.approx(sc.settling_time_s, rel=0.01)
    assert a.step.overshoot_pct == pytest.approx(sc.overshoot_pct, abs=1.5)
    assert a.step.final_value == pytest.approx(sc.final_value, rel=1e-6)


def test_gain_margins_are_where_the_loop_becomes_marginal(tustin_1ms):
    deq, a = tustin_1ms
    finite = [m for m in a.frequency.gain_margins if 0 < m.w_rad_s < math.pi / deq.period_s]
    assert len(finite) >= 2
    for margin in finite:
        factor = 10 ** (margin.db / 20)
        assert max_pole(scaled(deq, factor)) == pytest.approx(1.0, abs=1e-6)


def test_phase_margin_is_consumed_by_one_sample_of_delay(tustin_1ms):
    deq, a = tustin_1ms
    delayed = analyze_discrete_loop(deq, P361, delay_samples=1)
    pm, wc = a.frequency.phase_margin_deg, a.frequency.w_c_rad_s
    assert delayed.frequency.w_c_rad_s == pytest.approx(wc, rel=1e-9)
    assert delayed.frequency.phase_margin_deg == pytest.approx(pm - math.degrees(wc * deq.period_s), abs=1e-6)
    assert a.frequency.delay_margin_s == pytest.approx(math.radians(pm) / wc, rel=1e-9)


def test_step_metrics_from_the_runner_and_the_sampled_plant(tustin_1ms):
    """Close the loop by hand: runner + exact ZOH plant state update; compare the sampled step metrics."""
    import scipy.linalg

    from maglab.lti.zpk import to_ss_arrays

    deq, a = tustin_1ms
    A, B, C, D = to_ss_arrays(as_zpk(P361))
    n = A.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = A * deq.period_s, B * deq.period_s
    phi = scipy.linalg.expm(block)
    Ad, Bd = phi[:n, :n], phi[:n, n:]
    runner = DifferenceEquationRunner(deq)
    x = np.zeros((n, 1))
    y = []
    for _ in range(1500):
        yk = float((C @ x)[0, 0])
        y.append(yk)
        u = runner.step(1.0 - yk)
        x = Ad @ x + Bd * u
    y = np.array(y)
    assert np.max(y) == pytest.approx(a.step.peak_value, rel=1e-6)
    assert y[-1] == pytest.approx(a.step.final_value, rel=1e-3)


def test_slow_sampling_is_reported_unstable():
    a = analyze_discrete_loop(quiet(C488, 0.01, "tustin"), P361)
    assert not a.stable and a.max_pole_magnitude > 1.0
    assert not a.frequency.closed_loop_stable  # the w-plane Nyquist count agrees with the eigenvalues
    assert a.step.stable is False and "unstable" in a.step.note


@pytest.mark.parametrize("T, method", [(0.0066, "tustin"), (0.0066, "matched"), (0.001, "zoh-sections"),
                                       (0.001, "zoh"), (0.0002, "zoh")])
def test_w_plane_stability_agrees_with_the_eigenvalues(T, method):
    a = analyze_discrete_loop(quiet(C488, T, method), P361)
    assert a.frequency.closed_loop_stable == a.stable == (a.max_pole_magnitude < 1)
    # Nyquist around the unit circle: Z = P - N counts the closed-loop poles outside it
    outside = int(np.sum(np.abs(np.array(a.closed_loop_poles_z)) > 1))
    assert a.nyquist.closed_loop_rhp_poles == outside
    assert a.nyquist.open_loop_rhp_poles == 1  # the plant's unstable pole, e^{30.5 T} > 1


def test_bad_loop_inputs():
    deq = quiet(C488, 0.001, "tustin")
    with pytest.raises(DiscretizationError, match="delay_samples"):
        analyze_discrete_loop(deq, P361, delay_samples=-1)
    with pytest.raises(DiscretizationError, match="plant"):
        analyze_discrete_loop(deq, control.c2d(P361, 0.001))
    with pytest.raises(DiscretizationError, match="DifferenceEquation"):
        analyze_discrete_loop(C488, P361)


def test_float32_shift_of_the_lag_pole():
    """The lag pole p1 = 0.019 rad/s at T = 10 ms sits at z = 0.99981: float32 moves it by |fl32(a1) - a1|."""
    T = 0.01
    deq = quiet(C488, T, "zoh-sections")
    report = coefficient_sensitivity(deq)
    lag = report.poles[-1]
    a1 = deq.sections[-1].a[1]
    assert lag.z.real == pytest.approx(math.exp(-0.019 * T), rel=1e-15)
    assert lag.shift_z == pytest.approx(abs(float(np.float32(a1)) - a1), rel=1e-9)
    assert lag.relative_shift_s == pytest.approx(lag.shift_z / (T * 0.019 * lag.z.real), rel=1e-3)
    assert 1e-6 < lag.relative_shift_s < 1e-3 and report.worst_relative_shift_s == lag.relative_shift_s
    # faster sampling pushes the pole towards z = 1 and the relative shift up
    fast = coefficient_sensitivity(quiet(C488, 0.001, "zoh-sections"))
    assert fast.poles[-1].relative_shift_s > lag.relative_shift_s
    # one expanded polynomial (direct form) is far worse than sections
    tustin = coefficient_sensitivity(quiet(C488, T, "tustin"))
    assert tustin.direct_form_worst_relative_shift_s > 1000 * tustin.worst_relative_shift_s


def test_sensitivity_of_a_section_without_rounding_error():
    deq = DifferenceEquation(0.01, 1.0, (Section((0.5, 0.0, 0.0), (1.0, -0.5, 0.0)),))
    report = coefficient_sensitivity(deq)
    assert report.worst_relative_shift_s == 0.0 and report.dc_gain_relative_change == 0.0


def test_bandwidth_reading_of_the_sampling_rule():
    from maglab.discrete import check_sampling_rule_bandwidth

    w_bt = frequency_metrics(as_zpk(C488) * as_zpk(P361)).w_BT_rad_s
    check = check_sampling_rule_bandwidth(C488, P361, 0.01)
    assert check.omega_max_rad_s == pytest.approx(w_bt)
    assert check.max_period_s == pytest.approx(2 * math.pi / (5 * w_bt))
    # met at 10 ms, and yet the Tustin loop is (barely) unstable there: the rule is not sufficient
    assert check.ok and not analyze_discrete_loop(quiet(C488, 0.01, "tustin"), P361).stable


def test_discretize_and_analyze_takes_a_design():
    from maglab.design.thesis import thesis_controller_design
    from maglab.discrete import discretize_and_analyze

    design = thesis_controller_design("4.88", analyze=False)
    study = discretize_and_analyze(design, 0.001)
    assert study.loop is not None and study.loop.stable and study.sampling_bandwidth.ok
    assert study.loop.frequency.phase_margin_deg == pytest.approx(59.3, abs=0.5)
    assert study.to_dict()["difference_equation"] == study.difference_equation.to_dict()
    with pytest.raises(DiscretizationError, match=r"unstable at T = 0.01 s .*\|z\| = 1.00296"):
        discretize_and_analyze(design, 0.01, require_stable=True)
    alone = discretize_and_analyze(C488, 0.01)
    assert alone.loop is None and alone.sampling_bandwidth is None and not alone.sampling.ok


def test_prefilter_shapes_the_sampled_step_like_the_continuous_one():
    """With a prefilter F on the reference, the sampled step follows F T: at a fast sampling period its metrics
    approach the continuous ones of the prefiltered loop (a fixed low-pass, whose tail is not at the band edge)."""
    from maglab.design import thesis, thesis_bmethod
    from maglab.lti import Loop

    design = thesis_bmethod(leads=(thesis.J21,))
    lowpass = control.tf([1.0], [0.1, 1.0])
    continuous = step_metrics(Loop(plant=design.plant, controller=design.controller,
                                   prefilter=lowpass).reference_to_output_zpk())
    period = 0.0002
    deq = discretize(design.controller, period)
    with_f = analyze_discrete_loop(deq, design.plant, prefilter=discretize(lowpass, period))
    without = analyze_discrete_loop(deq, design.plant)
    assert with_f.step.overshoot_pct == pytest.approx(continuous.overshoot_pct, abs=0.5)
    assert with_f.step.settling_time_s == pytest.approx(continuous.settling_time_s, rel=0.02)
    assert without.step.overshoot_pct > 90.0 > with_f.step.overshoot_pct + 20.0   # the loop alone overshoots
    assert with_f.frequency.phase_margin_deg == without.frequency.phase_margin_deg


def test_sample_plant_is_remembered_read_only():
    from maglab.discrete.loop import sample_plant
    from maglab.lti import as_system
    plant = as_system("zpk([], [30.51, -31.34, -184.38], -7817.5)", "plant").to_tf()
    first = sample_plant(plant, 0.01)
    assert sample_plant(plant, 0.01) is first and sample_plant(plant, 0.01, 1) is not first
    with pytest.raises(ValueError):
        first.statespace[0][0, 0] = 0.0
