"""The report's two-degree-of-freedom view: each design's loop tracking the rig's planned move fed forward
(:func:`maglab.judge.trajectory_step`), on the twin judge's loop of the report's rig at its period.

The move is planned once (the minimum-time move with :data:`INPUT_FRACTION` of the driver's range, the rest left to
the feedback) and fed to every design; the loop, and so each design's margins, is unchanged.
"""

from maglab.errors import MaglabError
from maglab.judge import TwinLoop, trajectory_step, twin_step
from maglab.judge.plots import two_step_figure
from maglab.judge.trajectory import planned_move
from maglab.plotting import figure_bytes

INPUT_FRACTION = 0.8
_KEYS = ("settling_time_s", "overshoot_pct", "steady_state_error", "peak_coil_voltage_V", "driver_saturation_s",
         "levitated")


def report_tracking(rig, designs, step_m, bound_s, progress):
    """(report.json's ``tracking`` dict, figures dict) for a ``step_m`` (m) step on ``rig``; ``bound_s`` the
    report's minimum-time bound (s, or None). A rig where no move can be planned gets a ``reason``."""
    progress(f"two degrees of freedom: the planned move ({INPUT_FRACTION:g} of the driver range) fed forward")
    loop = TwinLoop(rig, step_m)
    try:
        plan = planned_move(loop, INPUT_FRACTION)
    except MaglabError as error:
        return {"input_fraction": INPUT_FRACTION, "move_time_s": None, "reason": str(error), "designs": {}}, {}
    entries, steps = {}, {}
    for name, design in designs.items():
        try:
            step = trajectory_step(loop, design, trajectory=plan)
        except MaglabError as error:   # the twin refuses the design's loop (unstable at this period)
            entries[name] = dict.fromkeys(_KEYS) | {"ratio_to_bound": None, "reason": str(error)}
            continue
        steps[name] = step
        settling = step["settling_time_s"]
        entries[name] = {key: step[key] for key in _KEYS} | {
            "ratio_to_bound": None if settling is None or bound_s is None else settling / bound_s, "reason": None}
    data = {"input_fraction": INPUT_FRACTION, "move_time_s": plan.move_time_s, "reason": None, "designs": entries}
    settled = {name: s["settling_time_s"] for name, s in steps.items() if s["settling_time_s"] is not None}
    if not settled or bound_s is None:
        return data, {}
    best = min(settled, key=settled.get)
    alone = twin_step(loop, designs[best].controller)
    figure = two_step_figure(plan, steps[best], alone, bound_s,
                             f"{rig.name}: {best}, {step_m * 1e3:g} mm step, planned move fed forward")
    caption = (f"Two degrees of freedom: {best}'s loop tracking the planned move (fed forward) and the same loop "
               "alone on a plain step, with the minimum-time bound")
    return data, {"tracking": (caption, figure_bytes(figure))}
