"""Sections, DifferenceEquation and the runner: recursion, limiters and anti-windup, state space, JSON round trip."""

import json
import math

import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from maglab.discrete import DifferenceEquation, DifferenceEquationRunner, Section, discretize
from maglab.errors import DiscretizationError

s = control.tf("s")
MODERATE = -20 * (s + 3) * (s + 50) / ((s + 0.5) * (s**2 + 40 * s + 900))


def df1_with_limited_outputs(deq, e):
    """The text equations (direct form I, past outputs are the limited ones), written out independently."""
    x = np.asarray(e, float)
    for sec in deq.sections:
        y = np.zeros_like(x)
        for n in range(len(x)):
            acc = sec.b[0] * x[n]
            if n >= 1:
                acc += sec.b[1] * x[n - 1] - sec.a[1] * y[n - 1]
            if n >= 2:
                acc += sec.b[2] * x[n - 2] - sec.a[2] * y[n - 2]
            y[n] = min(max(acc, sec.output_min), sec.output_max)
        x = y
    return deq.gain * x


def test_runner_matches_lfilter_and_the_state_space():
    deq = discretize(MODERATE, 0.01, "tustin")
    e = np.random.default_rng(0).normal(size=400)
    u = DifferenceEquationRunner(deq).run(e)
    tf = deq.to_tf()
    assert np.allclose(u, scipy.signal.lfilter(tf.num[0][0], tf.den[0][0], e), rtol=1e-10, atol=1e-12)
    A, B, C, D = deq.to_statespace()
    _, y_ss, _ = scipy.signal.dlsim((A, B, C, D, deq.period_s), e)
    assert np.allclose(u, y_ss.ravel(), rtol=1e-12, atol=1e-12)


def test_runner_reset_and_step_are_consistent():
    deq = discretize(MODERATE, 0.01, "zoh")
    runner = DifferenceEquationRunner(deq)
    e = np.random.default_rng(3).normal(size=50)
    first = runner.run(e)
    assert any(v != 0 for pair in runner.state for v in pair)
    runner.reset()
    assert [runner.step(v) for v in e] == pytest.approx(first.tolist(), rel=0, abs=0)


def test_limited_runner_equals_direct_form_one_with_limited_past_outputs():
    deq = discretize(MODERATE, 0.01, "tustin", limits=[(-0.3, 0.4), (-0.2, 0.25)])
    e = np.random.default_rng(5).normal(scale=3.0, size=300)
    u = DifferenceEquationRunner(deq).run(e)
    assert np.allclose(u, df1_with_limited_outputs(deq, e), rtol=1e-12, atol=1e-14)
    for sec, lo, hi in zip(deq.sections, (-0.3, -0.2), (0.4, 0.25)):
        assert sec.output_min == lo and sec.output_max == hi


def test_anti_windup_the_limited_integrator_recovers_at_once():
    """A saturated near-integrator (the thesis' lag) leaves the limit as soon as the error reverses."""
    T = 0.01
    lag = (1 + s / 3) / (1 + s / 0.019)
    deq = discretize(lag, T, "tustin", limits=[(-1.0, 1.0)])
    e = np.concatenate([np.full(300, 500.0), np.full(300, -500.0)])
    u = DifferenceEquationRunner(deq).run(e)
    assert np.all(u[100:300] == pytest.approx(1.0))
    leave = 300 + int(np.argmax(u[300:] < 1.0))
    assert leave == 300  # the first negative error already pulls the output off the limit
    # without anti-windup (clip after an unlimited recursion) the output stays stuck
    free = DifferenceEquationRunner(discretize(lag, T, "tustin")).run(e)
    naive = np.clip(free, -1.0, 1.0)
    assert np.all(naive[300:400] == 1.0)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-0.95, 0.95), min_size=1, max_size=3), st.floats(0.001, 0.05),
       st.floats(-10, 10).filter(lambda g: abs(g) > 1e-3))
def test_runner_agrees_with_scipy_on_random_first_order_cascades(poles_z, T, gain):
    sections = tuple(Section((1.0, -0.5 * p, 0.0), (1.0, -p, 0.0)) for p in poles_z)
    deq = DifferenceEquation(T, gain, sections)
    e = np.random.default_rng(len(poles_z)).normal(size=100)
    tf = deq.to_tf()
    expected = scipy.signal.lfilter(tf.num[0][0], tf.den[0][0], e)
    assert np.allclose(DifferenceEquationRunner(deq).run(e), expected, rtol=1e-9, atol=1e-9)


def test_dict_round_trip_through_json():
    deq = discretize(MODERATE, 0.005, "matched", limits=(-5.0, 5.0))
    back = DifferenceEquation.from_dict(json.loads(json.dumps(deq.to_dict(), allow_nan=False)))
    assert back == deq
    assert deq.to_dict()["sections"][0]["output_min"] is None  # unlimited -> null


@pytest.mark.parametrize("kwargs, fragment", [
    ({"b": (1.0, 0.0), "a": (1.0, 0.5, 0.0)}, "'b'"),
    ({"b": (1.0, 0.0, 0.0), "a": (2.0, 0.5, 0.0)}, "'a[0]'"),
    ({"b": (1.0, float("nan"), 0.0), "a": (1.0, 0.5, 0.0)}, "'b[1]'"),
    ({"b": (1.0, 0.0, 0.0), "a": (1.0, 0.5, 0.0), "output_min": 1.0, "output_max": -1.0}, "output_min"),
    ({"b": (1.0, 0.0, 0.0), "a": (1.0, 0.5, 0.0), "output_max": float("nan")}, "output_max"),
])
def test_section_validation(kwargs, fragment):
    with pytest.raises(DiscretizationError) as info:
        Section(**kwargs)
    assert fragment in str(info.value)


@pytest.mark.parametrize("data, fragment", [
    ({"period_s": 0.01, "gain": 1.0}, "keys"),
    ({"period_s": -0.01, "gain": 1.0, "sections": []}, "period_s"),
    ({"period_s": 0.01, "gain": 1.0, "sections": [{"b": [1, 0, 0]}]}, "'b', 'a'"),
    ({"period_s": 0.01, "gain": 1.0, "sections": [], "colour": "red"}, "Unknown"),
])
def test_from_dict_errors(data, fragment):
    with pytest.raises(DiscretizationError) as info:
        DifferenceEquation.from_dict(data)
    assert fragment in str(info.value)


def test_unlimited_sections_report_infinite_bounds():
    deq = discretize(MODERATE, 0.01, "tustin")
    assert all(math.isinf(sec.output_min) and math.isinf(sec.output_max) and not sec.limited
               for sec in deq.sections)
