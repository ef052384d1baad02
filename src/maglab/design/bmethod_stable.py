"""Method B for stable, minimum-phase plants (thesis 1.55-1.67, 4.7-4.9): C = P^-1 J.

``J(s) = k1/(s + w1) * (w2/(s + w2))^k`` with Bensoussan's bounds (1.62-1.65) on k, k1, omega_b and w2 from the
specification (epsilon, M, w1) and the plant's attenuation (omega_mu, q): |P(jw)| < mu/w^q for w > omega_mu.
The result is checked against its own specification: |S| < epsilon for w <= w1 and |S| < M for w >= w1.
"""

from dataclasses import dataclass

import numpy as np

from maglab.design.base import as_tf, make_design
from maglab.design.bmethod import low_pass_power
from maglab.errors import DesignError
from maglab.lti.grid import frequency_grid_rad_s
from maglab.lti.zpk import as_zpk, zpk
from maglab.validate import check_int, check_positive, check_real

OWNER = "stable-plant Method B"
# Strict inequalities of 1.63-1.65 are met with this relative margin.
BOUND_MARGIN = 1.01
# omega2 grows by this factor until the sensitivity specification holds (1.65 is sufficient only in spirit).
OMEGA2_GROWTH = 1.25
OMEGA2_STEPS = 60


@dataclass(frozen=True)
class BensoussanBounds:
    """Lower bounds of 1.62-1.65: k >= q, k1 >= k1_min, omega_b > omega_b_min, omega2 > omega2_min (rad/s)."""

    k: int
    k1_min: float
    omega_b_min_rad_s: float
    omega2_min_rad_s: float

    def to_dict(self):
        return {"k": self.k, "k1_min": self.k1_min, "omega_b_min_rad_s": self.omega_b_min_rad_s,
                "omega2_min_rad_s": self.omega2_min_rad_s}


def bensoussan_bounds(epsilon, M, omega1_rad_s, omega_mu_rad_s, q, k=None):
    """Eq. 1.62-1.65 as printed: k >= q; k1 >= max(2^((k+1)/2) w1 (1+eps)/eps, w1 (M-1)/M);
    omega_b > w1 sqrt(k1^2/(w1^2 (1 - 1/M)^2) - 1); omega2 > max(omega_b, omega_mu). k1 is taken at its bound."""
    eps = check_real(epsilon, "epsilon", OWNER, DesignError, minimum=0.0, maximum=1.0, strict_min=True, strict_max=True)
    m = check_real(M, "M", OWNER, DesignError, minimum=1.0, strict_min=True)
    w1 = check_positive(omega1_rad_s, "omega1_rad_s", OWNER, DesignError)
    w_mu = check_positive(omega_mu_rad_s, "omega_mu_rad_s", OWNER, DesignError)
    q = check_int(q, "q", OWNER, DesignError, minimum=0)
    k = q if k is None else check_int(k, "k", OWNER, DesignError, minimum=max(q, 1))
    k = max(k, 1)
    k1 = max(2.0 ** ((k + 1) / 2.0) * w1 * (1.0 + eps) / eps, w1 * (m - 1.0) / m)
    omega_b = w1 * np.sqrt((k1 * BOUND_MARGIN) ** 2 / (w1**2 * (1.0 - 1.0 / m) ** 2) - 1.0)
    return BensoussanBounds(k=k, k1_min=float(k1), omega_b_min_rad_s=float(omega_b),
                            omega2_min_rad_s=float(max(omega_b, w_mu)))


@dataclass(frozen=True)
class SensitivityCheck:
    """Peaks of |S| on w <= omega1 and on w >= omega1 against epsilon and M."""

    max_s_low: float
    max_s_high: float
    epsilon: float
    M: float

    @property
    def ok(self):
        return self.max_s_low < self.epsilon and self.max_s_high < self.M

    def to_dict(self):
        return {"max_s_low": self.max_s_low, "max_s_high": self.max_s_high, "epsilon": self.epsilon, "M": self.M,
                "ok": self.ok}


