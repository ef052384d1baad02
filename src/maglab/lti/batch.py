"""Batch evaluator: the metrics tuning uses, for N candidate designs at once, vectorized with NumPy.

A *design family* (see :class:`LoopBatch` and ``maglab.design.tune_families``) turns an ``(N, p)`` parameter array
into batched polynomial coefficients of the loop ``J`` or of the controller ``C`` around a fixed plant ``P``.
The metric definitions are those of docs/architecture.md ("Metric definitions"), shared with the single-design
analysis:

- closed-loop poles: eigenvalues of batched companion matrices (coefficients scaled by a per-row frequency);
- step responses of ``T = J/(1+J)`` and of the control signal ``u/r = C S`` in modal form
  ``y(t) = y_final + sum_i (r_i/lambda_i) exp(lambda_i t)``, sampled on a per-row time grid sized from the poles,
  then every crossing (settling, rise) refined by bisection and every peak by golden-section search on that exact
  expression; rows with nearly repeated poles (where residues lose precision) use the matrix exponential instead;
- ``J(jw)``, ``C(jw)`` on a per-row log grid spanning the rows' corner frequencies, then gain/phase crossings
  refined by bisection and the peaks of ``|S|``, ``|T|``, ``|C|`` by golden-section search (with the limits at
  ``w = 0`` and ``w -> inf``); the ``w = 0`` point counts as a phase crossing when ``J(0) < 0``, as in MATLAB.

Memory stays bounded: :func:`iter_evaluate` streams the candidates in chunks.
"""

from dataclasses import dataclass, fields

import numpy as np
import scipy.linalg

from maglab.errors import AnalysisError

_ROOT_ITERS = 16
_GOLDEN_ITERS = 22
_ENVELOPE_TOL = 1e-3          # the time grid ends where the modal envelope is below this fraction of |y_final|
_PEAK_TAIL_TOL = 2e-6         # ... and, to find small late overshoots, this (maglab.lti.step's tail: 1e-4 of 2 %)
_REPEATED_POLES_REL = 1e-6    # relative pole separation under which residues are not trusted
_POINTS_PER_DECADE = 24
_SAMPLES_PER_PERIOD = 20
_OVERSHOOT_FLOOR_PCT = 1e-9  # overshoots at or below this count as 0 (as maglab.lti.step_metrics)


@dataclass(frozen=True)
class LoopBatch:
    """Candidates of one structure: batched polynomial coefficients (highest power first), rows into the input.

    ``specifies`` is ``"loop"`` when ``num/den`` is the loop ``J`` (then ``C = J/P``) or ``"controller"`` when it
    is the controller ``C`` (then ``J = C P``). ``plant_num``/``plant_den`` are 1-D coefficient arrays of ``P``.
    """

    rows: np.ndarray
    num: np.ndarray
    den: np.ndarray
    specifies: str
    plant_num: np.ndarray
    plant_den: np.ndarray


METRIC_NAMES = (
    "stable", "final_value", "steady_state_error", "settling_time_2pct_s", "settling_time_5pct_s",
    "overshoot_pct", "rise_time_s", "peak_time_s", "peak_value", "phase_margin_deg", "gain_crossover_rad_per_s",
    "gain_margin_db", "gain_margin_lower_db", "gain_margin_upper_db", "ms", "mt", "cmax", "peak_control_per_unit",
)


