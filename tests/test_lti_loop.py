"""Loops: closed-loop functions and the gang of four/six vs python-control algebra, F1/F2, analyze() JSON."""

import json

import control
import numpy as np
import pytest

from maglab.cli.common import dumps
from maglab.errors import AnalysisError, ExpressionError
from maglab.lti import Loop, analyze, parse_lti, parse_zpk

W = np.logspace(-1, 4, 301)
P = parse_lti("zpk([], [30.5122, -31.3407, -184.378], -7817.5)")
C = parse_lti("-0.05*(s+31.3407)*(s+5)/((s+300)*(s/2000+1))")
F1 = parse_lti("1/(0.01*s+1)")
F2 = parse_lti("-0.001/(s/500+1)")


def resp(sys):
    return np.asarray(control.frequency_response(sys, W).complex).ravel()


def test_gang_of_four_matches_python_control():
    loop = Loop(plant=P, controller=C)
    p, c = resp(P), resp(C)
    expected = {"T": p * c / (1 + p * c), "S": 1 / (1 + p * c), "PS": p / (1 + p * c), "CS": c / (1 + p * c)}
    for name, zpk_ in loop.gang_of_four_zpk().items():
        assert np.allclose(zpk_.freqresp(W), expected[name], rtol=1e-9, atol=0), name
    for name, tf in loop.gang_of_four().items():
        assert isinstance(tf, control.TransferFunction)
        assert np.allclose(resp(tf), expected[name], rtol=1e-7), name
    assert np.allclose(resp(loop.T), resp(control.feedback(P * C, 1)), rtol=1e-7)


def test_six_gains_and_prefilter_feedforward():
    loop = Loop(plant=P, controller=C, prefilter=F1, feedforward=F2)
    p, c, f1, f2 = resp(P), resp(C), resp(F1), resp(F2)
    six = loop.gang_of_six_zpk()
    assert np.allclose(six["F1T"].freqresp(W), f1 * p * c / (1 + p * c), rtol=1e-9)
    assert np.allclose(six["CSF1"].freqresp(W), f1 * c / (1 + p * c), rtol=1e-9)
    # Block diagram u = C (F1 r - y) + F2 r, y = P u.
    assert np.allclose(loop.reference_to_output_zpk().freqresp(W), (p * c * f1 + p * f2) / (1 + p * c), rtol=1e-8)
    assert np.allclose(loop.reference_to_control_zpk().freqresp(W), (c * f1 + f2) / (1 + p * c), rtol=1e-8)


def test_loop_from_J_and_plant_gives_C_equal_J_over_P():
    J = parse_zpk("80*(490/(s+490))^3/(s-30.51)")
    plant = parse_zpk("zpk([], [30.51, -31.34, -184.38], -7817.5)")
    loop = Loop(loop=J, plant=plant)
    assert np.allclose((loop.controller_zpk * plant).freqresp(W), J.freqresp(W), rtol=1e-12)
    assert 30.51 not in loop.controller_zpk.poles  # the unstable pole cancels inside C = J/P


def test_unstable_pole_zero_cancellation_is_an_error():
    plant = parse_zpk("1/((s-2)*(s+1))")
    with pytest.raises(AnalysisError, match="internally unstable"):
        Loop(plant=plant, controller=parse_zpk("10*(s-2)/(s+5)"))


@pytest.mark.parametrize("kwargs,fragment", [
    (dict(plant=P), "needs a plant and a controller"),
    (dict(controller=C), "needs a plant and a controller"),
    (dict(loop=P, controller=C), "not both"),
    (dict(loop=parse_zpk("s+1")), "proper"),
    (dict(plant=parse_zpk("1/(s+1)"), controller=parse_zpk("s^2")), "proper"),
    (dict(loop=control.tf([0.0], [1.0])), "identically 0"),
    (dict(loop=P, feedforward=F2), "needs the plant"),
])
def test_bad_loops(kwargs, fragment):
    with pytest.raises(AnalysisError) as info:
        Loop(**kwargs)
    assert fragment in str(info.value)


