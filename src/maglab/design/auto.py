"""Automatic designs from specifications: PD, PID, lead/lag and Method B searched on the loop that runs.

``auto_design(kind, plant, specs)`` searches the designer's parameters on the given plant P(s) (driver input V ->
gap m) so that the SAMPLED loop at ``specs.period_s`` (ZOH plant, ``specs.delay_samples`` of computation delay,
the Tustin-discretized controller) meets the :class:`~maglab.design.specs.Specs`:

1. bounds from the plant, not from one rig: the instability rate ``a`` (largest unstable pole, or the slowest
   pole), the Nyquist frequency ``pi/T`` and the plant's reference gain ``|P(0)|`` (module constants below are
   ratios to these);
2. a seeded differential evolution (SciPy, vectorized) whose every generation is screened on the sampled loop in
   batch (:mod:`maglab.design.sampled_batch`): stable sampled and continuous loops first, then the smallest total
   violation of the specs, then the shortest settling time;
3. the best candidates are rebuilt by the designer itself (``pd``, ``pid``, ``lead_lag_controller``, ``bmethod``)
   and verified exactly: ``discretize(C, T, method="tustin")`` and ``analyze_discrete_loop``. The verified best is
   returned with ``meets`` and its ``violations`` (the closest design when nothing meets the specs); when no
   verified candidate has a stable sampled loop, DesignError gives the best spectral radius found.
"""

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from maglab.design.base import Design, as_tf, make_design
from maglab.design.bmethod import bmethod, bmethod_shape, ks_from_loop_dc_gain
from maglab.design.bmethod_integral import bmethod_integral
from maglab.design.factor import RHP_RTOL, stabilizing_gain_range
from maglab.design.leadlag import lead_lag, lead_lag_controller
from maglab.design.pd import pd
from maglab.design.pid import pid
from maglab.design.sampled_batch import SampledScreen
from maglab.design.specs import Specs
from maglab.design.wplane import w_plane_plant
from maglab.discrete import discretize
from maglab.discrete.loop import analyze_discrete_loop
from maglab.discrete.sampling import SamplingRuleWarning
from maglab.errors import AnalysisError, DesignError, DiscretizationError
from maglab.lti.zpk import as_zpk, zpk
from maglab.validate import check_choice, check_int, check_real

KINDS = ("pd", "pid", "lead", "bmethod")                      # the classic designers (the report's and CLI's set)
ALL_KINDS = KINDS + ("bmethod-i", "bmethod-w")                # also accepted by auto_design
INTEGRAL_KINDS = ("pid", "bmethod-i", "bmethod-w")          # the kinds with integral action (no static error)
W_PLANE_KINDS = ("bmethod-w",)  # designed on the w-plane image of the sampled plant (maglab.design.wplane)
OWNER = "auto_design"
POOR_PM_DEG = 30.0
POOR_MS_DB = 6.0
VERIFY_COUNT = 4          # best screened candidates verified exactly (more when none of them is stable)
VERIFY_MAX = 40
POPULATION_PER_PARAMETER = 10
GENERATIONS = 30
MIN_SECTION_PHASE_DEG = 0.01  # a lead/lag section needs phi != 0 (eq. 4.36)

# Each limit: (Specs field, measured key, "max" or "min", normalisation floor for the relative excess).
LIMITS = (
    ("settling_time_s", "settling_time_s", "max", 1e-3),
    ("overshoot_pct", "overshoot_pct", "max", 1.0),
    ("steady_state_error", "steady_state_error", "max", 0.01),
    ("cmax_db", "cmax_db", "max", 20.0),
    ("peak_voltage_per_mm_V", "peak_voltage_per_mm_V", "max", 1e-3),
    ("pm_min_deg", "phase_margin_deg", "min", 1.0),
    ("gm_min_db", "gain_margin_db", "min", 1.0),
    ("ms_max_db", "ms_db", "max", 1.0),
)
_UNDEFINED_EXCESS = 1e3
STATIC_ERROR_TOL = 1e-6   # |1 - y_final| below this meets steady_state_error = 0 (rounding of an integral loop)
JUDGED_COUNT = 12         # verified candidates run on the twin when a judge is given
PREFILTER_NAMES = ("prefilter_zero_rad_s", "prefilter_pole1_rad_s", "prefilter_pole2_rad_s")
TWIN_STEP_LIMITS = ("settling_time_s", "overshoot_pct", "steady_state_error")


