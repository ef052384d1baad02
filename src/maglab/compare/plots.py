"""The residual figure of a comparison: gap and control of the log, the nominal twin and the fitted twin, and
the residuals (log minus twin) below."""

from matplotlib.figure import Figure


def residual_figure(comparison):
    """A matplotlib Figure of ``comparison`` (a maglab.compare.comparison.Comparison): gap (mm), control (V),
    gap residual (um) and control residual (V) against time (s)."""
    s = comparison.series
    t = s["time_s"]
    figure = Figure(figsize=(8.0, 9.0), layout="constrained")
    axes = figure.subplots(4, 1, sharex=True)
    axes[0].plot(t, s["reference_m"] * 1e3, color="0.6", lw=0.8, label="reference")
    axes[0].plot(t, s["log_gap_m"] * 1e3, lw=0.8, label="log")
    axes[0].plot(t, s["twin_gap_m"] * 1e3, lw=0.8, label="twin (nominal)")
    axes[0].plot(t, s["fitted_gap_m"] * 1e3, lw=0.8, ls="--", label="twin (fitted)")
    axes[0].set_ylabel("measured gap (mm)")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, s["log_control_V"], lw=0.6, label="log")
    axes[1].plot(t, s["twin_control_V"], lw=0.6, label="twin (nominal)")
    axes[1].plot(t, s["fitted_control_V"], lw=0.6, ls="--", label="twin (fitted)")
    axes[1].set_ylabel("control (V)")
    axes[2].plot(t, (s["log_gap_m"] - s["twin_gap_m"]) * 1e6, lw=0.6, label="log - nominal twin")
    axes[2].plot(t, (s["log_gap_m"] - s["fitted_gap_m"]) * 1e6, lw=0.6, label="log - fitted twin")
    axes[2].set_ylabel("gap residual (um)")
    axes[2].legend(fontsize=8)
    axes[3].plot(t, s["log_control_V"] - s["twin_control_V"], lw=0.6, label="log - nominal twin")
    axes[3].plot(t, s["log_control_V"] - s["fitted_control_V"], lw=0.6, label="log - fitted twin")
    axes[3].set_ylabel("control residual (V)")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    figure.suptitle(f"{comparison.log.source} against the twin of {comparison.scenario_name}", fontsize=10)
    return figure
