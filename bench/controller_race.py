"""The controller race (issue 11): every design maglab makes, on the McGill twin, 1 mm step, at Ts = 10 ms and
6.6 ms, behind the thesis' sensor bandwidths (100 Hz, ch. 2; 30 Hz, section 8.2) and delays (0 and 1 sample);
writes docs/controller-race.md and bench/results/controller_race.json.

    PYTHONPATH=src python bench/controller_race.py                  # the race (about 5 min)
    PYTHONPATH=src python bench/controller_race.py --markdown-only  # the page again from the saved JSON

Each design is tuned for its own loop (period, sensor lag, delay) against the same specifications (2 % settling
<= 60 ms, overshoot <= 2 %, static error <= 0.1 %, PM >= 35 deg, Ms <= 6 dB, peak |u| within the driver's
range around u0), and judged on the twin (maglab.judge): the metrics are the twin's.
"""

import json
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from maglab.bound import minimum_time_bound
from maglab.design.auto import auto_design
from maglab.design.base import make_design
from maglab.design.pole_placement import pole_placement
from maglab.design.specs import Specs
from maglab.design.thesis import thesis_controller_zpk
from maglab.discrete import discretize
from maglab.discrete.loop import analyze_discrete_loop
from maglab.errors import MaglabError
from maglab.design.feedback_linearization import FeedbackLinearizingController
from maglab.judge import TwinLoop, judged_model_following, trajectory_step, twin_judge, twin_step, twin_step_scenario
from maglab.judge.twin import judged_metrics
from maglab.sim.nonlinear_loop import simulate_nonlinear
from maglab.plant import linearize
from maglab.rig import load_rig

STEP_M = 0.001
CONFIGS = [(T, bw, d) for T in (0.01, 0.0066) for bw in (100.0, 30.0) for d in (0, 1)]
THESIS_MEASURED = {"Method B (H 8.2, measured)": 0.060, "PID (H 8.2, measured)": 0.650}
PLACEMENT_BANDWIDTHS = (20.0, 30.0, 40.0, 60.0)
TRAJECTORY_NAME = "Method B sampled-data + planned move fed forward"
INPUT_FRACTIONS = (0.6, 0.8, 0.9)           # 2-DOF: share of the driver range the planned move may use
FL_SETTLING_S = (0.06, 0.1, 0.15)           # feedback linearization: the chain's settling times tried
ROOT = Path(__file__).resolve().parents[1]


def specs_for(period, bandwidth, delay, headroom):
    return Specs(settling_time_s=0.06, overshoot_pct=2.0, steady_state_error=0.001, pm_min_deg=35.0, ms_max_db=6.0,
                 peak_voltage_per_mm_V=headroom, period_s=period, sensor_bandwidth_Hz=bandwidth,
                 delay_samples=delay)


def sampled_margins(design, plant, period, bandwidth, delay):
    deq = discretize(design.controller, period, method="tustin")
    a = analyze_discrete_loop(deq, plant, delay_samples=delay, sensor_bandwidth_Hz=bandwidth)
    return a.frequency.phase_margin_deg if a.stable else None, a.frequency.Ms_db if a.stable else None


def row_of(name, design, loop, plant, period, bandwidth, delay, twin=None):
    try:
        twin = twin if twin is not None else twin_step(loop, design.controller, design.prefilter)
    except MaglabError as error:
        return {"design": name, "refused": str(error).split(":")[0]}
    pm, ms = sampled_margins(design, plant, period, bandwidth, delay)
    return {"design": name, "settling_s": twin["settling_time_s"], "overshoot_pct": twin["overshoot_pct"],
            "static_error": twin["steady_state_error"], "peak_u_V": twin["peak_voltage_per_mm_V"],
            "peak_coil_V": twin["peak_coil_voltage_V"], "saturation_s": twin["driver_saturation_s"],
            "pm_deg": pm, "ms_db": ms, "controller": design.expression}


