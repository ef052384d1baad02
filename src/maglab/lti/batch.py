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

_BISECT_ITERS = 44
_GOLDEN_ITERS = 44
_ENVELOPE_TOL = 1e-4          # the time grid ends where the modal envelope is below this fraction of |y_final|
_REPEATED_POLES_REL = 1e-6    # relative pole separation under which residues are not trusted
_POINTS_PER_DECADE = 30
_SAMPLES_PER_PERIOD = 20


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
    one of them nearest 0 dB (MATLAB's ``margin``); ``phase_margin_deg`` the smallest phase margin over all gain
    crossings (NaN if ``|J|`` never crosses 1), at ``gain_crossover_rad_per_s``. ``ms``, ``mt``, ``cmax`` are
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
        self.direct = num[:, 0] / den[:, 0]
        self.final = num[:, -1] / den[:, -1]
        diff = poles[:, :, None] - poles[:, None, :]
        n = poles.shape[1]
        diff[:, np.arange(n), np.arange(n)] = 1.0
        residues = _polyval(num, poles) / (den[:, :1] * np.prod(diff, axis=2))
        self.coef = residues / poles
        off = np.abs(diff) + np.eye(n)[None] * np.inf
        self.repeated = np.min(off, axis=(1, 2), initial=np.inf) < _REPEATED_POLES_REL * (
            np.max(np.abs(poles), axis=1, initial=0.0) + 1e-300)

    def value(self, rows, t):
        acc = np.zeros(t.shape)
        for i in range(self.poles.shape[1]):
            acc += (self.coef[rows, i, None] * np.exp(self.poles[rows, i, None] * t)).real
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

    def grid(self, scale):
        """Per-row time grids (M, K) reaching where the modal envelope is below ``_ENVELOPE_TOL * scale``."""
        amp, sigma = np.abs(self.coef), self.poles.real
        target = _ENVELOPE_TOL * scale
        t_end = np.zeros(len(scale))
        for _ in range(60):  # Newton on log(envelope) - log(target): convex and decreasing, so monotone
            env = np.exp(sigma * t_end[:, None]) * amp
            total = env.sum(axis=1)
            step = (np.log(total) - np.log(target)) / ((env * sigma).sum(axis=1) / total)
            t_end = np.maximum(t_end - np.where(total > target, step, 0.0), 0.0)
        t_end = np.maximum(t_end, 3.0 / np.min(-sigma, axis=1))
        significant = amp * np.exp(sigma * 0.25 * t_end[:, None]) > 2e-3 * scale[:, None]
        periods = np.where(significant, t_end[:, None] * np.abs(self.poles.imag) / (2 * np.pi), 0.0)
        n_uniform = int(np.clip(_SAMPLES_PER_PERIOD * periods.max(initial=0.0), 300, 5000))
        unit = np.unique(np.concatenate([np.linspace(0.0, 1.0, n_uniform), np.logspace(-5, 0, 150)]))
        return t_end[:, None] * unit[None, :]


def _bisect(fun, lo, hi, f_lo):
    """Vectorized bisection of ``fun`` on brackets [lo, hi] whose left values ``f_lo`` have the other sign."""
    for _ in range(_BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        f_mid = fun(mid)
        left = np.sign(f_mid) == np.sign(f_lo)
        lo, f_lo, hi = np.where(left, mid, lo), np.where(left, f_mid, f_lo), np.where(left, hi, mid)
    return 0.5 * (lo + hi)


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
    m = len(stable)
    out = {name: np.full(m, np.nan) for name in ("settling_time_2pct_s", "settling_time_5pct_s", "overshoot_pct",
                                                  "rise_time_s", "peak_time_s", "peak_value")}
    rows = np.flatnonzero(stable & (resp.final != 0) & np.isfinite(resp.final))
    if rows.size == 0:
        return out
    final = resp.final[rows]
    t = resp.grid(np.abs(final))[...]
    t_rows = t
    y = resp.value(rows, t_rows)
    err = y - final[:, None]
    out["settling_time_2pct_s"][rows] = _settling(resp, rows, t_rows, err, 0.02)
    out["settling_time_5pct_s"][rows] = _settling(resp, rows, t_rows, err, 0.05)
    sign = np.sign(final)
    signed = y * sign[:, None]
    t10 = _first_crossing(resp, rows, t_rows, signed, 0.1 * np.abs(final))
    t90 = _first_crossing(resp, rows, t_rows, signed, 0.9 * np.abs(final))
    out["rise_time_s"][rows] = t90 - t10
    fun = lambda x: sign * resp.value(rows, x[:, None])[:, 0]  # noqa: E731
    t_peak, y_peak = _refine_peak(fun, t_rows, signed)
    overshoot = 100.0 * (y_peak - np.abs(final)) / np.abs(final)
    exceeds = overshoot > 0
    out["overshoot_pct"][rows] = np.where(exceeds, overshoot, 0.0)
    out["peak_time_s"][rows] = np.where(exceeds, t_peak, np.nan)
    out["peak_value"][rows] = np.where(exceeds, y_peak, np.abs(final)) * sign
    return out


def _peak_abs(resp, stable):
    """max |u(t)| over t >= 0 for the stable rows (NaN elsewhere)."""
    out = np.full(len(stable), np.nan)
    rows = np.flatnonzero(stable)
    if rows.size == 0:
        return out
    limits = np.maximum(np.abs(resp.final[rows]), np.abs(resp.direct[rows]))
    scale = np.maximum(limits, np.abs(resp.coef[rows]).sum(axis=1))
    t = resp.grid(np.full(len(resp.final), 1.0) * np.maximum(
        np.abs(resp.final), np.abs(resp.coef).sum(axis=1)))[rows]
    fun = lambda x: np.abs(resp.value(rows, x[:, None])[:, 0])  # noqa: E731
    _, peak = _refine_peak(fun, t, np.abs(resp.value(rows, t)))
    out[rows] = np.maximum(peak, limits)
    del scale
    return out
