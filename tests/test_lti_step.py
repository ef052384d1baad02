"""Step metrics against closed forms (property tests), slow tails, repeated poles, unstable loops, bad input."""

import math

import control
import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

from maglab.errors import AnalysisError
from maglab.lti import parse_zpk, step_metrics, zpk

bands = st.sampled_from([0.01, 0.02, 0.05])
log_w = st.floats(min_value=-2.0, max_value=3.0)


@settings(max_examples=40, deadline=None)
@given(tau_exp=log_w, gain=st.floats(min_value=-50, max_value=50).filter(lambda g: abs(g) > 1e-3), band=bands)
def test_first_order_closed_forms(tau_exp, gain, band):
    tau = 10.0**tau_exp
    m = step_metrics(control.tf([gain], [tau, 1.0]), band)
    assert m.stable and m.settling_band == band
    assert math.isclose(m.final_value, gain, rel_tol=1e-12)
    assert math.isclose(m.settling_time_s, tau * math.log(1 / band), rel_tol=1e-9)
    assert math.isclose(m.rise_time_s, tau * math.log(9.0), rel_tol=1e-9)
    assert m.overshoot_pct == 0.0 and m.peak_time_s is None
    assert math.isclose(m.steady_state_error, 1.0 - gain, rel_tol=1e-12, abs_tol=1e-12)


def _second_order_response(zeta, wn):
    wd = wn * math.sqrt(1 - zeta**2)

    def y(t):
        return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    return y


def _last_exit(y, band, t_end):
    """Independent settling time: last exit from the band on a fine grid of the analytic y, then Brent."""
    t = np.linspace(0.0, t_end, 400001)
    out = np.nonzero(np.abs(y(t) - 1) > band)[0][-1]
    return scipy.optimize.brentq(lambda x: abs(y(x) - 1) - band, t[out], t[out + 1], xtol=1e-15)


@settings(max_examples=40, deadline=None)
@given(zeta=st.floats(min_value=0.05, max_value=0.95), wn_exp=log_w, band=bands)
def test_second_order_closed_forms(zeta, wn_exp, band):
    wn = 10.0**wn_exp
    m = step_metrics(control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2]), band)
    overshoot = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert math.isclose(m.overshoot_pct, overshoot, rel_tol=1e-7)
    assert math.isclose(m.peak_time_s, math.pi / (wn * math.sqrt(1 - zeta**2)), rel_tol=1e-6)
    assert math.isclose(m.final_value, 1.0, rel_tol=1e-12)
    y = _second_order_response(zeta, wn)
    t_end = (math.log(1 / band) + 5) / (zeta * wn)
    assert math.isclose(m.settling_time_s, _last_exit(y, band, t_end), rel_tol=1e-8)
    t10 = scipy.optimize.brentq(lambda x: y(x) - 0.1, 0, m.peak_time_s)
    t90 = scipy.optimize.brentq(lambda x: y(x) - 0.9, 0, m.peak_time_s)
    assert math.isclose(m.rise_time_s, t90 - t10, rel_tol=1e-8)


@settings(max_examples=20, deadline=None)
@given(wn_exp=log_w, band=bands)
def test_critically_damped_repeated_pole(wn_exp, band):
    """y = 1 - e^{-wt}(1 + wt): a defective (Jordan) closed loop, handled without an eigenbasis."""
    w = 10.0**wn_exp
    m = step_metrics(zpk([], [-w, -w], w * w), band)
    x = scipy.optimize.brentq(lambda u: math.exp(-u) * (1 + u) - band, 1e-9, 100)
    assert math.isclose(m.settling_time_s, x / w, rel_tol=1e-7)
    assert m.overshoot_pct == 0.0


def test_slow_tail_is_not_cut():
    """A slow pole with a 4.8 % residue sets the settling time (~87 s) behind a 10 ms fast pole."""
    T = zpk([-0.0105], [-0.01, -100.0], 100.0 / 1.05)
    m = step_metrics(T)
    residue = 100 / 99.99 * 0.0005 / 1.05 / 0.01
    expected = math.log(residue / 0.02) / 0.01
    assert math.isclose(m.settling_time_s, expected, rel_tol=1e-6)
    assert m.horizon_s > m.settling_time_s


