"""Constrained tuning of a design family: the thesis' grid searches and a better seeded search.

- :func:`grid_search` streams a full grid (thesis programs 2 and 3, figures 4.4 and 4.22) through the batch
  evaluator in chunks, keeping only the best candidates, so memory is bounded whatever the grid size;
- :func:`differential_evolution_search` runs SciPy's differential evolution (seeded, vectorized: one batch per
  generation) on the same objective and constraints;
- both minimise a settling time (2 % band by default, as the thesis) under :class:`Constraints` on Cmax,
  overshoot, PM, both gain margins, Ms and the peak control signal for a given reference step. Only stable
  candidates are ranked, so the frequency-side metrics are evaluated for those only (``stable_only``).

The result (:class:`TuneResult`) holds the best design, a ranked table, the Pareto front settling time vs Cmax
(among candidates meeting every other constraint) and, when no candidate is feasible, ``feasible = False`` with the
closest candidates (smallest total violation). :meth:`TuneResult.require_feasible` turns that flag into an
:class:`InfeasibleSpecError` (a :class:`maglab.errors.DesignError`).
"""

import itertools
import math
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy  # its submodules load on first use (start-up time)

from maglab.design.tune_families import MethodBStaticErrorFamily, MethodBZeroErrorFamily
from maglab.errors import DesignError
from maglab.lti.batch import METRIC_NAMES, BatchMetrics, iter_evaluate
from maglab.validate import check_int, check_positive, check_real

OBJECTIVES = ("settling_time_2pct_s", "settling_time_5pct_s")
#: The largest grid :func:`grid_search` evaluates unless told otherwise (``max_candidates``; CLI --max-candidates).
MAX_GRID_CANDIDATES = 1_000_000
_INFEASIBLE_PENALTY_S = 1e3


class InfeasibleSpecError(DesignError):
    """No evaluated candidate meets the constraints (the result lists the closest ones)."""


@dataclass(frozen=True)
class Constraints:
    """Limits a candidate must meet (None = no limit). Stability is always required.

    ``cmax_max``: ||C||inf (absolute; 60 dB = 1000); ``overshoot_max_pct``; ``pm_min_deg``; ``gm_min_db``: both gain
    margins at least this far from 0 dB; ``ms_max``: peak of |S| (absolute); ``u_peak_max``: peak |u(t)| for a
    reference step of ``step_size`` (in the plant's input and output units, e.g. V for a step in m).
    """

    cmax_max: float | None = None
    overshoot_max_pct: float | None = None
    pm_min_deg: float | None = None
    gm_min_db: float | None = None
    ms_max: float | None = None
    u_peak_max: float | None = None
    step_size: float = 1.0

    def __post_init__(self):
        for name in ("cmax_max", "overshoot_max_pct", "pm_min_deg", "gm_min_db", "ms_max", "u_peak_max"):
            value = getattr(self, name)
            if value is not None:
                check_real(value, name, "Constraints", DesignError, minimum=0.0)
        check_positive(self.step_size, "step_size", "Constraints", DesignError)

    def violations(self, m):
        """(N, c) array of normalised violations (0 where met) for BatchMetrics ``m``, with the column names."""
        cols, names = [], []

        def add(name, excess):
            cols.append(np.where(np.isnan(excess), np.inf, np.maximum(excess, 0.0)))
            names.append(name)

        if self.cmax_max is not None:
            add("cmax_max", np.log10(np.maximum(m.cmax, 1e-300) / self.cmax_max))
        if self.overshoot_max_pct is not None:
            add("overshoot_max_pct", (m.overshoot_pct - self.overshoot_max_pct) / max(self.overshoot_max_pct, 1.0))
        if self.pm_min_deg is not None:
            add("pm_min_deg", (self.pm_min_deg - m.phase_margin_deg) / max(self.pm_min_deg, 1.0))
        if self.gm_min_db is not None:
            worst = np.minimum(-m.gain_margin_lower_db, m.gain_margin_upper_db)
            add("gm_min_db", (self.gm_min_db - worst) / max(self.gm_min_db, 1.0))
        if self.ms_max is not None:
            add("ms_max", (m.ms - self.ms_max) / self.ms_max)
        if self.u_peak_max is not None:
            add("u_peak_max", np.log10(np.maximum(m.peak_control_per_unit * self.step_size, 1e-300) / self.u_peak_max))
        array = np.column_stack(cols) if cols else np.zeros((len(m), 0))
        return array, names

    def to_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class TuneResult:
    """Outcome of a tuning run; candidates are dicts of parameters and metrics (see ``BatchMetrics``)."""

    method: str
    family: dict
    constraints: dict
    objective: str
    evaluated: int
    feasible_count: int
    feasible: bool
    best: dict | None
    ranked: tuple
    pareto: tuple
    closest: tuple
    seed: int | None = None
    notes: tuple = field(default=())

    def to_dict(self):
        return {"method": self.method, "family": self.family, "constraints": self.constraints,
                "objective": self.objective, "evaluated": self.evaluated, "feasible_count": self.feasible_count,
                "feasible": self.feasible, "best": self.best, "ranked": list(self.ranked),
                "pareto": list(self.pareto), "closest": list(self.closest), "seed": self.seed,
                "notes": list(self.notes)}

    def require_feasible(self):
        """Return self, or raise :class:`InfeasibleSpecError` naming the violated limits of the closest candidate."""
        if self.feasible:
            return self
        if not self.closest:
            raise InfeasibleSpecError(f"No stable candidate among the {self.evaluated} evaluated; widen the ranges.")
        c = self.closest[0]
        raise InfeasibleSpecError(
            f"No candidate meets the constraints ({self.feasible_count} of {self.evaluated} feasible); the closest, "
            f"{_describe(c['parameters'])}, violates {', '.join(c['violated'])}.")