def excess(specs, values):
    """Normalised excess per limit of ``specs`` for measured ``values`` (dict of arrays or scalars).

    Returns dict Specs field -> excess (0 where met; a relative excess, ``(value - limit)/max(|limit|, floor)``;
    ``1e3`` where the value is undefined, e.g. no gain crossover for a PM limit)."""
    out = {}
    for name, key, sense, floor in LIMITS:
        limit = getattr(specs, name)
        if limit is None:
            continue
        value = np.asarray(values[key], dtype=float)
        diff = (value - limit) if sense == "max" else (limit - value)
        if name == "steady_state_error":  # an integrator's final value is 1 to rounding
            diff = diff - STATIC_ERROR_TOL
        rel = np.maximum(diff, 0.0) / max(abs(limit), floor)
        out[name] = np.where(np.isfinite(value) | ((sense == "min") & (value == np.inf)), rel, _UNDEFINED_EXCESS)
    return out


def _cost(specs, values, settling_ref_s):
    """Search cost: sampled-unstable > continuous-unstable > violating (1 + total excess) > meeting (in [0, 1))."""
    total = sum(excess(specs, values).values(), np.zeros(np.shape(values["stable"])))
    ts = np.asarray(values["settling_time_s"], dtype=float)
    finite = np.isfinite(ts)
    meeting = np.where(finite, np.where(finite, ts, 0.0) / (np.where(finite, ts, 0.0) + settling_ref_s), 1.0)
    cost = np.where(total > 0, 1.0 + np.minimum(total, 1e5), meeting)
    cost = np.where(values["continuous_stable"], cost, 1e6 + cost)
    return np.where(values["stable"], cost, 1e7 + np.minimum(values["spectral_radius"], 1e3))


def _screen_values(raw):
    """Measured values from the batch screen, keyed like :data:`LIMITS`."""
    lower, upper = raw["gain_margin_lower_db"], raw["gain_margin_upper_db"]
    return {**raw, "steady_state_error": np.abs(1.0 - raw["final_value"]),
            "peak_voltage_per_mm_V": raw["peak_control_per_unit"] * 1e-3,
            "gain_margin_db": np.minimum(-lower, upper)}


# ------------------------------------------------------------------------------------------- parameterisations
@dataclass(frozen=True)
class PlantScales:
    """Reference numbers of a plant that every search bound is a ratio to (rad/s, plant units)."""

    instability_rad_s: float    # largest unstable pole (or slowest pole when P is stable)
    nyquist_rad_s: float        # pi / T
    reference_gain: float       # |P(0)| (or |P(j a)| when P(0) is 0 or infinite)
    sign: int                   # sign of C(0) that makes J(0) < 0 (one RHP pole: J(0) < -1 encircles once)

    def to_dict(self):
        return {"instability_rad_s": self.instability_rad_s, "nyquist_rad_s": self.nyquist_rad_s,
                "reference_gain": self.reference_gain, "sign": self.sign}


def plant_scales(plant, period_s):
    """:class:`PlantScales` of ``plant`` for the sample period ``period_s``."""
    p = as_zpk(plant)
    rhp = p.poles[p.poles.real >= -RHP_RTOL * np.maximum(np.abs(p.poles), 1e-300)]
    nonzero = p.poles[np.abs(p.poles) > 0]
    a = float(np.max(np.abs(rhp))) if rhp.size and np.max(np.abs(rhp)) > 0 else \
        float(np.min(np.abs(nonzero))) if nonzero.size else 1.0
    dc = p.dc_gain() if not np.any(np.abs(p.poles) == 0) else np.inf
    dc = complex(dc) if np.isfinite(dc) else complex(np.inf)
    reference = abs(dc) if np.isfinite(abs(dc)) and abs(dc) > 0 else float(np.abs(p.freqresp(np.array([a]))[0]))
    sign = -int(np.sign(dc.real)) if np.isfinite(dc.real) and dc.real != 0 else -int(np.sign(p.gain))
    return PlantScales(instability_rad_s=a, nyquist_rad_s=math.pi / period_s, reference_gain=float(reference),
                       sign=sign or -1)


class _Family:
    """One designer's search space: names, log/linear bounds, candidates -> controller roots, row -> Design."""

    integer = ()

    def __init__(self, plant, scales):
        self.plant, self.scales = plant, scales

    def decode(self, x):
        """Search coordinates (M, p) -> parameter values (M, p) (log10 coordinates exponentiated)."""
        return np.where(self.log[None, :], 10.0 ** x, x)

    def search_bounds(self):
        return [(math.log10(lo), math.log10(hi)) if log else (lo, hi)
                for (lo, hi), log in zip(self.bounds, self.log)]

    def bounds_dict(self):
        return {n: list(b) for n, b in zip(self.names, self.bounds)}

    def prefilter_roots(self, v):
        """(zeros, poles, gain) of the candidates' reference prefilters, None without one."""
        return None