def trajectory_row(design, loop, plant, period, bandwidth, delay):
    """The margins loop tracking a planned move fed forward (maglab.judge.trajectory_step), the best of
    INPUT_FRACTIONS of the driver range by twin settling with overshoot <= 2 %."""
    best = None
    for fraction in INPUT_FRACTIONS:
        twin = trajectory_step(loop, design, input_fraction=fraction)
        key = (twin["overshoot_pct"] is None or twin["overshoot_pct"] > 2.0, twin["settling_time_s"] or np.inf)
        if best is None or key < best[0]:
            best = (key, fraction, twin)
    _, fraction, twin = best
    return row_of(f"{TRAJECTORY_NAME} (2-DOF, {fraction:g} of the range)", design,
                  loop, plant, period, bandwidth, delay, twin)


def feedback_linearization_row(loop):
    """The feedback-linearizing controller (annex II) on the twin: the fastest chain settling of FL_SETTLING_S
    with overshoot <= 2 %; a nonlinear law, so no PM or Ms."""
    best = None
    scenario = twin_step_scenario(loop, thesis_controller_zpk("4.88"))  # its [controller] is not used
    for settling in FL_SETTLING_S:
        try:
            controller = FeedbackLinearizingController(loop.rig, settling, period_s=loop.sample_period_s)
            twin = judged_metrics(loop, simulate_nonlinear(scenario, controller))
        except MaglabError:
            continue
        row = {"design": f"feedback linearization (annex II, chain settling {settling * 1e3:g} ms)",
               "settling_s": twin["settling_time_s"], "overshoot_pct": twin["overshoot_pct"],
               "static_error": twin["steady_state_error"], "peak_u_V": twin["peak_voltage_per_mm_V"],
               "peak_coil_V": twin["peak_coil_voltage_V"], "saturation_s": twin["driver_saturation_s"],
               "pm_deg": None, "ms_db": None, "controller": "nonlinear"}
        key = (row["overshoot_pct"] is None or row["overshoot_pct"] > 2.0, row["settling_s"] or np.inf)
        if best is None or key < best[0]:
            best = (key, row)
    return best[1] if best else {"design": "feedback linearization (annex II)", "refused": "no chain design"}


def race_config(rig, plant, period, bandwidth, delay):
    loop = TwinLoop(rig, STEP_M, sensor_bandwidth_Hz=bandwidth, delay_samples=delay, period_s=period)
    low, high = loop.control_limits_V()
    specs = specs_for(period, bandwidth, delay, min(-low, high))
    judge = twin_judge(loop)
    rows = []
    for kind, name in (("pd", "PD"), ("pid", "PID"), ("lead", "lead/lag")):
        # PD and lead/lag have no integrator: a static-error limit would only buy DC gain at the margins' cost
        own = specs if kind == "pid" else specs.replace(steady_state_error=None)
        try:
            result = auto_design(kind, plant, own, seed=0, judge=judge, prefilter=True, generations=20)
            rows.append(row_of(name, result.design, loop, plant, period, bandwidth, delay))
        except MaglabError as error:
            rows.append({"design": name, "refused": str(error)[:80]})
    thesis = make_design("thesis-4.88", plant, thesis_controller_zpk("4.88"), {}, {}, analyze=False)
    rows.append(row_of("Method B, continuous then Tustin (H 4.88)", thesis, loop, plant, period, bandwidth, delay))
    margin_specs = Specs(pm_min_deg=35.5, ms_max_db=5.9, steady_state_error=0.0, period_s=period,
                         sensor_bandwidth_Hz=bandwidth, delay_samples=delay, peak_voltage_per_mm_V=min(-low, high))
    for kind, name in (("bmethod-i", "Method B sampled-data + model filter"),
                       ("bmethod-w", "Method B w-plane + model filter")):
        try:
            base = auto_design(kind, plant, margin_specs, seed=0)
            design, twin = judged_model_following(base.design, loop, plant, delay_samples=delay)
            rows.append(row_of(name, design, loop, plant, period, bandwidth, delay, twin))
        except MaglabError as error:
            rows.append({"design": name, "refused": str(error)[:80]})
            continue
        if kind == "bmethod-i":
            rows.append(trajectory_row(base.design, loop, plant, period, bandwidth, delay))
    rows.append(feedback_linearization_row(loop))
    best = None
    for w in PLACEMENT_BANDWIDTHS:
        try:
            design = pole_placement(plant, period, w, damping=1.0, delay_samples=delay, sensor_bandwidth_Hz=bandwidth)
        except MaglabError:
            continue
        row = row_of("discrete pole placement (RST)", design, loop, plant, period, bandwidth, delay)
        key = (row.get("overshoot_pct") is None or row["overshoot_pct"] > 2.0, row.get("settling_s") or np.inf)
        if best is None or key < best[0]:
            best = (key, row)
    rows.append(best[1] if best else {"design": "discrete pole placement (RST)", "refused": "no placement"})
    return rows


