"""Margins, peaks and norms against closed forms, dense references, a Hamiltonian test, and an independent
state-space computation on a 12th-order loop with gains near 1e5."""

import math

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from maglab.errors import AnalysisError
from maglab.lti import (Loop, analyze, frequency_metrics, h2_energy, h2_norm, hinf_norm, parse_zpk, step_metrics,
                        zpk)


def test_third_order_margins_closed_form():
    """J = 2/(s+1)^3: phase crossover at sqrt(3) with |J| = 1/4; |J| = 1 at w = sqrt(2^(2/3) - 1)."""
    f = frequency_metrics(control.tf([2.0], [1, 3, 3, 1]))
    assert len(f.gain_margins) == 1
    gm = f.gain_margins[0]
    assert gm.kind == "upper" and math.isclose(gm.db, 20 * math.log10(4), rel_tol=1e-10)
    assert math.isclose(gm.w_rad_s, math.sqrt(3), rel_tol=1e-10)
    wc = math.sqrt(2 ** (2 / 3) - 1)
    assert math.isclose(f.w_c_rad_s, wc, rel_tol=1e-10)
    pm = 180 - 3 * math.degrees(math.atan(wc))
    assert math.isclose(f.phase_margin_deg, pm, rel_tol=1e-10)
    assert math.isclose(f.delay_margin_s, math.radians(pm) / wc, rel_tol=1e-10)
    assert f.closed_loop_stable


def test_integrator_loop_closed_forms():
    """J = 1/(s(s+1)): T = 1/(s^2+s+1) (zeta = 0.5), |S| = 1 at 1/sqrt(2); no gain margin."""
    f = frequency_metrics(parse_zpk("1/(s*(s+1))"))
    assert f.gain_margins == () and f.gain_margin_db is None
    wc = math.sqrt((math.sqrt(5) - 1) / 2)
    assert math.isclose(f.w_c_rad_s, wc, rel_tol=1e-10)
    assert math.isclose(f.phase_margin_deg, 90 - math.degrees(math.atan(wc)), rel_tol=1e-10)
    assert math.isclose(f.Mt, 1 / (2 * 0.5 * math.sqrt(1 - 0.25)), rel_tol=1e-9)
    assert math.isclose(f.Mt_w_rad_s, math.sqrt(0.5), rel_tol=1e-6)
    assert math.isclose(f.w_B_rad_s, 1 / math.sqrt(2), rel_tol=1e-10)
    w = np.logspace(-3, 3, 200001)
    S = np.abs(1 / (1 + 1 / (1j * w * (1j * w + 1))))
    assert math.isclose(f.Ms, S.max(), rel_tol=1e-6)
    # Table 1.1 points: |T| = 1 at w_A = 1 where Re J = -1/2; |T| = 1/2 at w^2 = (1 + sqrt 13)/2;
    # at w_LS, |S| = |J| and so |T| = |S|^2.
    points = f.table_1_1_rad_s
    J = parse_zpk("1/(s*(s+1))")
    assert points["w_A"] == pytest.approx((1.0,), rel=1e-12)
    assert J.freqresp(np.array(points["w_A"]))[0].real == pytest.approx(-0.5, rel=1e-12)
    assert points["w_C_plus"] == pytest.approx((math.sqrt((1 + math.sqrt(13)) / 2),), rel=1e-12)
    j = J.freqresp(np.array(points["w_LS"]))[0]
    assert abs(j / (1 + j)) == pytest.approx(abs(1 / (1 + j)) ** 2, rel=1e-10)
    assert points["w_B"] == pytest.approx((f.w_B_rad_s,)) and points["w_C"] == pytest.approx((f.w_c_rad_s,))


def test_conditionally_stable_loop_reports_every_margin():
    """J = K (s+1)^2/s^3 is stable only for K above a threshold: a lower gain margin at the phase crossover."""
    J = parse_zpk("10*(s+1)^2/s^3")
    f = frequency_metrics(J)
    assert f.closed_loop_stable
    # Phase -180 where 2 atan(w) = 90 deg, i.e. w = 1, |J(j1)| = 10*2/1 = 20.
    assert len(f.gain_margins) == 1 and f.gain_margins[0].kind == "lower"
    assert math.isclose(f.gain_margins[0].w_rad_s, 1.0, rel_tol=1e-10)
    assert math.isclose(f.gain_margins[0].db, -20 * math.log10(20), rel_tol=1e-10)


