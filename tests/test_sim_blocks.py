"""The twin's blocks, each alone: sensor curve and converters, sphere-centre estimates, controller sections,
plant right-hand side against the plant layer, stops and lift-off."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maglab.discrete import DifferenceEquation, DifferenceEquationRunner, Section
from maglab.errors import ScenarioError
from maglab.plant import MaglevPlant
from maglab.rig import load_rig
from maglab.sim import kernel as K
from maglab.sim.sensors import (CurveArrays, coaxial_centre_m, curve_gap_m, curve_output, quantize,
                                sphere_centre_from_points)
from maglab.sim.setup import kernel_parameters

# Thesis eq. 2.1-2.3: V_c = slope * z + intercept (z in m), one line per zone.
THESIS_CAPACITIVE_SLOPES_V_PER_M = (-44.7033, -62.9900, -11.6792)
THESIS_CAPACITIVE_INTERCEPTS_V = (1.4529, 1.7006, 0.6964)
CAL = load_rig("mcgill-2015").sensor
CURVE = CurveArrays.from_calibration(CAL)
ARGS = (CURVE.breakpoints_m, CURVE.slopes_V_per_m, CURVE.intercepts_V)


def test_capacitive_curve_is_continuous_and_follows_eq_2_1_to_2_3():
    for k, bp in enumerate(CAL.breakpoints_m):
        left = THESIS_CAPACITIVE_SLOPES_V_PER_M[k] * bp + THESIS_CAPACITIVE_INTERCEPTS_V[k]
        right = THESIS_CAPACITIVE_SLOPES_V_PER_M[k + 1] * bp + THESIS_CAPACITIVE_INTERCEPTS_V[k + 1]
        assert left == pytest.approx(right, abs=1e-12)
        assert curve_output(bp - 1e-9, *ARGS) == pytest.approx(curve_output(bp + 1e-9, *ARGS), abs=1e-6)
    # Zone 1 at the 6 mm operating point: V = -44.7033 * 0.006 + 1.4529.
    assert curve_output(0.006, *ARGS) == pytest.approx(-44.7033 * 0.006 + 1.4529, rel=1e-12)
    # The compiled curve and the rig's calibration object agree (the bundled rig carries the same curve).
    rig_cal = load_rig("mcgill-2015").sensor
    z = np.linspace(0.0, 0.03, 301)
    assert np.allclose([curve_output(v, *ARGS) for v in z], rig_cal.voltage_V(z), atol=1e-6)


@given(st.floats(0.0, 0.04))
def test_inverse_calibration_recovers_the_gap(z):
    assert curve_gap_m(curve_output(z, *ARGS), *ARGS) == pytest.approx(z, abs=1e-12)


def test_quantize_clips_and_rounds_to_the_lsb():
    lsb = 20.0 / (2**16 - 1)
    value, clipped = quantize(1.23456, -10.0, 10.0, 16)
    assert not clipped and abs(value - 1.23456) <= lsb / 2 + 1e-15
    assert np.isclose((value + 10.0) / lsb, round((value + 10.0) / lsb))
    assert quantize(12.0, -10.0, 10.0, 16) == (10.0, True)
    assert quantize(0.3, 0.0, 1.0, 0) == (0.3, False)


@given(st.floats(0.0, 0.02), st.floats(0.03, 0.05), st.floats(0.06, 0.1))
def test_coaxial_lasers_give_the_centre(z_top, diameter, distance):
    """Eq. 2.31: upper laser reads x1 down to the ball's top, lower laser x2 up to its bottom."""
    x1, x2 = z_top, distance - z_top - diameter
    assert coaxial_centre_m(distance, x1, x2) == pytest.approx(z_top + diameter / 2, abs=1e-12)


@settings(max_examples=50)
@given(st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01), st.floats(0.0, 0.02)),
       st.lists(st.tuples(st.floats(0.3, 2.6), st.floats(0.3, 1.2)), min_size=3, max_size=3))
def test_sphere_centre_from_three_points(centre, angles):
    """Three points on the lower cap of a 21.5 mm sphere give back its centre (thesis 2.6.1)."""
    radius = 0.0215
    azimuths = [a[0] * k for k, a in enumerate(angles, start=1)]
    polar = [a[1] for a in angles]
    points = [np.array(centre) + radius * np.array([math.sin(p) * math.cos(t), math.sin(p) * math.sin(t),
                                                    -math.cos(p)]) for t, p in zip(azimuths, polar)]
    normal = np.cross(points[1] - points[0], points[2] - points[0])
    if np.linalg.norm(normal) < 1e-6:  # nearly aligned points: ill-conditioned by nature
        return
    found = sphere_centre_from_points(points, radius, below=True)
    mirror = sphere_centre_from_points(points, radius, below=False)
    assert min(np.linalg.norm(found - centre), np.linalg.norm(mirror - centre)) < 1e-9
    assert found[2] >= mirror[2]