def _describe(params):
    return ", ".join(f"{k}={v:.6g}" for k, v in params.items())


class _Pool:
    """The best ``size`` candidates seen so far under a key (smaller is better): parameters and metrics."""

    def __init__(self, size):
        self.size, self.params, self.metrics, self.key, self.extra = size, None, None, None, None

    def offer(self, params, metrics, key, extra):
        ok = np.isfinite(key)
        if not ok.any():
            return
        params, metrics, key, extra = params[ok], metrics.take(ok), key[ok], extra[ok]
        if self.params is not None:
            params = np.concatenate([self.params, params])
            metrics = BatchMetrics.concatenate([self.metrics, metrics])
            key, extra = np.concatenate([self.key, key]), np.concatenate([self.extra, extra])
        order = np.argsort(key, kind="stable")[:self.size]
        self.params, self.metrics, self.key, self.extra = params[order], metrics.take(order), key[order], extra[order]


class _Front:
    """Running Pareto front of (settling time, Cmax), both minimised."""

    def __init__(self):
        self.pool = None

    def offer(self, params, metrics, objective, extra):
        ts, cm = getattr(metrics, objective), metrics.cmax
        ok = np.isfinite(ts) & np.isfinite(cm)
        if not ok.any():
            return
        if self.pool is not None:
            p0, m0, e0 = self.pool
            params = np.concatenate([p0, params[ok]])
            metrics = BatchMetrics.concatenate([m0, metrics.take(ok)])
            extra = np.concatenate([e0, extra[ok]])
        else:
            params, metrics, extra = params[ok], metrics.take(ok), extra[ok]
        ts, cm = getattr(metrics, objective), metrics.cmax
        order = np.lexsort((ts, cm))
        best_ts = np.minimum.accumulate(ts[order])
        keep = order[np.concatenate([[True], ts[order][1:] < best_ts[:-1]])]
        self.pool = (params[keep], metrics.take(keep), extra[keep])