def test_non_minimum_phase_undershoot():
    """T = (1 - s)/(s + 1)^2: y = 1 - e^{-t}(1 + 2t), minimum -0.2131 at t = 0.5."""
    m = step_metrics(parse_zpk("(1-s)/(s+1)^2"))
    assert math.isclose(m.undershoot_pct, 100 * (2 * math.exp(-0.5) - 1), rel_tol=1e-8)
    x = scipy.optimize.brentq(lambda t: abs(math.exp(-t) * (1 + 2 * t)) - 0.02, 1.0, 50.0)
    assert math.isclose(m.settling_time_s, x, rel_tol=1e-7)


def test_negative_final_value():
    m = step_metrics(control.tf([-2.0], [1.0, 1.0]))
    assert m.final_value == pytest.approx(-2.0) and m.steady_state_error == pytest.approx(3.0)
    assert math.isclose(m.settling_time_s, math.log(50.0), rel_tol=1e-9)
    assert m.overshoot_pct == 0.0 and m.undershoot_pct == 0.0


@pytest.mark.parametrize("text,what", [("1/(s-1)", "unstable"), ("1/s", "imaginary axis"),
                                       ("1/(s^2+1)", "imaginary axis"), ("(s+1)/((s-2)*(s+3))", "unstable")])
def test_unstable_or_non_converging_reports_no_numbers(text, what):
    m = step_metrics(parse_zpk(text))
    assert m.stable is False and what in m.note
    numbers = [m.final_value, m.overshoot_pct, m.settling_time_s, m.rise_time_s, m.peak_time_s]
    assert all(v is None for v in numbers)
    assert m.to_dict()["settling_time_s"] is None


def test_biproper_and_static():
    m = step_metrics(parse_zpk("(s+2)/(s+1)"))  # y = 2 - e^{-t}: starts at 1, rises to 2
    assert math.isclose(m.final_value, 2.0, rel_tol=1e-12)
    assert m.rise_time_s == pytest.approx(math.log(10 / 2), rel=1e-9)  # from y(0+) >= 10 % to 90 % (t = ln 5)
    assert m.settling_time_s == pytest.approx(math.log(1 / 0.04), rel=1e-9)
    s = step_metrics(control.tf([3.0], [1.0]))
    assert s.final_value == 3.0 and s.settling_time_s == 0.0


@pytest.mark.parametrize("band", [0, 1, -0.1, float("nan"), "0.02", True])
def test_bad_band(band):
    with pytest.raises(AnalysisError, match="band"):
        step_metrics(control.tf([1], [1, 1]), band)


def test_improper_and_bad_coefficients():
    with pytest.raises(AnalysisError, match="improper"):
        step_metrics(parse_zpk("s^2/(s+1)"))
    with pytest.raises(AnalysisError, match="finite"):
        step_metrics(control.tf([np.nan], [1, 1]))
    with pytest.raises(AnalysisError, match="finite"):
        step_metrics(control.tf([1], [1, np.inf]))
    with pytest.raises(AnalysisError, match="continuous"):
        step_metrics(control.tf([1], [1, 0.5], 0.01))
    with pytest.raises(AnalysisError, match="transfer function"):
        step_metrics("1/(s+1)")


@pytest.mark.parametrize("zeta", [0.002, 0.01])
def test_lightly_damped_settling(zeta):
    """Hundreds of periods before settling: every period is still resolved (no missed excursion)."""
    wn = 50.0
    m = step_metrics(control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2]))
    y = _second_order_response(zeta, wn)
    assert math.isclose(m.settling_time_s, _last_exit(y, 0.02, (math.log(50) + 5) / (zeta * wn)), rel_tol=1e-8)


def test_double_closed_loop_pole_keeps_the_pole_count():
    """J = 2/(s (s^2 + 4 s + 5)) closes to 2/((s+1)^2 (s+2)): the double pole must not become three poles."""
    from maglab.lti import Loop, parse_zpk

    T = Loop(loop=parse_zpk("2/(s*(s^2+4*s+5))"), plant=1).reference_to_output_zpk()
    assert len(T.poles) == 3
    np.testing.assert_allclose(np.sort(T.poles.real), [-2.0, -1.0, -1.0], atol=1e-6)
    t = np.linspace(0.0, 12.0, 1_200_001)
    y = 1.0 - np.exp(-2 * t) - 2 * t * np.exp(-t)   # the closed-form step response of 2/((s+1)^2 (s+2))
    last_out = t[np.flatnonzero(np.abs(y - 1.0) > 0.02)[-1]]
    assert step_metrics(T).settling_time_s == pytest.approx(last_out, abs=2e-5)