def test_unstable_closed_loop_has_zero_delay_margin():
    f = frequency_metrics(control.tf([20.0], [1, 3, 3, 1]))
    assert not f.closed_loop_stable and f.delay_margin_s == 0.0
    assert f.gain_margin_db < 0 and f.gain_margins[0].kind == "lower"


def _random_stable(rng, order):
    poles = []
    while len(poles) < order:
        w = 10 ** rng.uniform(-1, 3)
        if rng.random() < 0.5 and len(poles) < order - 1:
            zeta = 10 ** rng.uniform(-2, -0.2)
            p = complex(-zeta * w, w * math.sqrt(1 - zeta**2))
            poles += [p, p.conjugate()]
        else:
            poles.append(-w)
    zeros = list(-10 ** rng.uniform(-1, 3, size=rng.integers(0, order)))
    return zpk(zeros, poles, 10 ** rng.uniform(-2, 5))


@pytest.mark.parametrize("seed", range(8))
def test_hinf_against_dense_reference(seed):
    """Peak gain vs a dense 1e6-point log grid (plus the pole frequencies) to 1e-4, and never below it."""
    rng = np.random.default_rng(seed)
    G = _random_stable(rng, int(rng.integers(2, 9)))
    peak, w_peak = hinf_norm(G)
    w = np.concatenate([np.logspace(-4, 6, 1_000_000), np.abs(G.poles.imag)])
    reference = np.max(np.abs(G.freqresp(w[w > 0])))
    assert peak >= reference * (1 - 1e-12)
    assert abs(peak - reference) <= 1e-4 * reference
    assert math.isclose(abs(G.freqresp(np.array([w_peak]))[0]), peak, rel_tol=1e-12)


def _hamiltonian_has_axis_eigenvalue(A, B, C, gamma):
    H = np.block([[A, B @ B.T / gamma**2], [-C.T @ C, -A.T]])
    eig = np.linalg.eigvals(H)
    return bool(np.any(np.abs(eig.real) < 1e-8 * np.maximum(np.abs(eig), 1)))


@pytest.mark.parametrize("seed", range(4))
def test_hinf_brackets_the_hamiltonian_test(seed):
    """Independent check: gamma slightly above the peak has no imaginary Hamiltonian eigenvalue, below has."""
    rng = np.random.default_rng(100 + seed)
    G = _random_stable(rng, 4)
    G = zpk(G.zeros[:2], G.poles, G.gain)  # strictly proper
    peak, _ = hinf_norm(G)
    ss = control.ss(G.to_tf())
    A, B, C = (np.asarray(m) for m in (ss.A, ss.B, ss.C))
    assert not _hamiltonian_has_axis_eigenvalue(A, B, C, peak * (1 + 1e-6))
    assert _hamiltonian_has_axis_eigenvalue(A, B, C, peak * (1 - 1e-6))


def test_hinf_special_cases():
    assert hinf_norm(parse_zpk("1/s"))[0] == math.inf
    assert hinf_norm(parse_zpk("s+1"))[0] == math.inf
    assert hinf_norm(parse_zpk("(s+10)/(s+1)")) == pytest.approx((10.0, 0.0))
    assert hinf_norm(parse_zpk("(10*s+1)/(s+1)")) == (10.0, math.inf)
    # An unstable system: the peak of |G(jw)| (L-infinity), as MATLAB's norm(G, inf) reports.
    assert hinf_norm(parse_zpk("1/(s-2)"))[0] == pytest.approx(0.5)


