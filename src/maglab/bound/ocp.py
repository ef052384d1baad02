"""Minimum-time moves by optimal control: multiple shooting with RK4, CasADi + IPOPT, for any :class:`OcpModel`.

The question answered: the smallest time ``T`` such that some input ``w(t)`` within ``[w_min, w_max]`` moves the
position ``x[0]`` from the equilibrium ``x0`` into the band ``|x[0] - target| <= band_m`` at ``T`` and keeps it
there. "Keeps it there" is stated as: the position stays in the band over a hold horizon ``[T, T + hold_s]``
(checked at every integrator node) and the state at ``T + hold_s`` is an equilibrium of the last input,
``f(x, w_last) = 0``, so holding that input keeps the position in the band forever.

Input grids:

* sampled (``period_s``): the input is held per sample (ZOH), samples start at t = 0. The smallest number of
  samples ``N`` whose band can start at ``N period_s`` is found by a doubling then bisection search on
  feasibility problems (the band relaxed by a slack, minimised); then the band's start is freed inside the last
  sample, ``T = (N - 1) period_s + tau``, and ``tau`` is minimised (the input of that sample is one value).
* continuous (``period_s=None``): ``intervals`` equal input pieces over the free time ``T`` (a fine
  piecewise-constant grid that approximates any input), the same search over ``T``, then ``T`` minimised.

The position also stays within ``[position_min, position_max]`` (the ball never touches a stop) and, when asked,
below ``target + max_overshoot_m`` in the direction of the move, at every integrator node.
"""

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from maglab.errors import MaglabError

SLACK_FEASIBLE = 1e-4        # a relaxed band within this fraction of the band counts as reached
REGULARIZATION = 1e-6        # weight of the hold inputs' distance to the target equilibrium's input
RK4_STEPS_PER_TIME_CONSTANT = 4


class BoundError(MaglabError):
    """A minimum-time bound cannot be computed as asked (parameters, or no feasible move found)."""


@dataclass(frozen=True)
class SampledGrid:
    """``samples`` input samples of ``period_s`` before the band, the band starting ``tau`` into the last one,
    then ``hold_samples`` more samples; the first ``delay_samples`` inputs stay at the starting equilibrium's
    (a controller's computation delay). The time variable is ``tau`` in [0, period_s]."""

    period_s: float
    samples: int
    hold_samples: int
    delay_samples: int = 0

    @property
    def n_inputs(self):
        return self.samples + self.hold_samples

    @property
    def input_of_piece(self):
        n = self.samples
        return list(range(n)) + [n - 1] + list(range(n, n + self.hold_samples))

    @property
    def first_band_piece(self):
        return self.samples

    @property
    def piece_max_s(self):
        return [self.period_s] * (self.samples + 1 + self.hold_samples)

    @property
    def time_range(self):
        return 0.0, self.period_s

    def durations(self, tau):
        Ts, n = self.period_s, self.samples
        return [Ts] * (n - 1) + [tau, Ts - tau] + [Ts] * self.hold_samples

    def settle_time(self, tau):
        return (self.samples - 1) * self.period_s + tau

    def input_start_s(self, tau):
        return self.period_s * np.arange(self.n_inputs)


@dataclass(frozen=True)
class ContinuousGrid:
    """``intervals`` equal input pieces over [0, T], as many half again after T (so the input stays fine while
    the band starts), then ``hold_pieces`` over ``hold_s``. The time variable is T in [0, t_max_s]."""

    intervals: int
    hold_s: float
    hold_pieces: int
    t_max_s: float

    delay_samples = 0

    @property
    def fine_pieces(self):
        return self.intervals + self.intervals // 2

    @property
    def n_inputs(self):
        return self.fine_pieces + self.hold_pieces

    @property
    def input_of_piece(self):
        return list(range(self.n_inputs))

    @property
    def first_band_piece(self):
        return self.intervals

    @property
    def piece_max_s(self):
        return [self.t_max_s / self.intervals] * self.fine_pieces + [self.hold_s / self.hold_pieces] * self.hold_pieces

    @property
    def time_range(self):
        return 0.0, self.t_max_s

    def durations(self, t):
        return [t / self.intervals] * self.fine_pieces + [self.hold_s / self.hold_pieces] * self.hold_pieces

    def settle_time(self, t):
        return t

    def input_start_s(self, t):
        fine = t / self.intervals * np.arange(self.fine_pieces)
        hold = fine[-1] + t / self.intervals + self.hold_s / self.hold_pieces * np.arange(self.hold_pieces)
        return np.concatenate([fine, hold])


