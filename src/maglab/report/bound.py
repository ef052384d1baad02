"""The report's minimum-time bound: the shortest time any controller can settle the lab's step on the report's rig,
at its sample period and with its driver limits (:func:`maglab.bound.minimum_time_bound`), and each design's twin
settling time as a ratio to it.

A rig on which the bound has no answer (the target out of the driver's reach, IPOPT failing) still gets its
report: ``report.json``'s ``bound`` then carries ``minimum_time_s = None`` and the reason.
"""

from maglab.bound import BoundError, minimum_time_bound
from maglab.bound.plots import bound_figure
from maglab.errors import MaglabError
from maglab.plotting import figure_bytes


def report_bound(rig, step_m, band, progress):
    """(report.json's ``bound`` dict, figures dict) for a ``step_m`` (m) step in the ``band`` (fraction of the step)
    on ``rig`` at its sample period, the input held per sample, the first input free (no computation delay)."""
    progress(f"minimum-time bound: {step_m * 1e3:g} mm step, input held per {rig.sample_period_s * 1e3:g} ms sample")
    try:
        bound = minimum_time_bound(rig, step_m, band=band)
    except (BoundError, MaglabError) as error:
        return {"minimum_time_s": None, "period_s": rig.sample_period_s, "step_m": step_m, "band": band,
                "reason": str(error)}, {}
    data = {"minimum_time_s": bound.minimum_time_s, "period_s": bound.period_s, "step_m": bound.step_m,
            "band": bound.band, "delay_samples": bound.delay_samples, "hold_s": bound.hold_s,
            "input_V": bound.input_V.tolist(), "input_t_s": bound.input_t_s.tolist(),
            "solver_status": bound.solver_status, "reason": None}
    caption = (f"Minimum-time bound: the fastest {step_m * 1e3:g} mm move any controller can make on this rig "
               f"({bound.minimum_time_s * 1e3:.3g} ms into the {band * 100:g} % band), input held per sample")
    return data, {"bound": (caption, figure_bytes(bound_figure(bound)))}


def ratios_to_bound(bound, twin_step):
    """name -> twin settling time / bound (None when either is missing)."""
    minimum = bound["minimum_time_s"]
    return {name: (None if minimum is None or step["settling_time_s"] is None else step["settling_time_s"] / minimum)
            for name, step in twin_step.items()}