def test_h2_norm_and_energy():
    # ||1/(s+a)||_2^2 = 1/(2a); energy (eq. 1.33) = int |G|^2 dw = pi/a.
    assert math.isclose(h2_norm(parse_zpk("1/(s+3)")), math.sqrt(1 / 6), rel_tol=1e-12)
    assert math.isclose(h2_energy(parse_zpk("1/(s+3)")), math.pi / 3, rel_tol=1e-12)
    # An unstable part contributes its mirror image: ||1/(s-3) + 2/(s+1)||_2 from the frequency integral.
    G = parse_zpk("1/(s-3) + 2/(s+1)")
    w = np.linspace(-2e4, 2e4, 4_000_001)
    integral = np.trapezoid(np.abs(G(1j * w)) ** 2, w) + 2 * 9 / 2e4  # |G|^2 ~ 9/w^2 beyond the grid
    assert math.isclose(h2_energy(G), integral, rel_tol=1e-5)
    assert h2_norm(parse_zpk("(s+1)/(s+2)")) == math.inf
    assert h2_norm(parse_zpk("1/(s^2+4)")) == math.inf


def _twelfth_order_loop(filter_rad_s=1e6):
    """J = 1e5 (s+0.5)/(s (s+1)) * prod_{k=1..5} (s+a_k)/(s+3 a_k) / (s/w_f+1)^5: 12th order, |J| ~ 1e5/w."""
    a = [2.0, 8.0, 40.0, 150.0, 600.0]
    zeros = [-0.5] + [-x for x in a]
    poles = [0.0, -1.0] + [-3.0 * x for x in a] + [-filter_rad_s] * 5
    gain = 1e5 * filter_rad_s**5
    return zpk(zeros, poles, gain), zeros, poles, gain


def _independent_state_space(zeros, poles, gain):
    """python-control state space of each first-order factor, chained by control.series."""
    factors = [control.ss(control.tf([1.0, -z], [1.0, -p])) for z, p in zip(zeros, poles[:len(zeros)])]
    factors += [control.ss(control.tf([1.0], [1.0, -p])) for p in poles[len(zeros):]]
    sys = control.ss(control.tf([gain], [1.0]))
    for f in factors:
        sys = control.series(sys, f)
    return sys


@pytest.mark.parametrize("filter_rad_s", [1e6, 3e4])
def test_twelfth_order_high_gain_internal_vs_independent_state_space(filter_rad_s):
    J, zeros, poles, gain = _twelfth_order_loop(filter_rad_s)
    assert len(J.poles) == 12
    sys = _independent_state_space(zeros, poles, gain)
    closed = control.feedback(sys, 1)
    result = analyze(Loop(loop=J))
    ours = np.array(result.closed_loop_poles)
    assert len(ours) == 12 and len(np.unique(np.round(ours, 6))) == 12
    # Each of our 12 poles is a root of 1 + G(s) with G evaluated by the independent realization.
    for p in ours:
        g = complex(sys(p))
        assert abs(1 + g) <= 1e-7 * max(1.0, abs(g)), (p, abs(1 + g))
    # The well-conditioned (fast) eigenvalues of the independent closed loop are ours too.
    ref_poles = np.linalg.eigvals(np.asarray(closed.A))
    for p in ref_poles[np.abs(ref_poles) > 1e3]:
        assert np.min(np.abs(ours - p)) <= 1e-6 * abs(p)
    # Frequency response, margins and Ms from the independent realization on a dense grid.
    w = np.logspace(-2, 8, 50001)
    resp = np.asarray(sys.frequency_response(w).complex).ravel()
    assert np.max(np.abs(np.abs(resp) / np.abs(J.freqresp(w)) - 1)) < 1e-6
    mag = np.abs(resp)
    k = np.nonzero(np.diff(np.sign(mag - 1)))[0]
    assert len(k) == len(result.margins.phase_margins)
    for i, pm in zip(k, result.margins.phase_margins):
        assert w[i] <= pm.w_rad_s <= w[i + 1]
        g = complex(sys(1j * pm.w_rad_s))  # the independent realization at our crossover
        assert abs(abs(g) - 1) < 1e-9
        assert abs((np.degrees(np.angle(g)) + 180) % 360 - pm.deg % 360) < 1e-6
    Ms_ref = np.max(1 / np.abs(1 + resp))
    assert abs(result.margins.Ms - Ms_ref) <= 1e-4 * Ms_ref
    # Stability: our RHP count equals P - N with N wound from the independent response (P = 0 here).
    phase = np.unwrap(np.angle(1 + resp))
    winding = 2 * (phase[-1] - phase[0]) / (2 * np.pi) - 0.5  # integrator indent: -1/4 turn per half
    assert round(winding) == -result.nyquist.closed_loop_rhp_poles
    assert result.closed_loop_stable == (filter_rad_s == 1e6)
    if result.closed_loop_stable:  # step settling time vs an independent exact-discretization simulation
        dt = 1e-7
        t = np.arange(0, 1.5 * result.step.settling_time_s, dt)
        lti = scipy.signal.StateSpace(*(np.asarray(m) for m in (closed.A, closed.B, closed.C, closed.D)))
        _, y = scipy.signal.step(lti, T=t)
        yf = result.step.final_value
        last = np.nonzero(np.abs(y - yf) > 0.02 * abs(yf))[0][-1]
        assert abs(t[last] - result.step.settling_time_s) <= 2 * dt