def bound_of(row, bounds, period, delay):
    """The bound a row is measured against: a planned move fed forward does not wait for a measurement (the
    delay is the sensor's), so its bound is the no-delay one; every other design's is the configuration's."""
    return bounds[(period, 0 if row["design"].startswith(TRAJECTORY_NAME) else delay)]


def fmt(value, scale=1.0, digits=1):
    return "-" if value is None else f"{value * scale:.{digits}f}"


def winners(results, bounds):
    """Lines naming, per configuration, the fastest design that keeps overshoot <= 2 % and static error
    <= 0.5 % (at the end of the 1 s run; the ADC's step is 0.34 %) on the twin, with its margins."""
    lines = ["## Reading", "",
             "Per configuration, the fastest twin step with overshoot <= 2 % and static error <= 0.5 % after 1 s "
             "(the ADC's step is 0.34 %; any margins):",
             ""]
    for (period, bandwidth, delay), rows in results:
        ok = [r for r in rows if "refused" not in r and r["settling_s"] is not None and r["overshoot_pct"] <= 2.0
              and r["static_error"] is not None and r["static_error"] <= 0.005]
        head = f"- Ts = {period * 1e3:g} ms, {bandwidth:g} Hz, delay {delay}: "
        if not ok:
            lines.append(head + "none")
            continue
        best = min(ok, key=lambda r: r["settling_s"])
        lines.append(head + f"{best['design']}, {best['settling_s'] * 1e3:.1f} ms "
                     f"({best['settling_s'] / bound_of(best, bounds, period, delay):.2f}x the bound), "
                     f"PM {fmt(best['pm_deg'])} deg, "
                     f"Ms {fmt(best['ms_db'], 1, 2)} dB")
    return lines + [""]