class _PD(_Family):
    """``C = sign (g/|P0|) (1 + s/wz)/(1 + s/(N wz))``: loop DC gain g, zero wz (rad/s), filter ratio N."""

    names = ("loop_dc_gain", "zero_rad_s", "filter_ratio")

    def __init__(self, plant, s):
        super().__init__(plant, s)
        a, wn = s.instability_rad_s, s.nyquist_rad_s
        self.bounds = ((1.0, 1e3), (a / 10.0, max(wn, a)), (1.5, 50.0))
        self.log = np.array([True, True, True])

    def roots(self, v):
        g, wz, n = v.T
        k = self.scales.sign * g / self.scales.reference_gain * n
        return -wz[:, None], -(n * wz)[:, None], k

    def design(self, v):
        g, wz, n = v
        gain = self.scales.sign * g / self.scales.reference_gain
        return pd(self.plant, gain, 1.0 / wz, 1.0 / (n * wz))


class _PID(_Family):
    """``C = sign (g/|P0|) (1 + wi/s)(1 + s/wz)/(1 + s/(N wz))`` (series form, real zeros), built by ``pid``."""

    names = ("pd_dc_gain", "integral_rad_s", "zero_rad_s", "filter_ratio")

    def __init__(self, plant, s):
        super().__init__(plant, s)
        a, wn = s.instability_rad_s, s.nyquist_rad_s
        self.bounds = ((1.0, 1e3), (a / 100.0, a), (a / 10.0, max(wn, a)), (1.5, 50.0))
        self.log = np.array([True, True, True, True])

    def roots(self, v):
        g, wi, wz, n = v.T
        k = self.scales.sign * g / self.scales.reference_gain * n
        return np.stack([-wi, -wz], axis=1), np.stack([np.zeros_like(wz), -n * wz], axis=1), k

    def design(self, v):
        g, wi, wz, n = v
        k = self.scales.sign * g / self.scales.reference_gain
        tf = 1.0 / (n * wz)
        ki = k * wi
        kp = k * (1.0 + wi / wz) - ki * tf
        kd = k / wz - kp * tf
        return pid(self.plant, kp, ki, kd, tf)


class _LeadLag(_Family):
    """``C = sign (g/|P0|) J2(phi1, w1) J2(phi2, w2)``: a lead and a second section of eq. 4.36 (unit DC gain),
    a lag for phi2 < 0 (more low-frequency gain) or a second lead for phi2 > 0 (plants of relative degree 3)."""

    names = ("loop_dc_gain", "lead_phi_max_deg", "lead_omega_max_rad_s", "second_phi_max_deg",
             "second_omega_max_rad_s")

    def __init__(self, plant, s):
        super().__init__(plant, s)
        a, wn = s.instability_rad_s, s.nyquist_rad_s
        self.bounds = ((1.0, 1e3), (5.0, 75.0), (a / 3.0, max(wn, a)), (-60.0, 75.0), (a / 100.0, max(wn, a)))
        self.log = np.array([True, False, True, False, True])

    def decode(self, x):
        v = super().decode(x)
        v[:, 3] = np.where(np.abs(v[:, 3]) < MIN_SECTION_PHASE_DEG, MIN_SECTION_PHASE_DEG, v[:, 3])
        return v

    @staticmethod
    def _corners(phi, w):
        sin_phi = np.sin(np.radians(phi))
        alpha = (1.0 - sin_phi) / (1.0 + sin_phi)
        return w * np.sqrt(alpha), w / np.sqrt(alpha)

    def roots(self, v):
        g, phi, wm, phi2, w2 = v.T
        z1, p1 = self._corners(phi, wm)
        z2, p2 = self._corners(phi2, w2)
        k = self.scales.sign * g / self.scales.reference_gain * (p1 / z1) * (p2 / z2)
        return np.stack([-z1, -z2], axis=1), np.stack([-p1, -p2], axis=1), k

    def design(self, v):
        g, phi, wm, phi2, w2 = v
        return lead_lag_controller(self.plant, self.scales.sign * g / self.scales.reference_gain,
                                   lead_lag(phi, wm), lead_lag(phi2, w2))


