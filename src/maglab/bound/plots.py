"""Figure of a minimum-time bound: gap with its settling band, coil current, driver input, against time."""

import numpy as np
from matplotlib.figure import Figure


def bound_figure(bound):
    """A matplotlib Figure of a :class:`~maglab.bound.MinimumTimeBound`: gap (mm) with the band and the bound,
    coil current (A), driver input (V) per input piece."""
    fig = Figure(figsize=(8, 8))
    axes = fig.subplots(3, 1, sharex=True)
    t_ms = bound.t_s * 1e3
    low, high = (bound.target_m - bound.band_m) * 1e3, (bound.target_m + bound.band_m) * 1e3
    axes[0].axhspan(low, high, color="tab:green", alpha=0.25, label=f"{100 * bound.band:g} % band")
    axes[0].plot(t_ms, bound.z_m * 1e3, label="gap")
    axes[0].axvline(bound.minimum_time_s * 1e3, color="k", ls="--",
                    label=f"bound {bound.minimum_time_s * 1e3:.2f} ms")
    axes[0].set_ylabel("gap (mm)")
    axes[0].invert_yaxis()
    axes[0].legend(loc="best")
    axes[1].plot(t_ms, bound.i_A)
    axes[1].set_ylabel("coil current (A)")
    edges = np.append(bound.input_t_s, bound.t_s[-1]) * 1e3
    axes[2].stairs(bound.input_V, edges)
    axes[2].set_ylabel("driver input (V)")
    axes[2].set_xlabel("time (ms)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    grid = "continuous input" if bound.period_s is None else f"input held per {bound.period_s * 1e3:g} ms sample"
    fig.suptitle(f"{bound.rig_name}: minimum-time {bound.step_m * 1e3:g} mm step, {grid}")
    fig.tight_layout()
    return fig

