"""Figure of a 2-DOF step (:class:`maglab.judge.trajectory.TrackedStep`): gap and driver input on the twin, with
the planned move fed forward and with the loop alone, the plan and the settling band."""

import numpy as np
from matplotlib.figure import Figure

from maglab.judge.twin import STEP_TIME_S


def tracked_step_figure(tracked):
    """The figure of a :class:`~maglab.judge.trajectory.TrackedStep` (see :func:`two_step_figure`)."""
    return two_step_figure(tracked.trajectory, tracked.tracked, tracked.loop_alone, tracked.bound_s,
                           f"{tracked.rig_name}: {tracked.step_m * 1e3:g} mm step at Ts = {tracked.period_s * 1e3:g} ms")


def two_step_figure(plan, tracked, alone, bound_s, title):
    """A matplotlib Figure: gap (mm) with the 2 % band and the bound's time (s) marked, driver input (V), against
    the time from the step (ms), for the twin step with the planned move ``plan`` fed forward and without it (the
    dicts of :func:`maglab.judge.trajectory_step` and :func:`maglab.judge.twin_step`)."""
    fig = Figure(figsize=(8, 6.5))
    gap_ax, input_ax = fig.subplots(2, 1, sharex=True)
    step_m = plan.target_m - plan.z0_m
    target_mm, band_mm = plan.target_m * 1e3, 0.02 * abs(step_m) * 1e3
    gap_ax.axhspan(target_mm - band_mm, target_mm + band_mm, color="tab:green", alpha=0.2, label="2 % band")
    for label, step in (("move fed forward (2-DOF)", tracked), ("loop alone", alone)):
        series = step["result"].series
        t_ms = (series["time_s"] - STEP_TIME_S) * 1e3
        gap_ax.plot(t_ms, series["gap_m"] * 1e3, label=label, drawstyle="default")
        input_ax.step(t_ms, series["driver_input_V"], where="post", label=label)
    bound = plan.bound
    gap_ax.plot(bound.t_s * 1e3, bound.z_m * 1e3, "k:", lw=1, label="planned move")
    input_ax.step(plan.period_s * np.arange(plan.input_V.size) * 1e3, plan.input_V, "k:", where="post", lw=1,
                  label="planned input")
    gap_ax.axvline(bound_s * 1e3, color="k", ls="--", lw=0.8, label=f"minimum-time bound {bound_s * 1e3:.1f} ms")
    gap_ax.set_xlim(-20.0, max(200.0, 4 * bound_s * 1e3))
    gap_ax.invert_yaxis()
    gap_ax.set_ylabel("gap (mm)")
    input_ax.set_ylabel("driver input (V)")
    input_ax.set_xlabel("time from the step (ms)")
    for ax in (gap_ax, input_ax):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