class _MethodB(_Family):
    """Method B ``J = sign Ks P2 J11 J2 J3`` (bmethod's names): loop DC gain, w2, lead (phi, wm), lag (s1, s1/p1)."""

    names = ("loop_dc_gain", "omega2_rad_s", "lead_phi_max_deg", "lead_omega_max_rad_s", "s1_rad_s", "lag_ratio",
             "k")
    integer = ("k",)

    def __init__(self, plant, s):
        super().__init__(plant, s)
        a, wn = s.instability_rad_s, s.nyquist_rad_s
        self.factors, _, _, params = bmethod_shape(plant, omega2_rad_s=max(wn, a))
        k_min = self.factors.p1_unit.relative_degree
        self.k_values = (max(k_min, 1), max(k_min, 1) + 1)
        self.bounds = ((1.0, 1e3), (a, 10.0 * max(wn, a)), (1.0, 70.0), (a / 3.0, max(wn, a)), (a / 100.0, a),
                       (1.0, 100.0), self.k_values)
        self.log = np.array([True, True, False, True, True, True, False])
        p1 = self.factors.p1
        self._p1_zeros, self._p1_poles, self._p1_gain = p1.zeros, p1.poles, p1.gain
        self._ks_per_dc = ks_from_loop_dc_gain(self.factors, 1.0)

    def sign_for(self):
        """The loop sign: the one whose Nyquist range of Ks is not empty (DC sign of J = -1 on the maglev)."""
        j0 = self.factors.p2.dc_gain() if self.factors.p2.poles.size else 1.0
        return -int(np.sign(np.real(j0))) if np.isfinite(np.real(j0)) and np.real(j0) != 0 else 1

    def roots(self, v):
        g, w2, phi, wm, s1, ratio, k = v.T
        k = int(k[0])
        z2, p2 = _LeadLag._corners(phi, wm)
        p1 = s1 / ratio
        m = g.size
        zeros = np.concatenate([np.stack([-z2, -s1], axis=1), np.broadcast_to(self._p1_poles, (m, self._p1_poles.size))],
                               axis=1)
        poles = np.concatenate([np.stack([-p2, -p1], axis=1), np.repeat(-w2[:, None], k, axis=1),
                                np.broadcast_to(self._p1_zeros, (m, self._p1_zeros.size))], axis=1)
        ks = g * self._ks_per_dc
        # C = sign ks P1^-1 J11 J2 J3: high-frequency gain of each factor
        gain = self.sign_for() * ks / self._p1_gain * (p2 / z2) * (p1 / s1) * w2 ** k
        return zeros, poles, gain

    def design(self, v):
        g, w2, phi, wm, s1, ratio, k = v
        lead = lead_lag(phi, wm)
        return bmethod(self.plant, loop_dc_gain=g, omega2_rad_s=w2, k=int(k), static_error_lag=(s1, s1 / ratio),
                       leads=((lead.zero_rad_s, lead.pole_rad_s),), sign=self.sign_for())


class _MethodBIntegral(_MethodB):
    """Method B with an integral J11 (:mod:`maglab.design.bmethod_integral`) and two sections of eq. 4.36 (a lead,
    and a lag or second lead): ``J = sign Ks P2 (1 + s1/s) J2(phi1, w1) J2(phi2, w2) J3``."""

    names = ("loop_dc_gain", "integral_rad_s", "omega2_rad_s", "lead_phi_max_deg", "lead_omega_max_rad_s",
             "second_phi_max_deg", "second_omega_max_rad_s", "k")
    integer = ("k",)

    def __init__(self, plant, s):
        super().__init__(plant, s)
        a, wn = s.instability_rad_s, s.nyquist_rad_s
        self.bounds = ((1.0, 1e3), (a / 100.0, 3.0 * a), (a, 10.0 * max(wn, a)), (1.0, 70.0), (a / 3.0, max(wn, a)),
                       (-60.0, 70.0), (a / 10.0, 3.0 * max(wn, a)), self.k_values)
        self.log = np.array([True, True, True, False, True, False, True, False])

    def decode(self, x):
        v = super().decode(x)
        v[:, 5] = np.where(np.abs(v[:, 5]) < MIN_SECTION_PHASE_DEG, MIN_SECTION_PHASE_DEG, v[:, 5])
        return v

    def roots(self, v):
        g, s1, w2, phi, wm, phi2, wm2, k = v.T
        k = int(k[0])
        z2, p2 = _LeadLag._corners(phi, wm)
        z3, p3 = _LeadLag._corners(phi2, wm2)
        m = g.size
        zeros = np.concatenate([np.stack([-z2, -z3, -s1], axis=1),
                                np.broadcast_to(self._p1_poles, (m, self._p1_poles.size))], axis=1)
        poles = np.concatenate([np.stack([-p2, -p3, np.zeros_like(p2)], axis=1), np.repeat(-w2[:, None], k, axis=1),
                                np.broadcast_to(self._p1_zeros, (m, self._p1_zeros.size))], axis=1)
        gain = self.sign_for() * g * self._ks_per_dc / self._p1_gain * (p2 / z2) * (p3 / z3) * w2 ** k
        return zeros, poles, gain

    def design(self, v):
        g, s1, w2, phi, wm, phi2, wm2, k = v
        sections = tuple((x.zero_rad_s, x.pole_rad_s) for x in (lead_lag(phi, wm), lead_lag(phi2, wm2)))
        return bmethod_integral(self.plant, loop_dc_gain=g, integral_rad_s=s1, omega2_rad_s=w2, k=int(k),
                                leads=sections, sign=self.sign_for())