@dataclass(frozen=True)
class BatchMetrics:
    """One array of length N per metric (NaN where undefined, e.g. step metrics of unstable loops).

    Margins: ``gain_margin_lower_db`` is the gain-reduction margin nearest 0 dB (< 0, ``-inf`` if none),
    ``gain_margin_upper_db`` the gain-increase margin nearest 0 dB (> 0, ``inf`` if none), ``gain_margin_db`` the
    one of them nearest 0 dB (MATLAB's ``margin``); ``phase_margin_deg`` the phase margin smallest in magnitude over
    all gain crossings (NaN if ``|J|`` never crosses 1), at ``gain_crossover_rad_per_s``. ``ms``, ``mt``, ``cmax`` are
    absolute peaks of ``|S|``, ``|T|``, ``|C|`` (not dB). ``peak_control_per_unit`` is ``max |u(t)|`` for a unit
    reference step (``inf`` if ``C S`` is improper). ``peak_time_s`` is NaN when ``y`` never exceeds ``y_final``.
    """

    stable: np.ndarray
    final_value: np.ndarray
    steady_state_error: np.ndarray
    settling_time_2pct_s: np.ndarray
    settling_time_5pct_s: np.ndarray
    overshoot_pct: np.ndarray
    rise_time_s: np.ndarray
    peak_time_s: np.ndarray
    peak_value: np.ndarray
    phase_margin_deg: np.ndarray
    gain_crossover_rad_per_s: np.ndarray
    gain_margin_db: np.ndarray
    gain_margin_lower_db: np.ndarray
    gain_margin_upper_db: np.ndarray
    ms: np.ndarray
    mt: np.ndarray
    cmax: np.ndarray
    peak_control_per_unit: np.ndarray

    def __len__(self):
        return len(self.stable)

    def row(self, index):
        """The metrics of one candidate as a dict of Python scalars."""
        return {f.name: getattr(self, f.name)[index].item() for f in fields(self)}

    def to_dict(self):
        """Dict of metric name -> list (the JSON form)."""
        return {f.name: getattr(self, f.name).tolist() for f in fields(self)}

    def take(self, index):
        """A BatchMetrics holding only the candidates selected by ``index`` (indices or mask)."""
        return BatchMetrics(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @staticmethod
    def concatenate(parts):
        """Join several BatchMetrics in order."""
        return BatchMetrics(**{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(BatchMetrics)})


# ----------------------------------------------------------------------------------------------- polynomials
def poly_mul(a, b):
    """Product of batched polynomials (last axis = coefficients, highest power first); 1-D inputs broadcast."""
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    rows = max(a.shape[0], b.shape[0])
    out = np.zeros((rows, a.shape[1] + b.shape[1] - 1))
    for j in range(b.shape[1]):
        out[:, j:j + a.shape[1]] += a * b[:, j:j + 1]
    return out


def poly_add(a, b):
    """Sum of batched polynomials of possibly different lengths (aligned at the constant term)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    width = max(a.shape[1], b.shape[1])
    return _pad(a, width) + _pad(b, width)


def _pad(p, width):
    return np.concatenate([np.zeros((p.shape[0], width - p.shape[1])), p], axis=1) if p.shape[1] < width else p


def _polyval(coef, s):
    """Evaluate polynomials ``coef`` (Q, L) at points ``s`` (Q, K) by Horner's rule."""
    acc = np.zeros(s.shape, dtype=np.result_type(s, coef))
    for i in range(coef.shape[1]):
        acc = acc * s + coef[:, i:i + 1]
    return acc


def _trim(p):
    """Drop leading columns that are zero in every row."""
    nonzero = np.flatnonzero(np.any(p != 0, axis=0))
    return p[:, nonzero[0]:] if nonzero.size else p[:, -1:]


def _roots(p):
    """Roots of each row of ``p`` (Q, n+1) with nonzero leading coefficients: (Q, n) complex."""
    n = p.shape[1] - 1
    if n == 0:
        return np.zeros((p.shape[0], 0), dtype=complex)
    mono = p / p[:, :1]
    with np.errstate(divide="ignore"):
        scale = np.abs(mono[:, -1]) ** (1.0 / n)
    scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
    scaled = mono[:, 1:] / scale[:, None] ** np.arange(1, n + 1)
    companion = np.zeros((p.shape[0], n, n))
    companion[:, 0, :] = -scaled
    companion[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(companion) * scale[:, None]


# -------------------------------------------------------------------------------------------- step responses
class _Modal:
    """Step response of num/den (den with nonzero leading coefficient, deg num <= deg den) in modal form."""

    def __init__(self, num, den, poles):
        num = _pad(num, den.shape[1])
        self.poles = poles
        diff = poles[:, :, None] - poles[:, None, :]
        n = poles.shape[1]
        diff[:, np.arange(n), np.arange(n)] = 1.0
        with np.errstate(divide="ignore", invalid="ignore"):  # poles at 0 only occur in rows not evaluated
            self.direct = num[:, 0] / den[:, 0]
            self.final = num[:, -1] / den[:, -1]
            residues = _polyval(num, poles) / (den[:, :1] * np.prod(diff, axis=2))
            self.coef = residues / poles
        off = np.where(np.eye(n, dtype=bool)[None], np.inf, np.abs(diff))
        self.repeated = np.min(off, axis=(1, 2), initial=np.inf) < _REPEATED_POLES_REL * (
            np.max(np.abs(poles), axis=1, initial=0.0) + 1e-300)

        # conjugate pairs (exact from LAPACK for real matrices) are summed as 2 Re(.) of their upper member
        weight = np.where(poles.imag > 0, 2.0, np.where(poles.imag == 0, 1.0, 0.0))
        order = np.argsort(-weight, axis=1, kind="stable")
        keep = int(np.max(np.sum(weight > 0, axis=1), initial=0))
        order = order[:, :keep]
        self._fold_poles = np.take_along_axis(poles, order, axis=1)
        self._fold_coef = np.take_along_axis(self.coef * weight, order, axis=1)

    def value(self, rows, t):
        acc = np.zeros(t.shape)
        poles, coef = self._fold_poles[rows], self._fold_coef[rows]
        for i in range(poles.shape[1]):
            acc += (coef[:, i, None] * np.exp(poles[:, i, None] * t)).real
        return self.final[rows, None] + acc


class _Expm:
    """Step response of num/den through the matrix exponential (for rows with nearly repeated poles)."""

    def __init__(self, num, den):
        den = den / den[:, :1]
        num = _pad(num / 1.0, den.shape[1]) / 1.0
        n = den.shape[1] - 1
        self.direct = num[:, 0].copy()
        self.c = (num - self.direct[:, None] * den)[:, 1:][:, ::-1]
        self.aug = np.zeros((den.shape[0], n + 1, n + 1))
        self.aug[:, n - 1, :n] = -den[:, 1:][:, ::-1]
        self.aug[:, np.arange(n - 1), np.arange(1, n)] = 1.0
        self.aug[:, n - 1, n] = 1.0

    def value(self, rows, t):
        phi = scipy.linalg.expm(self.aug[rows][:, None] * t[:, :, None, None])
        return np.einsum("qi,qki->qk", self.c[rows], phi[..., :-1, -1]) + self.direct[rows, None]


class _Response:
    """Unit-step response of batched num/den: modal form, with the matrix exponential for repeated poles."""

    def __init__(self, num, den, poles):
        modal = _Modal(num, den, poles)
        self.final, self.direct, self.poles, self.coef = modal.final, modal.direct, poles, modal.coef
        self._modal, self._expm_rows = modal, np.flatnonzero(modal.repeated)
        self._expm = _Expm(num[self._expm_rows], den[self._expm_rows]) if self._expm_rows.size else None

    def value(self, rows, t):
        out = self._modal.value(rows, t)
        if self._expm is not None:
            hit = np.isin(rows, self._expm_rows)
            if hit.any():
                local = np.searchsorted(self._expm_rows, rows[hit])
                out[hit] = self._expm.value(local, t[hit])
        return out

    def grids(self, rows, scale, tol=_ENVELOPE_TOL):
        """Yield ``(positions, t)``: per-row time grids ``t`` for ``rows[positions]``, bucketed by size.

        A grid ends where the modal envelope is below ``tol * scale``; it is the union of a uniform grid
        resolving the long-lived modes and a log grid (from 1/20 of the fastest time constant) resolving the short-lived ones, both
        with ``_SAMPLES_PER_PERIOD`` samples per period of every mode that is significant (> 0.2 % of ``scale``).
        """
        amp, sigma, poles = np.abs(self.coef[rows]), self.poles[rows].real, self.poles[rows]
        target = tol * scale
        t_end = np.zeros(len(rows))
        for _ in range(60):  # Newton on log(envelope/target): convex and decreasing, so it converges monotonically
            env = np.exp(sigma * t_end[:, None]) * amp
            total = env.sum(axis=1)
            step = (np.log(total) - np.log(target)) / ((env * sigma).sum(axis=1) / total)
            t_end = np.maximum(t_end - np.where(total > target, step, 0.0), 0.0)
        t_end = np.maximum(t_end, 3.0 / np.min(-sigma, axis=1))
        with np.errstate(divide="ignore"):
            life = np.clip(np.log(amp / (2e-3 * scale[:, None])) / -sigma, 0.0, t_end[:, None])
        cycles = life * np.abs(poles.imag) / (2 * np.pi)
        long_lived = life >= 0.25 * t_end[:, None]
        n_uniform = _SAMPLES_PER_PERIOD * np.max(np.where(long_lived, cycles * t_end[:, None] / np.maximum(
            life, 1e-300), 0.0), axis=1)
        per_decade = 2.3 * _SAMPLES_PER_PERIOD * np.max(np.where(long_lived, 0.0, cycles), axis=1)
        n_uniform = 2 ** np.ceil(np.log2(np.clip(n_uniform, 48, 4096))).astype(int)
        per_decade = 2 ** np.ceil(np.log2(np.clip(per_decade, 8, 512))).astype(int)
        # the log grid starts a twentieth of the fastest time constant in
        decades = np.ceil(np.clip(np.log10(t_end * np.max(np.abs(poles), axis=1) * 20.0), 1.0, 12.0)).astype(int)
        keys = (n_uniform * 1024 + per_decade) * 16 + decades
        for key in np.unique(keys):
            positions = np.flatnonzero(keys == key)
            dec, n_u, n_d = key % 16, key // 16 // 1024, key // 16 % 1024
            unit = np.unique(np.concatenate([np.linspace(0.0, 1.0, n_u + 1), np.logspace(-dec, 0, dec * n_d + 1)]))
            yield positions, t_end[positions, None] * unit[None, :]


def _bisect(fun, lo, hi, f_lo):
    """Vectorized root of ``fun`` in brackets [lo, hi] (``f_lo`` = fun(lo), of the other sign than fun(hi)).

    Illinois (modified regula falsi): stays inside the bracket and converges superlinearly.
    """
    f_hi = fun(hi)
    x = 0.5 * (lo + hi)
    side = np.zeros(lo.shape)
    for _ in range(_ROOT_ITERS):
        with np.errstate(invalid="ignore", divide="ignore"):
            x = np.where(f_hi != f_lo, (lo * f_hi - hi * f_lo) / (f_hi - f_lo), 0.5 * (lo + hi))
        x = np.where(np.isfinite(x) & (x >= np.minimum(lo, hi)) & (x <= np.maximum(lo, hi)), x, 0.5 * (lo + hi))
        f_x = fun(x)
        left = np.sign(f_x) == np.sign(f_lo)
        f_hi = np.where(left & (side == 1), 0.5 * f_hi, f_hi)
        f_lo = np.where(~left & (side == -1), 0.5 * f_lo, f_lo)
        lo, f_lo = np.where(left, x, lo), np.where(left, f_x, f_lo)
        hi, f_hi = np.where(left, hi, x), np.where(left, f_hi, f_x)
        side = np.where(left, 1, -1)
    return x


def _golden_max(fun, lo, hi):
    """Vectorized golden-section search for the maximum of ``fun`` on [lo, hi]; returns (x, value)."""
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = lo.copy(), hi.copy()
    x1, x2 = b - ratio * (b - a), a + ratio * (b - a)
    f1, f2 = fun(x1), fun(x2)
    for _ in range(_GOLDEN_ITERS):
        right = f2 > f1
        a, b = np.where(right, x1, a), np.where(right, b, x2)
        x1_new = np.where(right, x2, b - ratio * (b - a))
        x2_new = np.where(right, a + ratio * (b - a), x1)
        f_new = fun(np.where(right, x2_new, x1_new))
        f1, f2 = np.where(right, f2, f_new), np.where(right, f_new, f1)
        x1, x2 = x1_new, x2_new
    best = f1 >= f2
    return np.where(best, x1, x2), np.where(best, f1, f2)


def _refine_peak(fun, grid, values):
    """Location and value of the maximum of each row: the best sample, refined between its neighbours."""
    rows = np.arange(grid.shape[0])
    i = np.argmax(values, axis=1)
    lo, hi = grid[rows, np.maximum(i - 1, 0)], grid[rows, np.minimum(i + 1, grid.shape[1] - 1)]
    x, f = _golden_max(fun, lo, hi)
    better = f > values[rows, i]
    return np.where(better, x, grid[rows, i]), np.where(better, f, values[rows, i])


def _first_crossing(resp, rows, t, y, level):
    """First time y (signed, rising) reaches ``level`` (per row); NaN if never on the grid."""
    above = y >= level[:, None]
    i = np.argmax(above, axis=1)
    ok = above[np.arange(len(rows)), i]
    out = np.full(len(rows), np.nan)
    at_start = ok & (i == 0)
    out[at_start] = 0.0
    sel = np.flatnonzero(ok & (i > 0))
    if sel.size:
        r, k = rows[sel], i[sel]
        sign = np.sign(resp.final[r])
        fun = lambda x: sign * resp.value(r, x[:, None])[:, 0] - level[sel]  # noqa: E731
        lo = t[sel, k - 1]
        out[sel] = _bisect(fun, lo, t[sel, k], fun(lo))
    return out


def _settling(resp, rows, t, err, band):
    """Last time |y - y_final| exceeds ``band * |y_final|`` (per row)."""
    tol = band * np.abs(resp.final[rows])
    outside = np.abs(err) > tol[:, None]
    last = outside.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    any_out = outside.any(axis=1)
    out = np.zeros(len(rows))
    sel = np.flatnonzero(any_out & (last < t.shape[1] - 1))
    if sel.size:
        r, k = rows[sel], last[sel]
        fun = lambda x: np.abs(resp.value(r, x[:, None])[:, 0] - resp.final[r]) - tol[sel]  # noqa: E731
        lo = t[sel, k]
        out[sel] = _bisect(fun, lo, t[sel, k + 1], fun(lo))
    out[any_out & (last == t.shape[1] - 1)] = np.nan
    return out


def _step_metrics(resp, stable):
    """Step metrics of the stable rows of ``resp`` (a dict of arrays, NaN elsewhere)."""
    out = {name: np.full(len(stable), np.nan) for name in (
        "settling_time_2pct_s", "settling_time_5pct_s", "overshoot_pct", "rise_time_s", "peak_time_s", "peak_value")}
    rows_all = np.flatnonzero(stable & (resp.final != 0) & np.isfinite(resp.final))
    for positions, t in resp.grids(rows_all, np.abs(resp.final[rows_all])):
        rows = rows_all[positions]
        final = resp.final[rows]
        y = resp.value(rows, t)
        err = y - final[:, None]
        out["settling_time_2pct_s"][rows] = _settling(resp, rows, t, err, 0.02)
        out["settling_time_5pct_s"][rows] = _settling(resp, rows, t, err, 0.05)
        sign = np.sign(final)
        signed = y * sign[:, None]
        t10 = _first_crossing(resp, rows, t, signed, 0.1 * np.abs(final))
        t90 = _first_crossing(resp, rows, t, signed, 0.9 * np.abs(final))
        out["rise_time_s"][rows] = t90 - t10
        t_peak, y_peak = _refine_peak(lambda x: sign * resp.value(rows, x[:, None])[:, 0], t, signed)
        late = np.flatnonzero(y_peak - np.abs(final) < _ENVELOPE_TOL * np.abs(final))
        for sub, t_long in resp.grids(rows[late], np.abs(final[late]), _PEAK_TAIL_TOL):
            r, s = rows[late[sub]], sign[late[sub]]
            tp, yp = _refine_peak(lambda x: s * resp.value(r, x[:, None])[:, 0], t_long,
                                  s[:, None] * resp.value(r, t_long))
            better = yp > y_peak[late[sub]]
            t_peak[late[sub]] = np.where(better, tp, t_peak[late[sub]])
            y_peak[late[sub]] = np.where(better, yp, y_peak[late[sub]])
        overshoot = 100.0 * (y_peak - np.abs(final)) / np.abs(final)
        exceeds = overshoot > _OVERSHOOT_FLOOR_PCT
        out["overshoot_pct"][rows] = np.where(exceeds, overshoot, 0.0)
        out["peak_time_s"][rows] = np.where(exceeds, t_peak, np.nan)
        out["peak_value"][rows] = np.where(exceeds, y_peak, np.abs(final)) * sign
    return out


def _peak_abs(resp, rows_all):
    """max |u(t)| over t >= 0 for ``rows_all`` (stable responses), in that order."""
    out = np.zeros(len(rows_all))
    limits_all = np.maximum(np.abs(resp.final[rows_all]), np.abs(resp.direct[rows_all]))
    scale = np.maximum(limits_all, np.abs(resp.coef[rows_all]).sum(axis=1))
    for positions, t in resp.grids(rows_all, scale):
        rows = rows_all[positions]
        _, peak = _refine_peak(lambda x: np.abs(resp.value(rows, x[:, None])[:, 0]), t, np.abs(resp.value(rows, t)))
        out[positions] = np.maximum(peak, limits_all[positions])
    return out


# -------------------------------------------------------------------------------------------- frequency side
def _degree(p):
    """Effective degree of each row (-1 for the zero polynomial)."""
    nonzero = p != 0
    return np.where(nonzero.any(axis=1), p.shape[1] - 1 - np.argmax(nonzero, axis=1), -1)


def _lead_ratio(num, den):
    """F(inf) per row: ratio of leading coefficients when deg num == deg den, 0 when lower, inf when higher."""
    dn, dd = _degree(num), _degree(den)
    rows = np.arange(num.shape[0])
    lead = num[rows, num.shape[1] - 1 - np.maximum(dn, 0)] / den[rows, den.shape[1] - 1 - np.maximum(dd, 0)]
    return np.where(dn > dd, np.inf, np.where(dn == dd, lead, 0.0))


def _corner_range(polys):
    """Per-row (low, high) corner frequencies estimated from coefficient ratios of the given polynomials."""
    low = np.full(polys[0].shape[0], np.inf)
    high = np.zeros(polys[0].shape[0])
    for p in polys:
        mag = np.abs(p)
        for i in range(p.shape[1]):
            for j in range(i + 1, p.shape[1]):
                ok = (mag[:, i] > 0) & (mag[:, j] > 0)
                with np.errstate(divide="ignore", invalid="ignore"):
                    corner = np.where(ok, (mag[:, j] / mag[:, i]) ** (1.0 / (j - i)), np.nan)
                low, high = np.fmin(low, corner), np.fmax(high, corner)
    return np.where(np.isfinite(low), low, 1.0), np.where(high > 0, high, 1.0)


class _Frequency:
    """J(jw) and C(jw) of a batch at per-row frequencies."""

    def __init__(self, num, den, specifies, plant_num, plant_den):
        self.num, self.den, self.loop_given = num, den, specifies == "loop"
        self.pn, self.pd = plant_num[None, :], plant_den[None, :]

    def loop_controller(self, rows, w):
        s = 1j * w
        given = _polyval(self.num[rows], s) / _polyval(self.den[rows], s)
        plant = _polyval(self.pn, s) / _polyval(self.pd, s)
        return (given, given / plant) if self.loop_given else (given * plant, given)

    def loop(self, rows, w):
        return self.loop_controller(rows, w)[0]


def _s_mag(v):
    """|1/(1+J)|, 0 where J is infinite."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isinf(v), 0.0, 1.0 / np.abs(1.0 + v))


def _t_mag(v):
    """|J/(1+J)|, 1 where J is infinite."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isinf(v), 1.0, np.abs(v / (1.0 + v)))


def _frequency_metrics(freq, jn, jd, cn, cd, cl_poles):
    """Margins, crossover, Ms, Mt, Cmax for all rows of a batch (dict of arrays)."""
    m = jn.shape[0]
    rows_all = np.arange(m)
    low, high = _corner_range([jn, jd, cn, cd])
    mags = np.abs(cl_poles)
    low = np.fmin(low, np.min(np.where(mags > 0, mags, np.inf), axis=1, initial=np.inf))
    high = np.fmax(high, np.max(mags, axis=1, initial=0.0))
    log_lo, log_hi = np.log(low) - 2 * np.log(10.0), np.log(high) + 2 * np.log(10.0)
    k = int(np.ceil(_POINTS_PER_DECADE * np.max(log_hi - log_lo) / np.log(10.0))) + 1
    x = log_lo[:, None] + (log_hi - log_lo)[:, None] * np.linspace(0.0, 1.0, k)[None, :]
    loop, ctrl = freq.loop_controller(rows_all, np.exp(x))
    out = {}

    # gain crossings |J| = 1 -> phase margins (the one smallest in magnitude, as maglab.lti)
    g = np.log(np.abs(loop))
    r, c = np.nonzero((np.sign(g[:, :-1]) != np.sign(g[:, 1:])) & np.isfinite(g[:, :-1]) & np.isfinite(g[:, 1:]))
    fun = lambda xx: np.log(np.abs(freq.loop(r, np.exp(xx)[:, None])[:, 0]))  # noqa: E731
    xc = _bisect(fun, x[r, c], x[r, c + 1], g[r, c])
    pm = np.degrees(np.angle(-freq.loop(r, np.exp(xc)[:, None])[:, 0]))
    pm_abs = np.full(m, np.inf)
    np.minimum.at(pm_abs, r, np.abs(pm))
    pm_row, wc_row = np.full(m, np.nan), np.full(m, np.nan)
    hit = np.abs(pm) == pm_abs[r]
    pm_row[r[hit]], wc_row[r[hit]] = pm[hit], np.exp(xc[hit])
    out["phase_margin_deg"] = pm_row
    out["gain_crossover_rad_per_s"] = wc_row

    # phase crossings of the negative real axis (including w = 0 when J(0) < 0) -> gain margins
    h = loop.imag / np.abs(loop)
    neg = loop.real < 0
    r, c = np.nonzero((np.sign(h[:, :-1]) != np.sign(h[:, 1:])) & (neg[:, :-1] | neg[:, 1:]))
    fun = lambda xx: (lambda v: v.imag / np.abs(v))(freq.loop(r, np.exp(xx)[:, None])[:, 0])  # noqa: E731
    xp = _bisect(fun, x[r, c], x[r, c + 1], h[r, c])
    at = freq.loop(r, np.exp(xp)[:, None])[:, 0]
    keep = at.real < 0
    r, margins = r[keep], -20.0 * np.log10(np.abs(at[keep]))
    with np.errstate(divide="ignore", invalid="ignore"):
        j0 = jn[:, -1] / jd[:, -1]
    dc = np.flatnonzero(np.isfinite(j0) & (j0 < 0))
    r = np.concatenate([r, dc])
    margins = np.concatenate([margins, -20.0 * np.log10(-j0[dc])])
    lower, upper = np.full(m, -np.inf), np.full(m, np.inf)
    np.maximum.at(lower, r[margins < 0], margins[margins < 0])
    np.minimum.at(upper, r[margins >= 0], margins[margins >= 0])
    out["gain_margin_lower_db"], out["gain_margin_upper_db"] = lower, upper
    nearest = np.where(-lower <= upper, lower, upper)
    out["gain_margin_db"] = np.where(np.isfinite(nearest), nearest, np.nan)

    # peaks of |S|, |T|, |C|, with their limits at w = 0 and w -> inf
    with np.errstate(divide="ignore", invalid="ignore"):
        j_ends = (jn[:, -1] / jd[:, -1], _lead_ratio(jn, jd))
        c_ends = np.fmax(np.nan_to_num(np.abs(cn[:, -1] / cd[:, -1]), nan=0.0, posinf=np.inf),
                         np.nan_to_num(np.abs(_lead_ratio(cn, cd)), nan=0.0, posinf=np.inf))
    s_abs = 1.0 / np.abs(1.0 + loop)
    for name, values, mag, plain in (("ms", s_abs, _s_mag, lambda v: 1.0 / np.abs(1.0 + v)),
                                     ("mt", s_abs * np.abs(loop), _t_mag, lambda v: np.abs(v / (1.0 + v)))):
        fun = lambda xx, f=plain: f(freq.loop(rows_all, np.exp(xx)[:, None])[:, 0])  # noqa: E731
        _, peak = _refine_peak(fun, x, values)
        out[name] = np.fmax(peak, np.fmax(mag(j_ends[0]), mag(j_ends[1])))
    fun = lambda xx: np.abs(freq.loop_controller(rows_all, np.exp(xx)[:, None])[1][:, 0])  # noqa: E731
    _, peak = _refine_peak(fun, x, np.abs(ctrl))
    out["cmax"] = np.fmax(peak, c_ends)
    return out


# ------------------------------------------------------------------------------------------------ evaluation
def _proper_part(num, width):
    """``num`` cut to ``width`` columns, and the rows whose dropped leading coefficients are not zero (improper)."""
    extra = num.shape[1] - width
    if extra <= 0:
        return num, np.zeros(num.shape[0], dtype=bool)
    return num[:, extra:], np.any(num[:, :extra] != 0, axis=1)


def evaluate_batch(batch):
    """All metrics (a dict name -> array) for the rows of one :class:`LoopBatch`, in its row order."""
    if batch.specifies not in ("loop", "controller"):
        raise AnalysisError(f"LoopBatch.specifies must be 'loop' or 'controller'. Got {batch.specifies!r} instead.")
    pn = np.atleast_2d(np.asarray(batch.plant_num, dtype=float))
    pd = np.atleast_2d(np.asarray(batch.plant_den, dtype=float))
    num, den = np.atleast_2d(np.asarray(batch.num, dtype=float)), np.atleast_2d(np.asarray(batch.den, dtype=float))
    if batch.specifies == "loop":
        jn, jd, cn, cd = num, den, poly_mul(num, pd), poly_mul(den, pn)
        u_num = cn  # u/r = C S = T/P = Nj Dp / ((Dj + Nj) Np)
    else:
        jn, jd, cn, cd = poly_mul(num, pn), poly_mul(den, pd), num, den
        u_num = poly_mul(num, pd)  # u/r = Nc Dp / (Dc Dp + Nc Np)
    plant_zeros = np.roots(_trim(pn)[0])
    dcl = poly_add(jd, jn)
    m = num.shape[0]
    res = {name: np.full(m, np.nan) for name in METRIC_NAMES}
    res["stable"] = np.zeros(m, dtype=bool)
    lead = np.argmax(dcl != 0, axis=1)
    for start in np.unique(lead):
        sel = np.flatnonzero((lead == start) & dcl.any(axis=1))
        d = dcl[sel, start:]
        if sel.size == 0 or d.shape[1] < 2:
            continue  # static or ill-posed loops (1 + J identically constant) are not evaluated
        t_num, improper = _proper_part(jn[sel], d.shape[1])
        poles = _roots(d)
        stable = np.all(poles.real < 0, axis=1) & ~improper
        resp = _Response(t_num, d, poles)
        res["stable"][sel] = stable
        res["final_value"][sel] = np.where(improper, np.nan, resp.final)
        res["steady_state_error"][sel] = 1.0 - res["final_value"][sel]
        for name, values in _step_metrics(resp, stable).items():
            res[name][sel] = values
        if batch.specifies == "loop":
            den_u = poly_mul(d, pn)
            poles_u = np.concatenate([poles, np.broadcast_to(plant_zeros, (sel.size, plant_zeros.size))], axis=1)
        else:
            den_u, poles_u = d, poles
        num_u, improper_u = _proper_part(u_num[sel], den_u.shape[1])
        peak = np.where(stable, np.inf, np.nan)
        ok = np.flatnonzero(stable & ~improper_u & np.all(poles_u.real < 0, axis=1))
        if ok.size:
            peak[ok] = _peak_abs(_Response(num_u, den_u, poles_u), ok)
        res["peak_control_per_unit"][sel] = peak
        freq = _Frequency(num[sel], den[sel], batch.specifies, pn[0], pd[0])
        for name, values in _frequency_metrics(freq, jn[sel], jd[sel], cn[sel], cd[sel], poles).items():
            res[name][sel] = values
    return res


def iter_evaluate(family, params, chunk_size=1024):
    """Yield ``(start, BatchMetrics)`` for consecutive chunks of ``params`` (N, p): memory bounded by the chunk."""
    params = family.check(params)
    for start in range(0, params.shape[0], chunk_size):
        chunk = params[start:start + chunk_size]
        res = {name: np.full(chunk.shape[0], np.nan) for name in METRIC_NAMES}
        res["stable"] = np.zeros(chunk.shape[0], dtype=bool)
        for batch in family.loop_batches(chunk):
            for name, values in evaluate_batch(batch).items():
                res[name][batch.rows] = values
        yield start, BatchMetrics(**res)


def evaluate(family, params, chunk_size=1024, progress=None):
    """Metrics of every candidate row of ``params`` for ``family``; ``progress(done, total)`` after each chunk."""
    parts = []
    total = np.shape(params)[0]
    for start, metrics in iter_evaluate(family, params, chunk_size):
        parts.append(metrics)
        if progress is not None:
            progress(start + len(metrics), total)
    if not parts:
        return BatchMetrics(**{name: np.zeros(0, dtype=bool if name == "stable" else float) for name in METRIC_NAMES})
    return BatchMetrics.concatenate(parts)