@dataclass(frozen=True)
class OcpSolution:
    """One solved NLP: settle time (s), the inputs, the trajectory at every integrator node, IPOPT's account."""

    settle_time_s: float
    inputs: np.ndarray
    input_start_s: np.ndarray
    t_s: np.ndarray
    x: np.ndarray           # (n_states, len(t_s))
    nodes: np.ndarray       # scaled shooting nodes, for warm starts
    scaled_inputs: np.ndarray
    slack: float
    success: bool
    status: str
    iterations: int
    solve_time_s: float


@dataclass(frozen=True)
class SearchResult:
    """The minimum-time solution, the grid it lives on, and how the search went."""

    solution: OcpSolution
    grid: object
    solves: int
    iterations: int
    solve_time_s: float


def _rk4_step(model, n_sub):
    """CasADi Function (x, w, h) -> (x after h, states at the n_sub RK4 nodes of the piece), one SX graph."""
    x = ca.SX.sym("x", model.x0.size)
    w = ca.SX.sym("w")
    h = ca.SX.sym("h")
    dt = h / n_sub
    states = []
    xk = x
    for _ in range(n_sub):
        k1 = model.f(xk, w)
        k2 = model.f(xk + dt / 2 * k1, w)
        k3 = model.f(xk + dt / 2 * k2, w)
        k4 = model.f(xk + dt * k3, w)
        xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        states.append(xk)
    return ca.Function("rk4", [x, w, h], [xk, ca.horzcat(*states)])


def _piece_steps(model, grid):
    """One RK4 Function per piece, with enough substeps for the piece's longest duration."""
    functions = {}
    steps = []
    for longest in grid.piece_max_s:
        n_sub = max(1, math.ceil(longest * RK4_STEPS_PER_TIME_CONSTANT / model.fast_time_s))
        if n_sub not in functions:
            functions[n_sub] = _rk4_step(model, n_sub)
        steps.append(functions[n_sub])
    return steps


def _default_guess(model, grid, target):
    """Scaled nodes and inputs: the position ramps to the target over the move, at equilibria all along."""
    n_pieces = len(grid.input_of_piece)
    fractions = np.clip(np.arange(n_pieces + 1) / max(grid.first_band_piece, 1), 0.0, 1.0)
    x0 = model.x0
    states, inputs = [], np.zeros(grid.n_inputs)
    for k, fraction in enumerate(fractions):
        x, w = model.equilibrium(x0[0] + fraction * (target - x0[0]))
        states.append(x)
        if k < n_pieces:
            inputs[grid.input_of_piece[k]] = w
    nodes = np.array(states).T / model.x_scale[:, None]
    return nodes, inputs / model.w_scale