class _Prefiltered(_Family):
    """A family with a unit-DC-gain reference prefilter ``F(s) = (1 + s/wz)/((1 + s/wp1)(1 + s/wp2))`` (two degrees
    of freedom: F shapes the reference step; stability and margins are the loop's)."""

    def __init__(self, inner):
        super().__init__(inner.plant, inner.scales)
        self.inner, self.count = inner, len(inner.names)
        a, wn = inner.scales.instability_rad_s, inner.scales.nyquist_rad_s
        band = (a / 10.0, 10.0 * max(wn, a))
        self.names = inner.names + PREFILTER_NAMES
        self.integer = inner.integer
        self.bounds = tuple(inner.bounds) + (band, band, band)
        self.log = np.concatenate([inner.log, [True, True, True]])

    def decode(self, x):
        return np.concatenate([self.inner.decode(x[:, :self.count]), 10.0 ** x[:, self.count:]], axis=1)

    def roots(self, v):
        return self.inner.roots(v[:, :self.count])

    def prefilter_roots(self, v):
        wz, wp1, wp2 = v[:, self.count:].T
        return -wz[:, None], np.stack([-wp1, -wp2], axis=1), wp1 * wp2 / wz

    def design(self, v):
        inner = self.inner.design(v[:self.count])
        wz, wp1, wp2 = v[self.count:]
        prefilter = zpk([-wz], [-wp1, -wp2], wp1 * wp2 / wz)
        values = {"prefilter_zero_rad_s": float(wz), "prefilter_poles_rad_s": [float(wp1), float(wp2)]}
        return make_design(inner.name, inner.plant, inner.controller, {**inner.spec, **values},
                           {**inner.parameters, **values}, prefilter=prefilter.to_tf(), notes=inner.notes)


_FAMILIES = {"pd": _PD, "pid": _PID, "lead": _LeadLag, "bmethod": _MethodB, "bmethod-i": _MethodBIntegral,
             "bmethod-w": _MethodBIntegral}


# ------------------------------------------------------------------------------------------------- result
@dataclass(frozen=True)
class AutoDesign:
    """The outcome of :func:`auto_design`.

    ``design`` (continuous, its ``analysis`` the continuous loop's), ``sampled`` (the
    :class:`~maglab.discrete.loop.DiscreteLoopAnalysis` of the Tustin controller with the ZOH plant at
    ``specs.period_s``), ``meets`` and ``violations`` (on the sampled loop: dicts name, limit, value, excess),
    ``evaluated`` (candidates screened), ``gain_range`` (Method B: the Nyquist range of Ks of the chosen loop shape,
    :class:`~maglab.design.factor.GainRange`), ``poor_margins`` (sampled PM < 30 deg or Ms > 6 dB), ``twin`` (the
    judge's step metrics of the chosen design, None without a judge).
    """

    kind: str
    design: Design
    specs: Specs
    meets: bool
    violations: tuple
    sampled: object
    peak_voltage_per_mm_V: float
    evaluated: int
    seed: int
    bounds: dict
    scales: PlantScales
    poor_margins: bool
    gain_range: object = None
    notes: tuple = field(default=())
    twin: dict | None = None

    def to_dict(self):
        return {"kind": self.kind, "design": self.design.to_dict(), "specs": self.specs.to_dict(),
                "meets": self.meets, "violations": [dict(v) for v in self.violations],
                "continuous": None if self.design.analysis is None else self.design.analysis.to_dict(),
                "sampled": self.sampled.to_dict(), "peak_voltage_per_mm_V": self.peak_voltage_per_mm_V,
                "evaluated": self.evaluated, "seed": self.seed, "bounds": self.bounds, "scales": self.scales.to_dict(),
                "poor_margins": self.poor_margins,
                "gain_range": None if self.gain_range is None else self.gain_range.to_dict(),
                "notes": list(self.notes), "twin": self.twin}