def markdown(results, bounds, seconds):
    lines = ["# The controller race (McGill twin, 1 mm step)", "",
             "Regenerate with `PYTHONPATH=src python bench/controller_race.py` (writes this page and "
             "`bench/results/controller_race.json`).", "",
             "Every design is tuned for its own loop (period, the sensor's first-order bandwidth, the delay) "
             "against the same specifications: 2 % settling <= 60 ms, overshoot <= 2 %, static error <= 0.1 %, "
             "sampled PM >= 35 deg, Ms <= 6 dB, peak |u| within the driver's input range around u0 (the 0-24 V "
             "amplifier: -0.465 V / +0.508 V at 6 mm). PD, PID and lead/lag: `auto_design` with a searched "
             "reference prefilter and the twin as the judge (PD and lead/lag have no integrator: their specs omit "
             "the static error, which is reported). Method B sampled-data / w-plane: `auto_design` "
             "(`bmethod-i` / `bmethod-w`) for the margins, then the model-following reference filter picked on "
             "the twin (`maglab.judge.judged_model_following`). 2-DOF: the same `bmethod-i` loop tracking a planned "
             "move fed forward (`maglab.judge.trajectory_step`: the minimum-time move of the rig with 0.6, 0.8 or "
             "0.9 of the driver's range around u0, the rest left to the feedback; its PM/Ms are the loop's). "
             "Pole placement: `pole_placement` (RST, "
             "damping 1, the others at z = 0), the best of 20-60 rad/s on the twin. The H 4.88 controller is the "
             "thesis' Method B designed in continuous time, Tustin at the period. Feedback linearization: "
             "`FeedbackLinearizingController` (annex II, the chain's settling 60, 100 or 150 ms, the best on the "
             "twin; a nonlinear law: no PM or Ms).", "",
             "Metrics are the twin's (true gap, 2 % band of the step, from the step; static error against the "
             "commanded gap after 1 s); PM/Ms are the sampled loop's (with the sensor lag and delay); "
             "x bound = twin settling / `minimum_time_bound(rig, 1 mm, period_s, delay_samples)`, except for the "
             "2-DOF rows: their planned input does not wait for a measurement (the delay here is the sensor's), "
             "so they are measured against the no-delay bound. The thesis' "
             "measured results (H 8.2): Method B 60 ms (6.6 to 10 ms sampling, no overshoot), PID 650 ms "
             "(46 % overshoot).", ""]
    lines += winners(results, bounds)
    for (period, bandwidth, delay), rows in results:
        bound = bounds[(period, delay)]
        lines += [f"## Ts = {period * 1e3:g} ms, sensor {bandwidth:g} Hz, delay {delay} sample(s) "
                  f"(bound {bound * 1e3:.2f} ms)", "",
                  "| design | settling (ms) | overshoot (%) | static error (%) | peak u (V) | peak coil (V) | "
                  "PM (deg) | Ms (dB) | x bound |", "|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if "refused" in r:
                lines.append(f"| {r['design']} | refused: {r['refused']} | | | | | | | |")
                continue
            ratio = None if r["settling_s"] is None else r["settling_s"] / bound_of(r, bounds, period, delay)
            lines.append(f"| {r['design']} | {fmt(r['settling_s'], 1e3)} | {fmt(r['overshoot_pct'], 1, 2)} | "
                         f"{fmt(r['static_error'], 100, 3)} | {fmt(r['peak_u_V'], 1, 3)} | "
                         f"{fmt(r['peak_coil_V'], 1, 1)} | {fmt(r['pm_deg'])} | {fmt(r['ms_db'], 1, 2)} | "
                         f"{fmt(ratio, 1, 2)} |")
        for name, value in THESIS_MEASURED.items():
            lines.append(f"| {name} | {value * 1e3:.0f} | | | | | | | {value / bound:.2f} |")
        lines.append("")
    lines += [f"Machine: {platform.platform()}, Python {sys.version.split()[0]}; run time {seconds:.0f} s.", ""]
    return "\n".join(lines)


def main():
    warnings.simplefilter("ignore")
    out = ROOT / "bench" / "results"
    if "--markdown-only" in sys.argv[1:]:
        data = json.loads((out / "controller_race.json").read_text())
        bounds = {tuple(float(x) if i == 0 else int(x) for i, x in enumerate(k.split(":"))): v
                  for k, v in data["bounds_s"].items()}
        results = [((r["period_s"], r["sensor_bandwidth_Hz"], r["delay_samples"]), r["rows"]) for r in data["results"]]
        (ROOT / "docs" / "controller-race.md").write_text(markdown(results, bounds, data["seconds"]))
        return
    start = time.time()
    rig = load_rig("mcgill-2015")
    plant = linearize(rig, rig.z0_m).tf
    bounds = {(T, d): minimum_time_bound(rig, STEP_M, period_s=T, delay_samples=d).minimum_time_s
              for T in (0.01, 0.0066) for d in (0, 1)}
    results = []
    for period, bandwidth, delay in CONFIGS:
        rows = race_config(rig, plant, period, bandwidth, delay)
        results.append(((period, bandwidth, delay), rows))
        print(f"T = {period} s, {bandwidth} Hz, delay {delay}: done ({time.time() - start:.0f} s)", flush=True)
    seconds = time.time() - start
    (ROOT / "docs" / "controller-race.md").write_text(markdown(results, bounds, seconds))
    out.mkdir(exist_ok=True)
    (out / "controller_race.json").write_text(json.dumps(
        {"bounds_s": {f"{k[0]}:{k[1]}": v for k, v in bounds.items()},
         "results": [{"period_s": k[0], "sensor_bandwidth_Hz": k[1], "delay_samples": k[2], "rows": rows}
                     for k, rows in results], "seconds": seconds}, indent=1, default=str))


if __name__ == "__main__":
    main()