class _Collector:
    """Consumes evaluated chunks: feasible ranking, Pareto front, closest infeasible candidates."""

    def __init__(self, family, constraints, objective, keep):
        self.family, self.constraints, self.objective = family, constraints, objective
        self.ranked, self.closest, self.front = _Pool(keep), _Pool(keep), _Front()
        self.evaluated = self.feasible_count = 0
        self.violation_names = constraints.violations(_empty())[1]

    def add(self, params, metrics):
        """Record a chunk; return the penalised objective per candidate (for the search)."""
        viol, _ = self.constraints.violations(metrics)
        total = viol.sum(axis=1)
        ts = getattr(metrics, self.objective)
        usable = metrics.stable & np.isfinite(ts)
        feasible = usable & (total == 0)
        self.evaluated += len(metrics)
        self.feasible_count += int(feasible.sum())
        self.ranked.offer(params, metrics, np.where(feasible, ts, np.inf), viol)
        self.closest.offer(params, metrics, np.where(usable & ~feasible, total, np.inf), viol)
        if viol.shape[1]:
            others = np.array([n != "cmax_max" for n in self.violation_names])
            front_ok = usable & (viol[:, others].sum(axis=1) == 0)
        else:
            front_ok = usable
        self.front.offer(params[front_ok], metrics.take(front_ok), self.objective, viol[front_ok])
        return np.where(feasible, ts, np.where(usable, _INFEASIBLE_PENALTY_S * (1.0 + np.minimum(total, 1e6)),
                                                 4 * _INFEASIBLE_PENALTY_S * 1e6))

    def _rows(self, params, metrics, viol):
        out = []
        for i in range(len(params)):
            out.append({"parameters": dict(zip(self.family.parameter_names, map(float, params[i]))),
                        "metrics": metrics.row(i),
                        "violated": [n for n, v in zip(self.violation_names, viol[i]) if v > 0]})
        return tuple(out)

    def result(self, method, seed=None, notes=()):
        ranked = self._rows(self.ranked.params, self.ranked.metrics, self.ranked.extra) \
            if self.ranked.params is not None else ()
        closest = self._rows(self.closest.params, self.closest.metrics, self.closest.extra) \
            if self.closest.params is not None and not ranked else ()
        pareto = self._rows(*self.front.pool) if self.front.pool is not None else ()
        return TuneResult(method=method, family=self.family.to_dict(), constraints=self.constraints.to_dict(),
                          objective=self.objective, evaluated=self.evaluated, feasible_count=self.feasible_count,
                          feasible=bool(ranked), best=ranked[0] if ranked else None, ranked=ranked,
                          pareto=pareto, closest=closest, seed=seed, notes=tuple(notes))


def _empty():
    return BatchMetrics(**{n: np.zeros(0, dtype=bool if n == "stable" else float) for n in METRIC_NAMES})


def _check_objective(objective):
    if objective not in OBJECTIVES:
        raise DesignError(f"The 'objective' of a tuning run must be one of {', '.join(OBJECTIVES)}. "
                          f"Got {objective!r} instead.")


def matlab_range(start, step, stop, name="range"):
    """MATLAB's ``start:step:stop`` as an array (the end included when it falls on the grid)."""
    start, stop = check_real(start, f"{name} start", "matlab_range", DesignError), \
        check_real(stop, f"{name} stop", "matlab_range", DesignError)
    step = check_positive(step, f"{name} step", "matlab_range", DesignError)
    if stop < start:
        raise DesignError(f"The {name} {start:g}:{step:g}:{stop:g} is empty (stop < start).")
    count = int(math.floor((stop - start) / step * (1 + 1e-12) + 1e-9)) + 1
    return start + step * np.arange(count)


def grid_search(family, axes, constraints, objective="settling_time_2pct_s", keep=20, chunk_size=2048,
                progress=None, max_candidates=MAX_GRID_CANDIDATES):
    """Evaluate every point of the grid ``axes`` (dict parameter name -> 1-D values, in the family's order).

    Streams the grid in chunks; ``progress(done, total)`` is called after each chunk. A grid of more than
    ``max_candidates`` points is refused (DesignError) before anything is evaluated.
    """
    _check_objective(objective)
    keep = check_int(keep, "keep", "grid_search", DesignError, minimum=1)
    names = family.parameter_names
    if set(axes) != set(names):
        raise DesignError(f"The grid of {family.name} needs exactly the axes {', '.join(names)}. "
                          f"Got {', '.join(axes) or 'none'} instead.")
    values = [np.asarray(axes[n], dtype=float).ravel() for n in names]
    for n, v in zip(names, values):
        if v.size == 0:
            raise DesignError(f"The grid axis '{n}' of {family.name} is empty.")
    shape = tuple(v.size for v in values)
    total = math.prod(shape)
    max_candidates = check_int(max_candidates, "max_candidates", "grid_search", DesignError, minimum=1)
    if total > max_candidates:
        raise DesignError(f"The grid of {family.name} has {total} candidates ({' x '.join(map(str, shape))}), more "
                          f"than the limit of {max_candidates}; use a coarser grid, the search method, or raise "
                          f"the limit (--max-candidates).")
    collector = _Collector(family, constraints, objective, keep)
    for start in range(0, total, chunk_size):
        index = np.unravel_index(np.arange(start, min(start + chunk_size, total)), shape)
        params = np.column_stack([v[i] for v, i in zip(values, index)])
        for _, metrics in iter_evaluate(family, params, chunk_size, stable_only=True):
            collector.add(params, metrics)
        if progress is not None:
            progress(min(start + chunk_size, total), total)
    return collector.result("grid", notes=(f"grid {' x '.join(map(str, shape))} = {total} candidates",))


