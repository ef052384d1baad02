"""Batch evaluator: the metrics tuning uses, for N candidate designs at once (NumPy + numba kernels).

A *design family* (see :class:`LoopBatch` and ``maglab.design.tune_families``) turns an ``(N, p)`` parameter array
into batched polynomial coefficients of the loop ``J`` or of the controller ``C`` around a fixed plant ``P``.
The metric definitions are those of docs/architecture.md ("Metric definitions"), shared with the single-design
analysis (``tests/test_batch_vs_lti.py`` compares the numbers):

- closed-loop poles: eigenvalues of batched companion matrices (coefficients scaled by a per-row frequency);
- step responses of ``T = J/(1+J)`` and of the control signal ``u/r = C S`` in modal form
  ``y(t) = y_final + sum_i (r_i/lambda_i) exp(lambda_i t)``, sampled on a per-row time grid sized from the poles,
  then every crossing (settling, rise) refined by the Illinois method and every peak (and every sampled near-
  excursion out of a settling band) by Brent's bounded search on that exact expression; rows with nearly repeated
  poles (where residues lose precision) are handed one by one to ``maglab.lti.step``;
- ``J(jw)``, ``C(jw)`` on a per-row log grid spanning the rows' corner frequencies, then gain/phase crossings
  refined the same way and the peaks of ``|S|``, ``|T|``, ``|C|`` by Brent's bounded search (with the limits at
  ``w = 0`` and ``w -> inf``); the ``w = 0`` point counts as a phase crossing when ``J(0) < 0``, as in MATLAB.

Memory stays bounded: :func:`iter_evaluate` streams the candidates in chunks.
"""

from dataclasses import dataclass, fields

import numpy as np

from maglab.errors import AnalysisError
from maglab.lti.batch_kernels import abs_peak_kernel, frequency_kernel, step_kernel
from maglab.lti.step import step_metrics, step_peak_abs
from maglab.lti.zpk import zpk

_REPEATED_POLES_REL = 1e-6    # relative pole separation under which residues are not trusted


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
        return BatchMetrics(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                               for f in fields(BatchMetrics)})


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


def poly_roots(p):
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
    """Step response of num/den (den with nonzero leading coefficient, deg num <= deg den) in modal form:
    ``y(t) = final + sum_i coef_i exp(poles_i t)``, conjugate pairs folded into ``2 Re(.)`` of their upper member."""

    def __init__(self, num, den, poles):
        num = _pad(num, den.shape[1])
        diff = poles[:, :, None] - poles[:, None, :]
        n = poles.shape[1]
        diff[:, np.arange(n), np.arange(n)] = 1.0
        with np.errstate(divide="ignore", invalid="ignore"):  # poles at 0 only occur in rows not evaluated
            self.direct = num[:, 0] / den[:, 0]
            self.final = num[:, -1] / den[:, -1]
            coef = _polyval(num, poles) / (den[:, :1] * np.prod(diff, axis=2)) / poles
        off = np.where(np.eye(n, dtype=bool)[None], np.inf, np.abs(diff))
        self.repeated = np.min(off, axis=(1, 2), initial=np.inf) < _REPEATED_POLES_REL * (
            np.max(np.abs(poles), axis=1, initial=0.0) + 1e-300)
        weight = np.where(poles.imag > 0, 2.0, np.where(poles.imag == 0, 1.0, 0.0))  # LAPACK pairs are exact
        order = np.argsort(-weight, axis=1, kind="stable")[:, :int(np.max(np.sum(weight > 0, axis=1), initial=0))]
        self.poles = np.ascontiguousarray(np.take_along_axis(poles, order, axis=1))
        self.coef = np.ascontiguousarray(np.take_along_axis(coef * weight, order, axis=1))


def _exact_zpk(num, den, poles):
    """maglab.lti Zpk of one row (for the rows with nearly repeated poles, done one by one)."""
    num = np.trim_zeros(num, "f")
    return zpk(np.roots(num) if num.size > 1 else [], poles, num[0] / den[0] if num.size else 0.0)


def _step_metrics(modal, num, den, poles, stable):
    """Step metrics of the stable rows (a dict of arrays, NaN elsewhere)."""
    out = np.full((len(stable), 6), np.nan)
    rows = np.flatnonzero(stable & (modal.final != 0) & np.isfinite(modal.final))
    fast = rows[~modal.repeated[rows]]
    if fast.size:
        block = np.empty((fast.size, 6))
        step_kernel(modal.poles[fast], modal.coef[fast], modal.final[fast], block)
        out[fast] = block
    for r in rows[modal.repeated[rows]]:
        system = _exact_zpk(num[r], den[r], poles[r])
        two, five = step_metrics(system, 0.02), step_metrics(system, 0.05)
        out[r] = [two.settling_time_s, five.settling_time_s, two.rise_time_s, two.overshoot_pct,
                  np.nan if two.peak_time_s is None else two.peak_time_s, two.peak_value]
    names = ("settling_time_2pct_s", "settling_time_5pct_s", "rise_time_s", "overshoot_pct", "peak_time_s",
             "peak_value")
    return {name: out[:, i] for i, name in enumerate(names)}