def _solve(model, grid, target, band_m, *, time_value=None, max_overshoot_m=None, guess=None, max_iter=1000):
    """Solve one NLP on ``grid``: with ``time_value`` given, the feasibility problem (time fixed, the band relaxed
    by a minimised slack); else the minimum-time problem (band exact, time free in ``grid.time_range``)."""
    nx = model.x0.size
    scale = model.x_scale
    n_pieces = len(grid.input_of_piece)
    steps = _piece_steps(model, grid)
    _, w_target = model.equilibrium(target)

    opti = ca.Opti()
    nodes = opti.variable(nx, n_pieces + 1)
    scaled_inputs = opti.variable(grid.n_inputs)
    t_var = opti.variable()
    X = ca.diag(ca.DM(scale)) @ nodes
    W = scaled_inputs * model.w_scale
    durations = grid.durations(t_var)

    opti.subject_to(nodes[:, 0] == model.x0 / scale)
    _, w_start = model.equilibrium(model.x0[0])
    for k in range(min(grid.delay_samples, grid.n_inputs)):
        opti.subject_to(scaled_inputs[k] == w_start / model.w_scale)
    positions = [X[0, grid.first_band_piece]]
    all_positions = [X[0, :].T]
    for p in range(n_pieces):
        x_next, inner = steps[p](X[:, p], W[grid.input_of_piece[p]], durations[p])
        opti.subject_to(nodes[:, p + 1] == x_next / scale)
        all_positions.append(inner[0, :].T)
        if p >= grid.first_band_piece:
            positions.append(inner[0, :].T)
    band_positions = ca.vertcat(*positions)
    every_position = ca.vertcat(*all_positions)

    if time_value is None:
        slack = 0.0
        low, high = grid.time_range
        opti.subject_to(opti.bounded(low, t_var, high))
        objective = t_var / max(high, 1e-12)
    else:
        slack = opti.variable()
        opti.subject_to(slack >= 0)
        opti.subject_to(t_var == time_value)
        objective = slack / band_m
        opti.set_initial(slack, 10.0 * band_m + abs(target - model.x0[0]))
    deviation = (band_positions - target) / band_m
    opti.subject_to(opti.bounded(-1.0 - slack / band_m, deviation, 1.0 + slack / band_m))
    if np.isfinite(model.position_min) or np.isfinite(model.position_max):
        opti.subject_to(opti.bounded(model.position_min, every_position, model.position_max))
    if max_overshoot_m is not None:
        direction = 1.0 if target >= model.x0[0] else -1.0
        opti.subject_to(direction * (every_position - target) <= max_overshoot_m)
    opti.subject_to(opti.bounded(model.w_min / model.w_scale, scaled_inputs, model.w_max / model.w_scale))
    equilibrium_residual = model.f(X[:, -1], W[grid.input_of_piece[-1]]) * model.fast_time_s / scale
    opti.subject_to(equilibrium_residual == 0)
    hold = scaled_inputs[grid.input_of_piece[grid.first_band_piece]:]
    objective = objective + REGULARIZATION * ca.sumsqr(hold - w_target / model.w_scale)
    opti.minimize(objective)

    guess_nodes, guess_inputs = guess if guess is not None else _default_guess(model, grid, target)
    opti.set_initial(nodes, guess_nodes)
    opti.set_initial(scaled_inputs, guess_inputs)
    opti.set_initial(t_var, grid.time_range[1] if time_value is None else time_value)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "max_iter": max_iter, "tol": 1e-9, "acceptable_tol": 1e-7})
    started = time.perf_counter()
    try:
        solved = opti.solve()
        success = True
    except RuntimeError:
        solved = opti.debug
        success = False
    elapsed = time.perf_counter() - started
    stats = opti.stats()
    value = solved.value
    t_value = float(value(t_var))
    node_values = np.array(value(nodes)).reshape(nx, n_pieces + 1)
    # IPOPT relaxes bounds by ~1e-8: put the inputs back inside them
    input_values = np.clip(np.array(value(scaled_inputs)).ravel(), model.w_min / model.w_scale,
                           model.w_max / model.w_scale)
    slack_value = float(value(slack)) if time_value is not None else 0.0
    t_dense, x_dense = _dense_trajectory(steps, grid, t_value, node_values * scale[:, None],
                                         input_values * model.w_scale)
    return OcpSolution(settle_time_s=float(grid.settle_time(t_value)),
                       inputs=input_values * model.w_scale, input_start_s=grid.input_start_s(t_value),
                       t_s=t_dense, x=x_dense,
                       nodes=node_values, scaled_inputs=input_values, slack=slack_value,
                       success=success and stats["success"], status=str(stats["return_status"]),
                       iterations=int(stats["iter_count"]), solve_time_s=elapsed)


def _dense_trajectory(steps, grid, t_value, node_states, inputs):
    """Times (s) and states at every RK4 node, integrating each piece from its solved shooting node."""
    times, states = [0.0], [node_states[:, 0]]
    clock = 0.0
    for p, duration in enumerate(grid.durations(t_value)):
        _, inner = steps[p](node_states[:, p], inputs[grid.input_of_piece[p]], duration)
        inner = np.array(inner)
        n_sub = inner.shape[1]
        if duration > 0.0:
            times.extend(clock + duration * np.arange(1, n_sub + 1) / n_sub)
            states.extend(inner.T)
        clock += duration
    return np.array(times), np.array(states).T