@pytest.mark.parametrize("gain", [1e3, 1e6, 1e9])
def test_closed_loop_poles_next_to_zeros_are_roots(gain):
    """High gain drives closed-loop poles onto the loop's zeros; each refined pole is a root of 1 + J."""
    J = parse_zpk(f"{gain}*(s+0.5)*(s+2)*(s+8)/(s*(s+1)*(s+5)*(s+20)*(s/3e3+1)^2)")
    poles = np.array(analyze(Loop(loop=J)).closed_loop_poles)
    assert len(poles) == 6
    j = J(poles)
    dj = j * (np.sum(1 / (poles[:, None] - J.zeros), axis=1) - np.sum(1 / (poles[:, None] - J.poles), axis=1))
    assert np.max(np.abs(1 + j) / np.abs(dj) / np.abs(poles)) < 1e-13  # Newton distance to the exact root
    for z in (-0.5, -2.0, -8.0):
        assert np.min(np.abs(poles - z)) < 100 / gain * abs(z) + 1e-12


def test_polynomial_form_of_the_same_loop_is_what_loses_precision():
    """Evidence for the internal form: expanding the 12th-order loop's polynomials moves its roots."""
    J, *_ = _twelfth_order_loop(3e4)
    tf = J.to_tf()
    roots = np.roots(np.asarray(tf.den[0][0]))
    worst = max(np.min(np.abs(roots - p)) / max(abs(p), 1) for p in J.poles)
    assert worst > 1e-6  # the repeated pole at -3e4 splits in polynomial form


def test_improper_or_zero_loop_is_an_error():
    with pytest.raises(AnalysisError, match="proper"):
        frequency_metrics(parse_zpk("s^2/(s+1)"))
    with pytest.raises(AnalysisError, match="identically 0"):
        frequency_metrics(control.tf([0.0], [1.0, 1.0]))


def test_step_of_the_twelfth_order_loop_via_python_control_input():
    """Giving the closed loop as a python-control StateSpace yields the same metrics as the internal form."""
    J, *_ = _twelfth_order_loop()
    loop = Loop(loop=J)
    internal = step_metrics(loop.T_zpk)
    via_ss = step_metrics(loop.T_zpk.to_ss())
    assert math.isclose(internal.settling_time_s, via_ss.settling_time_s, rel_tol=1e-6)
    assert math.isclose(internal.overshoot_pct, via_ss.overshoot_pct, rel_tol=1e-6, abs_tol=1e-9)


def test_one_point_evaluation_is_the_vectorised_one():
    """The root and peak finders evaluate J point by point in Python (Zpk._at): the same values as on a grid."""
    from maglab.lti.zpk import zpk
    J = zpk([-3.0, -40.0 + 25.0j, -40.0 - 25.0j], [30.51, -31.34, -184.38, -490.0, -490.0, -490.0], -7817.5 * 8e7)
    w = np.logspace(-1, 5, 61)
    grid = J.freqresp(w)
    points = np.array([J.freqresp(np.array([x]))[0] for x in w])
    assert np.all(np.abs(points / grid - 1) < 1e-13)
    assert np.isinf(abs(zpk([], [0.0], 1.0)(np.array([0.0]))[0]))   # at a pole: the array path's infinity