def test_sphere_centre_rejects_aligned_points_and_too_small_radius():
    with pytest.raises(ScenarioError, match="aligned"):
        sphere_centre_from_points([[0, 0, 0], [1, 0, 0], [2, 0, 0]], 5.0)
    with pytest.raises(ScenarioError, match="radius"):
        sphere_centre_from_points([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]], 0.001)


def _deq(limits):
    sections = (Section((0.5, -0.4, 0.0), (1.0, -0.9, 0.0), *limits[0]),
                Section((1.0, 0.3, 0.2), (1.0, -1.2, 0.5), *limits[1]),
                Section((2.0, -1.9, 0.0), (1.0, -0.999, 0.0), *limits[2]))
    return DifferenceEquation(0.01, -3.0, sections)


@pytest.mark.parametrize("limits", [[(-math.inf, math.inf)] * 3, [(-0.5, 0.5), (-1.0, 2.0), (-0.2, 0.3)]])
def test_compiled_sections_match_the_difference_equation_runner(limits):
    deq = _deq(limits)
    e = np.random.default_rng(1).normal(0.0, 1.0, 400)
    expected = DifferenceEquationRunner(deq).run(e)
    b = np.array([s.b for s in deq.sections])
    a = np.array([s.a for s in deq.sections])
    low = np.array([s.output_min for s in deq.sections])
    high = np.array([s.output_max for s in deq.sections])
    state = np.zeros((3, 2))
    got, any_limited = [], False
    for value in e:
        y, limited = K.sections_step(value, b, a, low, high, state, True)
        got.append(deq.gain * y)
        any_limited |= limited
    assert np.max(np.abs(np.array(got) - expected)) < 1e-12
    assert any_limited == (limits[0][0] > -math.inf)


def test_without_anti_windup_a_saturated_lag_winds_up():
    """A near-integrator section held at its limit: with anti-windup it leaves the limit as soon as the error
    turns; without, its state keeps growing and it stays stuck at the limit."""
    b = np.array([[1.0, 0.0, 0.0]])
    a = np.array([[1.0, -0.999, 0.0]])
    low, high = np.array([-1.0]), np.array([1.0])
    outputs = {}
    for anti_windup in (True, False):
        state = np.zeros((1, 2))
        y = [K.sections_step(e, b, a, low, high, state, anti_windup)[0] for e in [1.0] * 200 + [-0.5] * 5]
        outputs[anti_windup] = y[-1]
    assert outputs[True] < 0.0
    assert outputs[False] == 1.0


RIG = load_rig("mcgill-2015")
PLANT = MaglevPlant(RIG)
PARAMS = kernel_parameters(RIG, 0.0, 0.0, (0.0, 0.0, 0.0))


@settings(deadline=None)  # the first example compiles K.rhs and the plant physics (numba)
@given(st.floats(0.001, 0.019), st.floats(-0.5, 0.5), st.floats(0.0, 1.5), st.floats(0.0, 0.9))
def test_kernel_rhs_matches_the_plant_derivatives(z, v, i, u):
    dx = np.zeros(5)
    K.rhs(0.0, np.array([z, v, i, u, 0.0]), u, 0.0, RIG.mass_kg, PARAMS, *ARGS, dx)
    expected = PLANT.derivatives(np.array([z, v, i]), u)
    assert np.allclose(dx[:3], expected, rtol=1e-12, atol=1e-12)


def _rest_on_support(current_A):
    x = np.array([RIG.z_max_m, 0.0, current_A, 0.0, 0.0])
    u = (current_A * RIG.coil_resistance_ohm - RIG.driver.offset_V) / RIG.driver.gain_V_per_V  # holds it
    for _ in range(100):
        K.rk4_interval(0.0, x, u, 0.0, RIG.mass_kg, 1e-4, 1, PARAMS, *ARGS)
    return x


def test_ball_stays_on_the_support_until_the_magnet_lifts_it():
    lift_current = float(RIG.magnet.current_for_force(RIG.weight_N, RIG.z_max_m))
    resting = _rest_on_support(0.9 * lift_current)
    assert resting[0] == RIG.z_max_m and resting[1] == 0.0
    lifted = _rest_on_support(1.1 * lift_current)
    assert lifted[0] < RIG.z_max_m and lifted[1] < 0.0


def test_ball_stops_at_the_magnet_face():
    x = np.array([0.0005, -0.5, 2.0, 0.0, 0.0])
    contact = 0
    for _ in range(50):
        contact = K.rk4_interval(0.0, x, 0.9, 0.0, RIG.mass_kg, 1e-4, 1, PARAMS, *ARGS) or contact
    assert x[0] == 0.0 and x[1] == 0.0 and contact == -1


def test_driver_output_is_limited_and_flagged():
    x = np.zeros(5)
    out, saturated = K.driver_output(x, 5.0, 0.0, PARAMS)
    assert out == RIG.driver.output_max_V and saturated
    out, saturated = K.driver_output(x, 0.4, 0.0, PARAMS)
    assert out == pytest.approx(RIG.driver.gain_V_per_V * 0.4 + RIG.driver.offset_V) and not saturated
