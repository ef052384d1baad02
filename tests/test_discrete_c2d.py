"""discretize(): methods against python-control/scipy, the thesis' per-section ZOH formulas, pairing, errors."""

import math
import warnings

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import example, given, settings
from hypothesis import strategies as st

from maglab.discrete import (DifferenceEquationRunner, SamplingRuleWarning, check_sampling_rule, continuous_zpk,
                             discretize)
from maglab.errors import DiscretizationError
from maglab.lti.zpk import Zpk, as_zpk, to_ss_arrays

s = control.tf("s")
# Thesis eq. 4.88 with maglab's sign (unity negative feedback on J = C P, see docs/discretization.md).
C488 = -6100 * (1 + s / 3) / (1 + s / 0.019) * (1 + s / 70) / (1 + s / 100) * (1 / (1 + s / 3000)) ** 3 \
    * (1 + s / 31.34) * (1 + s / 181.13)
MODERATE = -20 * (s + 3) * (s + 50) / ((s + 0.5) * (s**2 + 40 * s + 900))


def quiet_discretize(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingRuleWarning)
        return discretize(*args, **kwargs)


def unit_circle(T, count=60):
    return np.exp(1j * np.linspace(0.01, math.pi * 0.99, count))


def exact_zoh_statespace(controller, T):
    """The ZOH equivalent from maglab.lti's well-conditioned realization and the matrix exponential."""
    A, B, C, D = to_ss_arrays(as_zpk(controller))
    n = A.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = A * T, B * T
    phi = scipy.linalg.expm(block)
    return phi[:n, :n], phi[:n, n:], C, D


def ss_response(ss, z):
    A, B, C, D = ss
    n = A.shape[0]
    return np.array([(C @ np.linalg.solve(q * np.eye(n) - A, B) + D)[0, 0] for q in z])


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")  # python-control's polynomial route
@pytest.mark.parametrize("T", [0.01, 0.001])
@pytest.mark.parametrize("method", ["tustin", "matched"])
def test_tustin_and_matched_match_python_control(T, method):
    deq = quiet_discretize(C488, T, method)
    ref = control.c2d(C488, T, method)
    z = unit_circle(T)
    assert np.max(np.abs(deq.response(z) / ref(z) - 1)) < 1e-8


def test_tustin_prewarp_matches_python_control():
    w = 48.6
    deq = quiet_discretize(MODERATE, 0.01, "tustin", prewarp_rad_s=w)
    ref = control.c2d(MODERATE, 0.01, "tustin", prewarp_frequency=w)
    z = unit_circle(0.01)
    assert np.max(np.abs(deq.response(z) / ref(z) - 1)) < 1e-10
    # at the prewarping frequency the discrete and continuous responses agree exactly
    assert abs(deq.frequency_response([w])[0] / MODERATE(1j * w) - 1) < 1e-12


@pytest.mark.parametrize("T", [0.01, 0.0066, 0.001, 0.0001])
def test_zoh_matches_the_exact_sampled_system(T):
    deq = quiet_discretize(C488, T, "zoh")
    z = unit_circle(T)
    ref = ss_response(exact_zoh_statespace(C488, T), z)  # an independent realization: agreement ~1e-9
    assert np.max(np.abs(deq.response(z) / ref - 1)) < 1e-8
    if T >= 0.001:  # python-control's polynomial route agrees where it is accurate
        assert np.max(np.abs(deq.response(z) / control.c2d(C488, T, "zoh")(z) - 1)) < 1e-8


def test_zoh_step_samples_equal_the_continuous_step_response():
    T = 0.005
    deq = discretize(MODERATE, T, "zoh")
    y = DifferenceEquationRunner(deq).run(np.ones(200))
    t = np.arange(200) * T
    _, y_cont = control.step_response(MODERATE, T=t)
    assert np.max(np.abs(y - y_cont)) < 1e-10 * np.max(np.abs(y_cont))


def first_order_zoh(zero, pole, T):
    """Thesis 7.92 with the corrected k' = pole/zero - 1 (the thesis' 7.104 writes w1/w2)."""
    k = pole / zero - 1.0
    p = math.exp(-pole * T)
    return (1 + k, -(k + p)), -p