def check_sensitivity_spec(loop, epsilon, M, omega1_rad_s):
    """|S(jw)| = 1/|1 + J(jw)| sampled densely on both bands (w = 0 and w = omega1 included)."""
    j = as_zpk(loop)
    w = frequency_grid_rad_s(j, decades_beyond=3.0)
    low = np.concatenate([[0.0], np.linspace(0.0, omega1_rad_s, 400), w[w <= omega1_rad_s]])
    high = np.concatenate([[omega1_rad_s], w[w >= omega1_rad_s]])
    s_mag = lambda x: np.abs(1.0 / (1.0 + j.freqresp(x)))  # noqa: E731
    return SensitivityCheck(float(np.max(s_mag(low))), float(np.max(s_mag(high))), float(epsilon), float(M))


def bmethod_stable(plant, epsilon, M, omega1_rad_s, omega_mu_rad_s=None, q=None, k=None, omega2_max_rad_s=None,
                   analyze=True):
    """Design ``C = P^-1 J`` for a stable minimum-phase plant; returns a Design whose parameters hold the bounds,
    the chosen k, k1, omega2 and the sensitivity check. ``q`` defaults to P's relative degree, ``omega_mu`` to
    the largest pole/zero magnitude of P. ``omega2_max_rad_s`` caps omega2 (e.g. what the sampling rate allows):
    a spec that needs more is unattainable (DesignError)."""
    plant = as_tf(plant)
    p = as_zpk(plant)
    unstable = p.poles[p.poles.real >= 0]
    if unstable.size:
        raise DesignError(f"Stable-plant Method B cannot invert P: pole at s = {complex(unstable[0]):.4g} is not in "
                          "the open left half-plane (P^-1 J would cancel it). Use the generalized Method B (bmethod).")
    nmp = p.zeros[p.zeros.real >= 0]
    if nmp.size:
        raise DesignError(f"Method B cannot invert P: zero at s = {complex(nmp[0]):.4g} is in the closed right "
                          "half-plane, so P^-1 would have an unstable pole there.")
    q = p.relative_degree if q is None else q
    roots = np.abs(np.concatenate([p.poles, p.zeros]))
    if omega_mu_rad_s is None:
        omega_mu_rad_s = float(np.max(roots)) if roots.size else omega1_rad_s
    omega_mu = omega_mu_rad_s
    bounds = bensoussan_bounds(epsilon, M, omega1_rad_s, omega_mu, q, k)
    k = bounds.k
    if k + 1 < p.relative_degree:
        raise DesignError(f"The 'k' parameter of {OWNER} must be >= {p.relative_degree - 1} so that C = P^-1 J is "
                          f"proper. Got {k} instead.")
    k1 = bounds.k1_min * BOUND_MARGIN
    w1 = float(omega1_rad_s)
    omega2 = bounds.omega2_min_rad_s * BOUND_MARGIN
    cap = np.inf if omega2_max_rad_s is None else check_positive(omega2_max_rad_s, "omega2_max_rad_s", OWNER,
                                                                  DesignError)
    for _ in range(OMEGA2_STEPS):
        if omega2 > cap:
            raise DesignError(f"Stable-plant Method B needs omega2 > {omega2_max_rad_s:g} rad/s (the 'omega2_max_rad_s' "
                              f"cap) to meet |S| < {epsilon:g} below {w1:g} rad/s and |S| < {M:g} above it.")
        loop = zpk([], [-w1], k1) * low_pass_power(omega2, k)
        check = check_sensitivity_spec(loop, float(epsilon), float(M), w1)
        if check.ok:
            break
        omega2 *= OMEGA2_GROWTH
    else:
        raise DesignError(f"Stable-plant Method B could not meet |S| < {epsilon:g} below {w1:g} rad/s and |S| < {M:g} "
                          f"above it (last omega2 = {omega2:.4g} rad/s: max |S| = {check.max_s_low:.4g} / "
                          f"{check.max_s_high:.4g}).")
    controller = loop / p
    spec = {"epsilon": epsilon, "M": M, "omega1_rad_s": w1, "omega_mu_rad_s": omega_mu, "q": q}
    params = {"k": k, "k1": k1, "omega2_rad_s": omega2, "bounds": bounds.to_dict(), "sensitivity": check.to_dict()}
    return make_design("bmethod_stable", plant, controller, spec, params, analyze=analyze)