@pytest.mark.parametrize("kwargs,message", [
    (dict(loop=control.tf([1.0, np.nan], [1.0, 2.0])),
     "The 'loop' is not a usable system: Transfer function coefficients must be finite. Got num=[1.0, nan], "
     "den=[1.0, 2.0] instead."),
    (dict(loop=[1.0, 2.0]), "The 'loop' must be an expression (text), a number, a python-control TransferFunction "
                             "or StateSpace, or a Zpk. Got list instead."),
    (dict(plant="1/(s+1)", controller="1e300"),
     "The 'controller' must have a gain between 1e-30 and 1e+30 in magnitude (in Bode form, every root beyond "
     "1 rad/s written 1 - s/r). Got 1e+300 instead."),
    (dict(plant="1/(s+1", controller="1"),
     "The 'plant' expression is invalid: Expected ')' at the end of the expression in '1/(s+1'."),
])
def test_bad_systems_name_their_parameter(kwargs, message):
    with pytest.raises(ExpressionError) as info:
        Loop(**kwargs)
    assert str(info.value) == message


def test_loop_accepts_expression_text():
    assert np.allclose(Loop(loop="1/(s+1)").T_zpk.poles, [-2.0])


def test_gang_of_four_needs_plant_and_controller():
    with pytest.raises(AnalysisError, match="plant"):
        Loop(loop=P * C).gang_of_four()


def test_analyze_json_contract():
    loop = Loop(loop=parse_zpk("80*(490/(s+490))^3/(s-30.51)"),
                plant=parse_zpk("zpk([], [30.5122, -31.3407, -184.378], -7817.5)"))
    data = json.loads(dumps(analyze(loop, band=0.05).to_dict()))
    assert isinstance(data["closed_loop_stable"], bool) and data["closed_loop_stable"]
    assert {"open_loop_rhp_poles", "encirclements_ccw"} <= set(data["nyquist"])
    assert {"final_value", "overshoot_pct", "settling_time_s", "settling_band", "rise_time_s", "peak_time_s",
            "steady_state_error"} <= set(data["step"])
    assert data["step"]["settling_band"] == 0.05
    margins = data["margins"]
    assert {"gain_margins", "phase_margins", "delay_margin_s", "Ms_db", "Ms_w_rad_s", "Mt_db"} <= set(margins)
    assert all({"db", "w_rad_s"} <= set(g) for g in margins["gain_margins"])
    assert all({"deg", "w_rad_s"} <= set(p) for p in margins["phase_margins"])
    assert {"hinf", "hinf_db", "h2"} <= set(data["controller"])
    assert abs(data["controller"]["hinf"] - 981.5) < 0.1


def test_analyze_unstable_loop_reports_no_step_numbers():
    result = analyze(Loop(loop=parse_zpk("0.5*(490/(s+490))^3/(s-30.51)")))
    assert not result.closed_loop_stable and result.nyquist.encirclements_ccw == 0
    data = json.loads(dumps(result.to_dict()))
    assert data["step"]["settling_time_s"] is None and data["step"]["stable"] is False
    assert data["controller"] is None and data["margins"]["delay_margin_s"] == 0.0


def test_analyze_uses_the_prefiltered_reference_response():
    J = parse_zpk("80*(490/(s+490))^3/(s-30.51)")
    plain = analyze(Loop(loop=J)).step
    filtered = analyze(Loop(loop=J, prefilter=parse_zpk("1/(0.02*s+1)"))).step
    assert filtered.final_value == pytest.approx(plain.final_value, rel=1e-12)
    assert filtered.overshoot_pct < plain.overshoot_pct and filtered.rise_time_s > plain.rise_time_s


def test_feedback_poles_are_remembered_as_copies():
    from maglab.lti.zpk import feedback_poles, zpk
    loop = zpk([-10.0], [1.0, -50.0], 200.0)
    poles = feedback_poles(loop)
    poles[0] = 123.0
    again = feedback_poles(zpk([-10.0], [1.0, -50.0], 200.0))
    assert 123.0 not in again and np.all(again.real < 0)