def test_per_section_zoh_reproduces_the_corrected_thesis_formulas():
    T = 0.01
    deq = quiet_discretize(C488, T, "zoh-sections")
    assert len(deq.sections) == 5 and all(sec.order == 1 for sec in deq.sections)
    # pairing of 7.81: (31.34 | 3000), (181.13 | 3000), (- | 3000), (70 | 100), (3 | 0.019)
    expected = [first_order_zoh(z, p, T) for z, p in [(181.13, 3000), (31.34, 3000), (70, 100), (3, 0.019)]]
    found = []
    for sec in deq.sections:
        if sec.b[0] != 0.0:
            found.append(((sec.b[0], sec.b[1]), sec.a[1]))
    for (b, a1), (bf, a1f) in zip(sorted(expected), sorted(found)):
        assert b == pytest.approx(bf, rel=1e-9, abs=1e-15) and a1 == pytest.approx(a1f, rel=1e-9, abs=1e-18)
    # the pure pole 1/(1 + s/3000): (1 - p) z^-1 / (1 - p z^-1), a delay at this period
    lone = [sec for sec in deq.sections if sec.b[0] == 0.0]
    p = math.exp(-3000 * T)
    assert len(lone) == 1 and lone[0].b[1] == pytest.approx(1 - p) and lone[0].a[1] == pytest.approx(-p)
    # the lag section (poles nearest z = 1) comes last, the gain is Ksc
    assert deq.sections[-1].a[1] == pytest.approx(-math.exp(-0.019 * T), rel=1e-15)
    assert deq.gain == pytest.approx(-6100, rel=1e-9)


def test_per_section_zoh_is_not_the_zoh_of_the_product():
    T = 0.01
    a = quiet_discretize(C488, T, "zoh-sections")
    b = quiet_discretize(C488, T, "zoh")
    z = unit_circle(T)
    assert np.max(np.abs(a.response(z) / b.response(z) - 1)) > 0.1
    # both keep the DC gain of C (ZOH preserves step samples)
    assert a.dc_gain() == pytest.approx(C488.dcgain(), rel=1e-9)
    assert b.dc_gain() == pytest.approx(C488.dcgain(), rel=1e-9)


@pytest.mark.parametrize("method", ["tustin", "zoh", "matched"])
def test_packed_sections_have_the_same_response(method):
    fine = quiet_discretize(C488, 0.001, method)
    packed = quiet_discretize(C488, 0.001, method, sections=False)
    assert len(packed.sections) == 3 < len(fine.sections) == 5
    z = unit_circle(0.001)
    assert np.max(np.abs(packed.response(z) / fine.response(z) - 1)) < 1e-10


def test_sections_have_unit_dc_gain_and_gain_carries_the_sign():
    deq = quiet_discretize(C488, 0.001, "tustin")
    for sec in deq.sections:
        assert sec.response(np.array(1.0 + 0j)).real == pytest.approx(1.0, rel=1e-12)
    assert deq.gain == pytest.approx(C488.dcgain(), rel=1e-9)


def test_complex_poles_make_second_order_sections():
    deq = discretize(MODERATE, 0.01, "tustin")
    assert sorted(sec.order for sec in deq.sections) == [1, 2]
    assert all(np.all(np.abs(sec.poles()) < 1) for sec in deq.sections)


def test_integrator_controller_matched_gain_and_normalization():
    T = 0.01
    pi_ctrl = 2 * (1 + 1 / (0.2 * s)) / (1 + s / 400)
    for method in ("tustin", "matched", "zoh"):
        deq = quiet_discretize(pi_ctrl, T, method)
        assert np.any(np.isclose(deq.poles(), 1.0, atol=1e-12))
        # low-frequency asymptote: C ~ 10/s + 2 and Cd(z) ~ 10 T/(z - 1)
        w = 1e-6
        z = np.exp(1j * w * T)
        assert abs(deq.response(np.array(z)) * (z - 1) / T - 10.0) < 1e-4
        assert np.all(np.isfinite([c for sec in deq.sections for c in sec.b]))


def test_repeated_roots_from_polynomials_are_merged():
    zeros, poles, gain = continuous_zpk(C488)
    assert np.count_nonzero(np.isclose(poles, -3000, rtol=1e-9, atol=0)) == 3 and np.all(poles.imag == 0)
    assert gain == pytest.approx(-6100 * 0.019 * 100 * 3000**3 / (3 * 70 * 31.34 * 181.13), rel=1e-9)


def test_output_limits_go_on_the_last_section():
    deq = quiet_discretize(C488, 0.001, "tustin", limits=(-5.0, 5.0))
    last = deq.sections[-1]
    assert sorted((last.output_min * deq.gain, last.output_max * deq.gain)) == pytest.approx([-5.0, 5.0])
    u = DifferenceEquationRunner(deq).run(np.random.default_rng(1).normal(0, 1, 500))
    assert np.max(np.abs(u)) <= 5.0 + 1e-12
    per_section = quiet_discretize(C488, 0.001, "tustin", limits=[None, None, (-2, 2), None, (-1, 1)])
    assert per_section.sections[2].output_max == 2 and not per_section.sections[0].limited