def _exact_values(design, sampled, screen):
    """Measured values of a verified design: the exact sampled analysis, Cmax of the controller (Tustin keeps
    ||C||inf) and the peak |u| of a 1 mm step from the sampled closed loop's difference equation."""
    freq, step = sampled.frequency, sampled.step
    margins = [m.db for m in freq.gain_margins]
    lower = max([m for m in margins if m < 0], default=-np.inf)
    upper = min([m for m in margins if m >= 0], default=np.inf)
    c = design.controller
    f = None if design.prefilter is None else as_zpk(design.prefilter)
    raw = screen.evaluate(c.zeros[None, :], c.poles[None, :], np.array([c.gain]),
                          prefilter=None if f is None else (f.zeros[None, :], f.poles[None, :], np.array([f.gain])))
    cmax_db = design.analysis.controller.hinf_db if design.analysis is not None else float(raw["cmax_db"][0])
    pm = freq.phase_margin_deg
    return {"stable": np.array(sampled.stable), "continuous_stable": np.array(True),
            "spectral_radius": np.array(sampled.max_pole_magnitude),
            "settling_time_s": np.array(np.inf if step.settling_time_s is None else step.settling_time_s),
            "overshoot_pct": np.array(np.inf if step.overshoot_pct is None else step.overshoot_pct),
            "steady_state_error": np.array(np.inf if step.steady_state_error is None else abs(step.steady_state_error)),
            "cmax_db": np.array(cmax_db), "peak_voltage_per_mm_V": np.array(raw["peak_control_per_unit"][0] * 1e-3),
            "phase_margin_deg": np.array(np.nan if pm is None else pm),
            "gain_margin_db": np.array(min(-lower, upper)), "ms_db": np.array(freq.Ms_db)}


def _violations(specs, values):
    out = []
    for name, amount in excess(specs, values).items():
        if float(amount) > 0:
            key = next(k for n, k, _, _ in LIMITS if n == name)
            value = float(values[key])
            out.append({"name": name, "limit": getattr(specs, name), "value": value if np.isfinite(value) else None,
                        "excess": float(amount)})
    return tuple(out)


def _describe_violation(v):
    got = "undefined" if v["value"] is None else f"{v['value']:.4g}"
    return f"{v['name']} (limit {v['limit']:g}, got {got})"


def _check_specs(specs):
    if not isinstance(specs, Specs):
        raise DesignError(f"The 'specs' parameter of {OWNER} must be a maglab.design.specs.Specs. "
                          f"Got {type(specs).__name__} instead.")
    if specs.period_s is None:
        raise DesignError(f"The 'period_s' field of Specs must be given for {OWNER}: the specifications hold on the "
                          "sampled loop. Got None instead.")


def _start_coordinates(family, start, free, bounds):
    """The search coordinates of the ``start`` parameters (name -> value) on the ``free`` axes, inside ``bounds``."""
    unknown = sorted(set(start) - set(family.names))
    if unknown:
        raise DesignError(f"The 'start' parameter of {OWNER} has unknown names {', '.join(unknown)} (allowed: "
                          f"{', '.join(family.names)}).")
    x0 = []
    for i, (lo, hi) in zip(free, bounds):
        name = family.names[i]
        if name not in start:
            raise DesignError(f"The 'start' parameter of {OWNER} must give '{name}'. Got {sorted(start)} instead.")
        value = check_real(start[name], f"start.{name}", OWNER, DesignError)
        if family.log[i]:
            value = math.log10(check_real(value, f"start.{name}", OWNER, DesignError, minimum=0.0, strict_min=True))
        x0.append(min(max(value, lo), hi))
    return np.array(x0)


def _search(family, screen, specs, seed, progress, label, generations=GENERATIONS, start=None):
    """Differential evolution over each integer combination (the ``start`` point, name -> value, a member of every
    initial population); returns (x rows, costs) of every screened candidate."""
    free = [i for i, n in enumerate(family.names) if n not in family.integer]
    fixed = [i for i, n in enumerate(family.names) if n in family.integer]
    combos = [()] if not fixed else [(k,) for k in family.bounds[fixed[0]]]
    bounds = [family.search_bounds()[i] for i in free]
    x0 = None if start is None else _start_coordinates(family, start, free, bounds)
    settling_ref = specs.settling_time_s or 1.0
    seen_x, seen_cost = [], []

    for index, combo in enumerate(combos):
        def cost(x, combo=combo):
            x = np.atleast_2d(np.asarray(x, dtype=float).T)
            full = np.empty((x.shape[0], len(family.names)))
            full[:, free] = x
            for i, value in zip(fixed, combo):
                full[:, i] = value
            values = family.decode(full)
            raw = screen.evaluate(*family.roots(values), prefilter=family.prefilter_roots(values))
            c = _cost(specs, _screen_values(raw), settling_ref)
            seen_x.append(values)
            seen_cost.append(c)
            return c

        generation = [0]

        def callback(*_args, **_kwargs):
            generation[0] += 1
            if generation[0] % 10 == 0:
                progress(f"{label}: structure {index + 1}/{len(combos)}, generation {generation[0]}/{generations}")

        scipy.optimize.differential_evolution(
            cost, bounds, rng=np.random.default_rng(seed + index), maxiter=generations,
            popsize=POPULATION_PER_PARAMETER, tol=0.0, polish=False, vectorized=True, updating="deferred",
            init="sobol", callback=callback, x0=x0)
    return np.concatenate(seen_x), np.concatenate(seen_cost)


