"""Nyquist encirclements vs pole bookkeeping on random stable and unstable loops (near-axis poles,
integrators, imaginary-axis pairs), against an independent root count of the characteristic polynomial."""

import numpy as np
import pytest

import maglab.lti.nyquist as nyquist_module
from maglab.errors import AnalysisError
from maglab.lti import nyquist_stability, parse_zpk, zpk


def _random_loop(rng):
    """A loop of order 1..6 with a mix of LHP/RHP poles, poles within 1e-4 of the axis, integrators and
    imaginary-axis pairs, random zeros and a gain of either sign."""
    order = int(rng.integers(1, 7))
    poles = []
    while len(poles) < order:
        kind = rng.choice(["real", "pair", "near", "integrator", "axis_pair"], p=[0.35, 0.25, 0.15, 0.15, 0.10])
        if kind in ("pair", "axis_pair") and len(poles) <= order - 2:
            w = 10 ** rng.uniform(-1, 1)
            re = 0.0 if kind == "axis_pair" else rng.normal() * w
            poles += [complex(re, w), complex(re, -w)]
        elif kind == "near":
            poles.append(rng.choice([-1, 1]) * 10 ** rng.uniform(-6, -4))
        elif kind == "integrator":
            poles.append(0.0)
        else:
            poles.append(rng.normal() * 3)
    zeros = list(rng.normal(size=int(rng.integers(0, len(poles) + 1))) * 3)
    gain = rng.choice([-1, 1]) * 10 ** rng.uniform(-1.5, 1.5)
    return zpk(zeros, poles, gain)


def _rhp_roots_of_characteristic_polynomial(J):
    """Independent count: roots of D(s) + K N(s) from numpy (fine for these low orders)."""
    den = np.real(np.poly(J.poles))
    num = J.gain * (np.real(np.poly(J.zeros)) if len(J.zeros) else np.array([1.0]))
    char = np.polyadd(den, num)
    roots = np.roots(char)
    return roots


def test_nyquist_matches_pole_bookkeeping_on_random_loops():
    rng = np.random.default_rng(20261214)
    checked = unstable = stable = with_axis = 0
    for _ in range(120):
        J = _random_loop(rng)
        roots = _rhp_roots_of_characteristic_polynomial(J)
        if np.min(np.abs(roots.real)) < 1e-6 * max(1.0, np.max(np.abs(roots))):
            continue  # closed-loop pole on (or numerically at) the axis: no count is defined
        result = nyquist_stability(J)
        Z = int(np.sum(roots.real > 0))
        assert result.closed_loop_rhp_poles == Z
        assert result.encirclements_ccw == result.open_loop_rhp_poles - Z
        assert result.stable == (Z == 0)
        checked += 1
        unstable += Z > 0
        stable += Z == 0
        with_axis += result.open_loop_axis_poles > 0
    assert checked >= 50 and stable >= 10 and unstable >= 10 and with_axis >= 10


@pytest.mark.parametrize("text,P,N", [
    ("80*(490/(s+490))^3/(s-30.51)", 1, 1),    # thesis Table 4.1 col 1: one CCW encirclement
    ("1/(s*(s+1))", 0, 0),
    ("1/(s^2*(s+1))", 0, -2),                  # double integrator: unstable
    ("10*(s+0.1)/(s^2*(s+10))", 0, 0),         # double integrator with lead: stable
    ("0.5/((s^2+1)*(s+1))", 0, -2),            # imaginary-axis pair
    ("2/(s-1)", 1, 1),
    ("0.5/(s-1)", 1, 0),
])
def test_known_loops(text, P, N):
    result = nyquist_stability(parse_zpk(text))
    assert result.open_loop_rhp_poles == P and result.encirclements_ccw == N
    assert result.closed_loop_rhp_poles == P - N


def test_closed_loop_pole_on_the_axis_is_not_stable():
    result = nyquist_stability(parse_zpk("1/s^2"))  # 1 + 1/s^2 = 0 at s = +-j
    assert result.stable is False and result.encirclements_ccw is None and result.closed_loop_axis_poles == 2


def test_disagreement_is_an_error(monkeypatch):
    """If the winding count ever disagreed with the eigenvalues, the result is an error, not a warning."""
    monkeypatch.setattr(nyquist_module, "encirclements_ccw", lambda J, cl=None: 0)
    with pytest.raises(AnalysisError, match="disagree"):
        nyquist_stability(parse_zpk("2/(s-1)"))


def test_improper_loop_is_an_error():
    with pytest.raises(AnalysisError, match="proper"):
        nyquist_stability(parse_zpk("(s+1)^2/(s+2)"))