def test_sampling_rule_uses_the_highest_corner_frequency():
    with pytest.warns(SamplingRuleWarning) as record:
        discretize(C488, 0.01, "tustin")
    check = record[0].message.check
    assert check.omega_max_rad_s == pytest.approx(3000)
    assert check.max_period_s == pytest.approx(2 * math.pi / (5 * 3000))
    assert "0.01" in str(record[0].message) and "3000" in str(record[0].message)
    ok = check_sampling_rule(C488, 4e-4)
    assert ok.ok and ok.max_period_s > 4e-4
    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplingRuleWarning)
        discretize(C488, 4e-4, "tustin")


@pytest.mark.parametrize("kwargs, fragment", [
    ({"controller": (s + 1) ** 2 / (s + 3), "period_s": 0.01}, "improper"),
    ({"controller": MODERATE, "period_s": 0.0}, "period_s"),
    ({"controller": MODERATE, "period_s": -1e-3}, "period_s"),
    ({"controller": MODERATE, "period_s": float("nan")}, "period_s"),
    ({"controller": MODERATE, "period_s": 0.01, "method": "euler"}, "method"),
    ({"controller": MODERATE, "period_s": 0.01, "method": "zoh", "prewarp_rad_s": 10.0}, "prewarp_rad_s"),
    ({"controller": MODERATE, "period_s": 0.01, "prewarp_rad_s": 400.0}, "Nyquist"),
    ({"controller": control.c2d(MODERATE, 0.01), "period_s": 0.01}, "continuous"),
    ({"controller": "1/(s+1)", "period_s": 0.01}, "TransferFunction"),
    ({"controller": MODERATE, "period_s": 0.01, "limits": (3.0, -3.0)}, "min <= max"),
    ({"controller": MODERATE, "period_s": 0.01, "limits": [(0, 1)]}, "one (min, max) pair"),
])
def test_bad_input_is_one_clear_error(kwargs, fragment):
    with pytest.raises(DiscretizationError, match=None) as info:
        discretize(**kwargs)
    assert fragment in str(info.value)


def _random_roots(draw_values, at_most=None):
    """Conjugate-closed roots from (kind, a, b) triples: real root -a, or pair -a +- jb (rad/s)."""
    roots = []
    for kind, a, b in draw_values:
        if at_most is not None and len(roots) + (2 if kind else 1) > at_most:
            continue
        if kind:
            roots.extend([complex(-a, b), complex(-a, -b)])
        else:
            roots.append(complex(-a, 0.0))
    return roots


root_triples = st.lists(st.tuples(st.booleans(), st.floats(0.5, 400.0), st.floats(1.0, 300.0)),
                        min_size=1, max_size=3)


@settings(max_examples=40, deadline=None)
@example(poles=[(True, 50.0, 30.0), (True, 50.0, 30.0)], zeros=[(False, 5.0, 1.0)], gain=3.0, fine=True)
@example(poles=[(False, 1.125, 1.0), (False, 1.125, 1.0)], zeros=[(False, 1.0, 1.0)], gain=1.0, fine=False)
@given(poles=root_triples, zeros=root_triples, gain=st.floats(-100.0, 100.0).filter(lambda g: abs(g) > 0.01),
       fine=st.booleans())
def test_tustin_is_the_bilinear_substitution_for_random_controllers(poles, zeros, gain, fine):
    p = _random_roots(poles)
    z = _random_roots(zeros, at_most=len(p))
    T = 0.002
    # built from its roots (a Zpk), so repeated roots stay exact instead of splitting through np.roots
    controller = Zpk(np.array(z, complex), np.array(p, complex), gain)
    deq = quiet_discretize(controller, T, "tustin", sections=fine)
    zz = np.exp(1j * np.linspace(0.05, 3.0, 25))
    ss = 2.0 / T * (zz - 1) / (zz + 1)
    expected = gain * np.prod([ss - r for r in z], axis=0) / np.prod([ss - r for r in p], axis=0)
    assert np.allclose(deq.response(zz), expected, rtol=1e-7, atol=0)
    assert all(sec.order in (1, 2) for sec in deq.sections)
    assert deq.order <= len(p)  # equal pole-zero pairs cancel
    # matched: the poles are exactly e^{pT}, compared as the sections' denominator polynomial (a repeated pole's
    # roots, recomputed from the polynomial, split by sqrt(eps): 1.5e-8 for a double pole at 0.998)
    matched = quiet_discretize(controller, T, "matched", sections=fine)
    if matched.order == len(p):
        denominator = np.array([1.0])
        for sec in matched.sections:
            denominator = np.polymul(denominator, np.array(sec.a[:sec.order + 1]))
        expected_den = np.real(np.poly(np.exp(np.array(p) * T)))
        assert np.allclose(denominator, expected_den, rtol=1e-9, atol=1e-12)