def _peak_abs(num, den, poles, rows):
    """max |u(t)| over t >= 0 for ``rows`` (stable responses), in that order."""
    modal = _Modal(num[rows], den[rows], poles[rows])
    out = np.empty(rows.size)
    fast = np.flatnonzero(~modal.repeated)
    if fast.size:
        block = np.empty(fast.size)
        abs_peak_kernel(modal.poles[fast], modal.coef[fast], modal.final[fast], modal.direct[fast], block)
        out[fast] = block
    for i in np.flatnonzero(modal.repeated):
        out[i] = step_peak_abs(_exact_zpk(num[rows[i]], den[rows[i]], poles[rows[i]])).peak_abs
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


def _s_mag(v):
    """|1/(1+J)|, 0 where J is infinite."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isinf(v), 0.0, 1.0 / np.abs(1.0 + v))


def _t_mag(v):
    """|J/(1+J)|, 1 where J is infinite."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isinf(v), 1.0, np.abs(v / (1.0 + v)))


def _frequency_metrics(num, den, loop_given, pn, pd, jn, jd, cn, cd, cl_poles):
    """Margins, crossover, Ms, Mt, Cmax for all rows of a batch (dict of arrays)."""
    low, high = _corner_range([jn, jd, cn, cd])
    mags = np.abs(cl_poles)
    low = np.fmin(low, np.min(np.where(mags > 0, mags, np.inf), axis=1, initial=np.inf))
    high = np.fmax(high, np.max(mags, axis=1, initial=0.0))
    block = np.empty((jn.shape[0], 7))
    frequency_kernel(num.astype(complex), den.astype(complex), pn.astype(complex), pd.astype(complex), loop_given,
                      np.log(low) - 2 * np.log(10.0), np.log(high) + 2 * np.log(10.0),
                      block)
    lower, upper = block[:, 2], block[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        j0 = jn[:, -1] / jd[:, -1]  # w = 0 is a phase crossing when J(0) < 0
        dc = np.where(np.isfinite(j0) & (j0 < 0), -20.0 * np.log10(-j0), np.nan)
        j_ends = (j0, _lead_ratio(jn, jd))
        c_ends = np.fmax(np.nan_to_num(np.abs(cn[:, -1] / cd[:, -1]), nan=0.0, posinf=np.inf),
                         np.nan_to_num(np.abs(_lead_ratio(cn, cd)), nan=0.0, posinf=np.inf))
    lower = np.where(dc < 0, np.fmax(lower, dc), lower)
    upper = np.where(dc >= 0, np.fmin(upper, dc), upper)
    nearest = np.where(-lower <= upper, lower, upper)
    return {"phase_margin_deg": block[:, 0], "gain_crossover_rad_per_s": block[:, 1],
            "gain_margin_lower_db": lower, "gain_margin_upper_db": upper,
            "gain_margin_db": np.where(np.isfinite(nearest), nearest, np.nan),
            "ms": np.fmax(block[:, 4], np.fmax(_s_mag(j_ends[0]), _s_mag(j_ends[1]))),
            "mt": np.fmax(block[:, 5], np.fmax(_t_mag(j_ends[0]), _t_mag(j_ends[1]))),
            "cmax": np.fmax(block[:, 6], c_ends)}


# ------------------------------------------------------------------------------------------------ evaluation
def _proper_part(num, width):
    """``num`` cut to ``width`` columns, and the rows whose dropped leading coefficients are not zero (improper)."""
    extra = num.shape[1] - width
    if extra <= 0:
        return num, np.zeros(num.shape[0], dtype=bool)
    return num[:, extra:], np.any(num[:, :extra] != 0, axis=1)


def evaluate_batch(batch, stable_only=False):
    """All metrics (a dict name -> array) for the rows of one :class:`LoopBatch`, in its row order;
    ``stable_only``: the frequency-side metrics (margins, crossover, Ms, Mt, Cmax) of the stable rows only, NaN for
    the others (what a tuner ranks; the step metrics are of stable rows anyway)."""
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
        poles = poly_roots(d)
        stable = np.all(poles.real < 0, axis=1) & ~improper
        modal = _Modal(t_num, d, poles)
        res["stable"][sel] = stable
        res["final_value"][sel] = np.where(improper, np.nan, modal.final)
        res["steady_state_error"][sel] = 1.0 - res["final_value"][sel]
        for name, values in _step_metrics(modal, t_num, d, poles, stable).items():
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
            peak[ok] = _peak_abs(num_u, den_u, poles_u, ok)
        res["peak_control_per_unit"][sel] = peak
        rows = sel[stable] if stable_only else sel
        if rows.size:
            for name, values in _frequency_metrics(num[rows], den[rows], batch.specifies == "loop", pn[0], pd[0],
                                                   jn[rows], jd[rows], cn[rows], cd[rows],
                                                   poles[stable] if stable_only else poles).items():
                res[name][rows] = values
    return res


def iter_evaluate(family, params, chunk_size=1024, stable_only=False):
    """Yield ``(start, BatchMetrics)`` for consecutive chunks of ``params`` (N, p): memory bounded by the chunk;
    ``stable_only`` as in :func:`evaluate_batch`."""
    params = family.check(params)
    for start in range(0, params.shape[0], chunk_size):
        chunk = params[start:start + chunk_size]
        res = {name: np.full(chunk.shape[0], np.nan) for name in METRIC_NAMES}
        res["stable"] = np.zeros(chunk.shape[0], dtype=bool)
        for batch in family.loop_batches(chunk):
            for name, values in evaluate_batch(batch, stable_only).items():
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
