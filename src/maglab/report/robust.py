"""The report's robustness view: a small Monte Carlo of each design's twin step (the report's own step scenario)
over the rig file's ``[uncertainty]`` table (:mod:`maglab.robust`): how often it holds the ball, the settling
time's spread, and the linear sampled loop's phase-margin and Ms spread over the sampled rigs."""

from maglab.errors import MaglabError
from maglab.report.twin import twin_scenario
from maglab.robust.montecarlo import monte_carlo
from maglab.robust.uncertainty import run_uncertainty
from maglab.sim.batch import SETTLING_BAND
from maglab.sim.setup import prepare

ROBUST_RUNS = 200     # sampled rigs per design: a few seconds for the whole report
LINEAR_RUNS = 8       # of them, analysed as linear sampled loops (~0.1 s each)
SENSITIVE_SHOWN = 3


def robust_entry(result):
    """report.json's ``robust.<design>`` of one :class:`~maglab.robust.montecarlo.MonteCarloResult`."""
    record = result.to_dict()
    linear = record["linear"]
    return {"runs": record["runs"], "seed": record["seed"], "duration_s": record["duration_s"],
            "hold_fraction": record["hold_fraction"], "settled_fraction": record["settled_fraction"],
            "settling_band": SETTLING_BAND, "settling_time_s": record["settling_time_s"],
            "overshoot_pct": record["overshoot_pct"],
            "linear": {"runs": linear["runs"], "stable_fraction": linear["stable_fraction"],
                       "phase_margin_deg": linear["phase_margin_deg"], "ms": linear["ms"],
                       "failed": linear["failed"]},
            "most_sensitive": [s["parameter"] for s in record["sensitivity"][:SENSITIVE_SHOWN] if s["effect"] > 0.0],
            "uncertainty_source": record["uncertainty_source"], "reason": None}


def robust_runs(rig, designs, durations_s, step_m, seed, progress, runs=ROBUST_RUNS, linear_runs=LINEAR_RUNS):
    """The Monte Carlo of each design's twin step on the rig's uncertainty.

    Parameters
    ----------
    rig : maglab.rig.Rig
        The report's rig; its ``uncertainty`` table is sampled.
    designs : dict
        name -> maglab Design.
    durations_s : dict
        name -> the length of the design's twin step run (s).
    step_m : float
        The reference step (m).
    seed : int
        The seed of the sampled rigs (the lab's).
    progress : callable
        Called with one message per design.

    Returns
    -------
    dict
        name -> :func:`robust_entry`, or ``{"reason": text}`` when the design cannot be sampled (a rig without an
        ``[uncertainty]`` table, a force law the batched twin does not compile).
    """
    out = {}
    for name, design in designs.items():
        progress(f"robustness: {name}, {runs} sampled rigs")
        try:
            setup = prepare(twin_scenario(rig, design, "step", durations_s[name], step_m),
                            controller=design.controller)
            result = monte_carlo(setup, run_uncertainty(setup), runs, seed, design=name, linear_runs=linear_runs)
        except MaglabError as error:
            out[name] = {"reason": str(error)}
            continue
        out[name] = robust_entry(result)
    return out
