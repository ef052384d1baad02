"""Tables and figures of a tuning result: CSV text of candidate lists, the Pareto front settling time vs Cmax (PNG)."""

import csv
import io

import numpy as np

from maglab.lti.batch import METRIC_NAMES
from maglab.plotting import figure_bytes


def candidates_csv(candidates):
    """CSV text: rank, the parameters, every batch metric, and the violated constraints (';'-separated)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    if not candidates:
        writer.writerow(["rank"])
        return buffer.getvalue()
    names = list(candidates[0]["parameters"])
    writer.writerow(["rank", *names, *METRIC_NAMES, "violated"])
    for rank, c in enumerate(candidates, start=1):
        metrics = [c["metrics"][n] for n in METRIC_NAMES]
        writer.writerow([rank, *(repr(float(c["parameters"][n])) for n in names),
                         *(repr(float(v)) if not isinstance(v, bool) else str(v) for v in metrics),
                         ";".join(c["violated"])])
    return buffer.getvalue()


def pareto_png(result):
    """PNG bytes: the Pareto front (settling time in ms vs Cmax in dB), the best design and the Cmax limit."""
    from matplotlib.figure import Figure  # here: `maglab tune` without --out draws nothing (start-up time)

    fig = Figure(figsize=(6.4, 4.2), dpi=110)
    ax = fig.subplots()
    front = result.pareto
    if front:
        cmax_db = [20 * np.log10(c["metrics"]["cmax"]) for c in front]
        ts_ms = [1e3 * c["metrics"][result.objective] for c in front]
        ax.step(cmax_db, ts_ms, where="post", color="tab:blue", lw=1.2)
        ax.plot(cmax_db, ts_ms, "o", color="tab:blue", ms=3.5, label=f"Pareto front ({len(front)} designs)")
    if result.best is not None:
        m = result.best["metrics"]
        ax.plot([20 * np.log10(m["cmax"])], [1e3 * m[result.objective]], "*", color="tab:red", ms=12,
                label="best under all constraints")
    limit = result.constraints.get("cmax_max")
    if limit:
        ax.axvline(20 * np.log10(limit), color="gray", ls="--", lw=1, label=f"Cmax limit {20 * np.log10(limit):.1f} dB")
    band = "2 %" if result.objective.endswith("2pct_s") else "5 %"
    ax.set_xlabel("Cmax = ||C||inf (dB)")
    ax.set_ylabel(f"settling time, {band} band (ms)")
    ax.set_title(f"{result.family['name']}: {result.method}, {result.evaluated} candidates")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return figure_bytes(fig, "png")