def _verify(family, x, plant, specs, screen):
    """(design, sampled analysis, exact values) of one candidate, or a rejection message (str)."""
    try:
        design = family.design(x)
    except DesignError as error:
        return str(error)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingRuleWarning)
        deq = discretize(design.controller, specs.period_s, method="tustin")
        reference = None if design.prefilter is None else discretize(design.prefilter, specs.period_s,
                                                                       method="tustin")
    try:
        sampled = analyze_discrete_loop(deq, plant, delay_samples=specs.delay_samples, band=specs.settling_band,
                                        sensor_bandwidth_Hz=specs.sensor_bandwidth_Hz, prefilter=reference)
    except (AnalysisError, DiscretizationError) as error:  # e.g. a mode too slow to settle in the horizon
        return str(error)
    if not sampled.stable:
        return sampled
    return design, sampled, _exact_values(design, sampled, screen)


def _judged_values(values, twin):
    """The sampled loop's values with the step metrics replaced by the twin's (None/missing: undefined)."""
    out = dict(values)
    for key in TWIN_STEP_LIMITS:
        if key in twin:
            out[key] = np.array(np.inf if twin[key] is None else twin[key], dtype=float)
    return out


def auto_design(kind, plant, specs, *, seed=0, progress=None, judge=None, prefilter=False,
                generations=GENERATIONS, start=None):
    """Search the parameters of designer ``kind`` on ``plant`` so that its sampled loop meets ``specs``.

    Parameters
    ----------
    kind : {"pd", "pid", "lead", "bmethod", "bmethod-i", "bmethod-w"}
        The designer: filtered PD, PID with derivative filter, lead + lag, generalized Method B, Method B with an
        integral J11 (zero static error, :mod:`maglab.design.bmethod_integral`), the same built in the w-plane
        on the sampled plant (:mod:`maglab.design.wplane`: the design's ``plant`` is then ``P_w``, its continuous
        analysis the sampled loop's in w, and its controller's Tustin map the discrete controller).
    plant : control.TransferFunction
        P(s), driver input (V) to gap (m) on a rig (negative high-frequency gain, one unstable pole), or any
        proper SISO plant.
    specs : Specs
        Limits on the sampled loop at ``specs.period_s`` with ``specs.delay_samples`` (whole or fractional) and
        the sensor lag ``specs.sensor_bandwidth_Hz``.
    seed : int
        Seed of the search (same seed, same result).
    progress : callable, optional
        ``progress(message)`` during the search.
    judge : callable, optional
        ``judge(designs) -> list of dicts`` (one per design, e.g. :func:`maglab.judge.twin_judge`): the step
        metrics of each design on the nonlinear twin (keys among ``settling_time_s``, ``overshoot_pct``,
        ``steady_state_error``; None = undefined). The best :data:`JUDGED_COUNT`
        verified candidates are judged and the final choice, ``meets`` and ``violations`` use the twin's step
        metrics with the sampled loop's margins.
    prefilter : bool
        Also search a unit-DC-gain reference prefilter ``F(s) = (1 + s/wz)/((1 + s/wp1)(1 + s/wp2))`` (the
        design's ``prefilter``; the step metrics are the prefiltered reference's, the margins the loop's). A loop
        around an unstable real pole p cannot step without overshoot through the error alone (the error's
        Laplace transform vanishes at p, so the error changes sign); F removes that limit.
    generations : int
        Generations of the differential evolution per structure (default :data:`GENERATIONS`).
    start : dict, optional
        A starting point, ``{name: value}`` over the search's non-integer names (``bounds`` of the result; e.g.
        ``loop_dc_gain``, ``omega2_rad_s``, ... for Method B): a member of every initial population (clipped into
        the bounds), so the best screened candidates are at least as good as the start.

    Returns
    -------
    AutoDesign
        The verified best design; ``meets`` False with its ``violations`` when no candidate meets the specs.
        DesignError when no verified candidate has a stable sampled loop (the message gives the best spectral
        radius found).
    """
    check_choice(kind, "kind", OWNER, ALL_KINDS, DesignError)
    seed = check_int(seed, "seed", OWNER, DesignError, minimum=0)
    _check_specs(specs)
    if judge is not None and not callable(judge):
        raise DesignError(f"The 'judge' parameter of {OWNER} must be callable or None. Got {judge!r} instead.")
    progress = progress or (lambda message: None)
    plant = as_tf(plant)
    period, delay = specs.period_s, specs.delay_samples
    design_plant = plant if kind not in W_PLANE_KINDS else w_plane_plant(plant, period, delay,
                                                                          specs.sensor_bandwidth_Hz)
    scales = plant_scales(design_plant, period)
    family = _FAMILIES[kind](design_plant, scales)
    if prefilter:
        family = _Prefiltered(family)
    horizon_s = max(5.0 * (specs.settling_time_s or 0.0), 40.0 / scales.instability_rad_s, 50 * period)
    screen = SampledScreen(plant, period, delay, band=specs.settling_band, horizon_s=horizon_s,
                           sensor_bandwidth_Hz=specs.sensor_bandwidth_Hz, continuous_plant=design_plant)
    progress(f"auto {kind}: searching {', '.join(family.names)} at T = {period * 1e3:g} ms")
    generations = check_int(generations, "generations", OWNER, DesignError, minimum=1, maximum=1000)
    if start is not None and not isinstance(start, dict):
        raise DesignError(f"The 'start' parameter of {OWNER} must be a dict of parameter values or None. "
                          f"Got {start!r} instead.")
    xs, costs = _search(family, screen, specs, seed, progress, f"auto {kind}", generations, start)
    order = np.argsort(costs, kind="stable")
    best_radius = float(np.min(np.where(costs >= 1e7, costs - 1e7, np.inf), initial=np.inf))
    wanted = JUDGED_COUNT if judge is not None else VERIFY_COUNT
    verified, tried, seen, rejected = [], 0, set(), []
    for i in order:
        key = tuple(np.round(xs[i], 9))
        if key in seen:
            continue
        seen.add(key)
        if tried >= VERIFY_MAX or (tried >= wanted and verified) or costs[i] >= 1e7:
            break
        tried += 1
        outcome = _verify(family, xs[i], plant, specs, screen)
        if isinstance(outcome, str):
            rejected.append(outcome)
        elif not isinstance(outcome, tuple):
            best_radius = min(best_radius, outcome.max_pole_magnitude)
        else:
            design, sampled, values = outcome
            verified.append([float(_cost(specs, values, specs.settling_time_s or 1.0)), design, sampled, values,
                             None])
    if not verified:
        raise DesignError(f"No {kind} design with a stable sampled loop at T = {period:g} s (delay {delay:g} "
                          f"samples) was found among {len(costs)} candidates; the best spectral radius found is "
                          f"{best_radius:.6g} (>= 1 is unstable)"
                          + (f"; {len(rejected)} candidates were rejected, e.g.: {rejected[0]}" if rejected else "")
                          + ".")
    if judge is not None:
        progress(f"auto {kind}: judging {len(verified)} verified candidates on the twin")
        for item, twin in zip(verified, judge([item[1] for item in verified])):
            item[3] = _judged_values(item[3], twin)
            item[4] = dict(twin)
            item[0] = float(_cost(specs, item[3], specs.settling_time_s or 1.0))
    _, design, sampled, values, twin = min(verified, key=lambda item: item[0])
    violations = _violations(specs, values)
    pm, ms = sampled.frequency.phase_margin_deg, sampled.frequency.Ms_db
    poor = pm is None or pm < POOR_PM_DEG or ms > POOR_MS_DB
    sensor = "ideal sensor" if specs.sensor_bandwidth_Hz is None else f"sensor {specs.sensor_bandwidth_Hz:g} Hz"
    notes = [f"searched {len(costs)} candidates (seed {seed}) on the sampled loop at T = {period:g} s, delay "
             f"{delay:g} samples, {sensor}, Tustin controller; verified {tried} exactly"]
    if judge is not None:
        notes.append(f"judged {len(verified)} verified candidates on the twin: step metrics are the twin's")
    if poor:
        notes.append(f"POOR SAMPLED MARGINS: PM {'none' if pm is None else f'{pm:.3g} deg'}, Ms {ms:.3g} dB "
                     f"(poor: PM < {POOR_PM_DEG:g} deg or Ms > {POOR_MS_DB:g} dB)")
    if violations:
        notes.append("does not meet the specs: " + ", ".join(map(_describe_violation, violations)))
    gain_range = None
    if kind == "bmethod":
        _, loop_shape, _, _ = bmethod_shape(plant, omega2_rad_s=design.parameters["omega2_rad_s"],
                                            k=design.parameters["k"],
                                            static_error_lag=tuple(design.parameters["static_error_lag"].values()),
                                            leads=[tuple(x.values()) for x in design.parameters["leads"]])
        gain_range = stabilizing_gain_range(loop_shape.scaled(design.parameters["sign"]))
        notes.append("Nyquist range of Ks (continuous loop shape): " + ", ".join(
            f"({lo:.4g}, {hi:.4g})" for lo, hi in gain_range.intervals))
    return AutoDesign(kind=kind, design=design, specs=specs, meets=not violations, violations=violations,
                      sampled=sampled, peak_voltage_per_mm_V=float(values["peak_voltage_per_mm_V"]),
                      evaluated=int(len(costs)), seed=seed, bounds=family.bounds_dict(), scales=scales,
                      poor_margins=bool(poor), gain_range=gain_range, notes=tuple(notes), twin=twin)