def differential_evolution_search(family, bounds, constraints, objective="settling_time_2pct_s", seed=0,
                                  integer=(), maxiter=60, popsize=20, keep=20, progress=None):
    """SciPy differential evolution over ``bounds`` (dict name -> (low, high)).

    Parameters named in ``integer`` are enumerated (every integer in their bounds, at most 64 combinations) and
    one differential evolution runs over the other parameters for each combination (seed ``seed + i``): this
    explores each structure (e.g. each filter order k) fully instead of letting one dominate early. Seeded and
    vectorized (each generation is one batch). Infeasible candidates get a penalty growing with their violation,
    so the search is drawn to the feasible set; ``progress(generation, total)`` after each generation.
    """
    _check_objective(objective)
    names = family.parameter_names
    if set(bounds) != set(names):
        raise DesignError(f"The bounds of {family.name} need exactly the parameters {', '.join(names)}. "
                          f"Got {', '.join(bounds) or 'none'} instead.")
    box = {}
    for n in names:
        low, high = (check_real(v, f"{n} bound", "differential_evolution_search", DesignError) for v in bounds[n])
        if not low <= high:
            raise DesignError(f"The bounds of '{n}' must satisfy low <= high. Got ({low:g}, {high:g}) instead.")
        box[n] = (low, high)
    seed = check_int(seed, "seed", "differential_evolution_search", DesignError, minimum=0)
    fixed = [n for n in names if n in integer]
    free = [n for n in names if n not in integer]
    values = [np.arange(math.ceil(box[n][0]), math.floor(box[n][1]) + 1) for n in fixed]
    combos = list(itertools.product(*values)) if fixed else [()]
    if not combos or len(combos) > 64:
        raise DesignError(f"The integer parameters {', '.join(fixed)} of {family.name} must span 1 to 64 "
                          f"combinations within their bounds. Got {len(combos)} instead.")
    collector = _Collector(family, constraints, objective, keep)
    col = {n: i for i, n in enumerate(names)}
    generation, total = [0], maxiter * len(combos)

    def callback(*_args, **_kwargs):
        generation[0] += 1
        if progress is not None:
            progress(min(generation[0], total), total)

    for index, combo in enumerate(combos):
        def cost(x, combo=combo):
            x = np.atleast_2d(np.asarray(x, dtype=float).T)
            params = np.empty((x.shape[0], len(names)))
            for k, n in enumerate(free):
                params[:, col[n]] = x[:, k]
            for n, v in zip(fixed, combo):
                params[:, col[n]] = v
            return collector.add(params, next(iter_evaluate(family, params, len(params), stable_only=True))[1])

        if not free:
            cost(np.zeros((0, 1)))
            continue
        scipy.optimize.differential_evolution(cost, [box[n] for n in free], rng=np.random.default_rng(seed + index),
                                              maxiter=maxiter, popsize=popsize, tol=0.0, polish=False,
                                              vectorized=True, updating="deferred", callback=callback, init="sobol")
    return collector.result("search", seed=seed, notes=(
        f"differential evolution over {', '.join(free) or 'nothing'}: {maxiter} generations of {popsize} x "
        f"{len(free)}, for each of {len(combos)} combination(s) of {', '.join(fixed) or 'no integer parameter'}",))


def thesis_program2(plant, cmax_max, ks, omega2_rad_s, k, overshoot_max_pct=None, **options):
    """Thesis program 2 (figure 4.4): grid over Ks, w2, k of Table 4.1's family under Cmax (and overshoot).

    The loop's a1 is the plant's own unstable pole (the thesis' program rounds it to 30.51)."""
    family = MethodBStaticErrorFamily(plant)
    axes = {"ks": ks, "omega2_rad_s": omega2_rad_s, "k": k}
    return grid_search(family, axes, Constraints(cmax_max=cmax_max, overshoot_max_pct=overshoot_max_pct), **options)


def thesis_program3(plant, cmax_max, loop_dc_gain, s1_rad_s, p1_rad_s, overshoot_max_pct=None, omega2_rad_s=3000.0,
                    k=3, **options):
    """Thesis program 3 (figure 4.22): grid over the tables' Ks (= loop_dc_gain, |J(0)|), s1, p1 of Table 4.3's
    family (w2 = 3000, k = 3)."""
    family = MethodBZeroErrorFamily(plant, omega2_rad_s=omega2_rad_s, k=k)
    axes = {"loop_dc_gain": loop_dc_gain, "s1_rad_s": s1_rad_s, "p1_rad_s": p1_rad_s}
    return grid_search(family, axes, Constraints(cmax_max=cmax_max, overshoot_max_pct=overshoot_max_pct), **options)