class _Search:
    """Counts solves, iterations and time over the NLPs of one bound."""

    def __init__(self, model, target, band_m, max_overshoot_m):
        self.model, self.target, self.band_m, self.max_overshoot_m = model, target, band_m, max_overshoot_m
        self.solves = self.iterations = 0
        self.solve_time_s = 0.0

    def solve(self, grid, **kwargs):
        solution = _solve(self.model, grid, self.target, self.band_m, max_overshoot_m=self.max_overshoot_m,
                          **kwargs)
        self.solves += 1
        self.iterations += solution.iterations
        self.solve_time_s += solution.solve_time_s
        return solution

    def reaches(self, solution):
        return solution.success and solution.slack <= SLACK_FEASIBLE * self.band_m

    def result(self, solution, grid):
        return SearchResult(solution=solution, grid=grid, solves=self.solves, iterations=self.iterations,
                            solve_time_s=self.solve_time_s)


def _bracket(feasible, first, limit, grow):
    """(last infeasible, first feasible (value, solution)) by growing ``first`` until ``feasible`` holds."""
    low, value = None, first
    while True:
        solution = feasible(value)
        if solution is not None:
            return low, (value, solution)
        low = value
        if value >= limit:
            return low, None
        value = min(grow(value), limit)


def sampled_minimum_time(model, target, band_m, period_s, *, hold_s, max_time_s, max_overshoot_m=None,
                         delay_samples=0):
    """The minimum-time move with the input held per sample of ``period_s`` (s), the first ``delay_samples``
    inputs at the starting equilibrium's; a :class:`SearchResult`."""
    search = _Search(model, target, band_m, max_overshoot_m)
    hold_samples = max(1, math.ceil(hold_s / period_s - 1e-9))
    max_samples = max(1, math.ceil(max_time_s / period_s))

    def feasible(n):
        grid = SampledGrid(period_s, n, hold_samples, delay_samples)
        solution = search.solve(grid, time_value=period_s)
        return solution if search.reaches(solution) else None

    low, found = _bracket(feasible, 1, max_samples, lambda n: 2 * n)
    if found is None:
        raise BoundError(f"No input within the driver's limits reaches the band within max_time_s = "
                         f"{max_time_s:g} s at period_s = {period_s:g}.")
    high, best = found
    low = 0 if low is None else low
    while high - low > 1:
        middle = (low + high) // 2
        solution = feasible(middle)
        if solution is None:
            low = middle
        else:
            high, best = middle, solution
    grid = SampledGrid(period_s, high, hold_samples, delay_samples)
    refined = search.solve(grid, guess=(best.nodes, best.scaled_inputs))
    return search.result(refined if refined.success else best, grid)


def continuous_minimum_time(model, target, band_m, *, intervals, hold_s, max_time_s, max_overshoot_m=None,
                            first_time_s=None):
    """The minimum-time move with a fine piecewise-constant input (``intervals`` pieces); a :class:`SearchResult`."""
    search = _Search(model, target, band_m, max_overshoot_m)
    hold_pieces = max(4, min(50, math.ceil(hold_s / (2.0 * model.fast_time_s))))

    def grid_for(t_max_s):
        return ContinuousGrid(intervals, hold_s, hold_pieces, t_max_s)

    def feasible(t_s):
        solution = search.solve(grid_for(t_s), time_value=t_s)
        return solution if search.reaches(solution) else None

    first = first_time_s if first_time_s is not None else 10.0 * model.fast_time_s
    low, found = _bracket(feasible, min(first, max_time_s), max_time_s, lambda t: 2.0 * t)
    if found is None:
        raise BoundError(f"No input within the driver's limits reaches the band within max_time_s = "
                         f"{max_time_s:g} s.")
    high, best = found
    low = 0.0 if low is None else low
    while high > 1.25 * low and high - low > 1e-4 * high:
        middle = 0.5 * (low + high)
        solution = feasible(middle)
        if solution is None:
            low = middle
        else:
            high, best = middle, solution
    grid = grid_for(high)
    refined = search.solve(grid, guess=(best.nodes, best.scaled_inputs))
    return search.result(refined if refined.success else best, grid)
