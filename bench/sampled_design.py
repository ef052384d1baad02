"""Issue 11's Must-show: on the McGill twin at Ts = 10 ms with the 0-24 V driver, a maglab design that settles a
1 mm step in <= 60 ms (2 % band) with <= 2 % overshoot and no static error, within 1.5x of the sampled
minimum-time bound, whose sampled loop has PM >= 35 deg and Ms <= 6 dB. Prints what each route reaches, the
requirement(s) it misses and by how much, and writes bench/results/sampled_design.json.

    PYTHONPATH=src python bench/sampled_design.py

The twin: the rig's capacitive sensor at its 100 Hz bandwidth (thesis ch. 2), no delay, ADC +-5 V 16 bits, DAC
+-10 V 16 bits, the driver's 0-24 V, anti-windup with the controller output limited to the driver's input range
around u0 (maglab.judge.TwinLoop). "No static error": integral action (the sampled loop's final value is 1) and
|z0 + step - final gap| <= 0.1 % of the step on a 1 s twin run (the ADC's step is 0.34 % of it).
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
from maglab.design.specs import Specs
from maglab.judge import TwinLoop, judged_model_following, trajectory_step, twin_judge, twin_step
from maglab.plant import linearize
from maglab.rig import load_rig

PERIOD_S, STEP_M, SENSOR_HZ = 0.01, 0.001, 100.0
LIMITS = {"settling_time_s": 0.060, "overshoot_pct": 2.0, "steady_state_error": 0.001, "pm_min_deg": 35.0,
          "ms_max_db": 6.0}
BOUND_RATIO = 1.5
FILTER_GAP_OFFSETS = (-2.0, -1.5, -1.25, -1.0, -0.75, -0.5, -0.25)  # the filter's plant at z0 + offset * step
MODEL_BANDWIDTHS_RAD_S = (160.0, 180.0, 200.0, 220.0, 260.0, 300.0)
INPUT_FRACTIONS = (0.6, 0.8, 0.9)   # route C: share of the driver's range the planned move may use


def misses(row, bound_s):
    """Requirement -> (value, limit) for every requirement ``row`` misses."""
    out = {}
    checks = (("settling_time_s", row["twin_settling_s"], "max"), ("overshoot_pct", row["twin_overshoot_pct"], "max"),
              ("steady_state_error", row["twin_static_error"], "max"), ("pm_min_deg", row["pm_deg"], "min"),
              ("ms_max_db", row["ms_db"], "max"))
    for name, value, sense in checks:
        limit = LIMITS[name]
        if value is None or (value > limit if sense == "max" else value < limit):
            out[name] = (value, limit)
    ratio = None if row["twin_settling_s"] is None else row["twin_settling_s"] / bound_s
    if ratio is None or ratio > BOUND_RATIO:
        out["bound_ratio"] = (ratio, BOUND_RATIO)
    return out


def describe(design, loop, label, kind):
    twin = twin_step(loop, design.controller, design.prefilter)
    return {"route": label, "kind": kind, "controller": design.expression,
            "prefilter": None if design.prefilter is None else str(design.prefilter),
            "twin_settling_s": twin["settling_time_s"], "twin_overshoot_pct": twin["overshoot_pct"],
            "twin_static_error": twin["steady_state_error"], "peak_voltage_per_mm_V": twin["peak_voltage_per_mm_V"],
            "peak_coil_voltage_V": twin["peak_coil_voltage_V"], "driver_saturation_s": twin["driver_saturation_s"]}


def main():
    warnings.simplefilter("ignore")
    start = time.time()
    rig = load_rig("mcgill-2015")
    plant = linearize(rig, rig.z0_m).tf
    loop = TwinLoop(rig, STEP_M, sensor_bandwidth_Hz=SENSOR_HZ)
    low, high = loop.control_limits_V()
    headroom = min(-low, high)
    bound = minimum_time_bound(rig, STEP_M, period_s=PERIOD_S)
    bound_s = bound.minimum_time_s
    print(f"sampled minimum-time bound: {bound_s * 1e3:.2f} ms (1.5x = {1.5 * bound_s * 1e3:.2f} ms); controller "
          f"output range around u0: [{low:.3f}, {high:.3f}] V")
    rows = []

    # Route A: the loop for the margins (PM, Ms, integral action), the step from a model-following filter
    # (limits just inside 35 deg / 6 dB: the fastest loop that keeps them; a wider grid than the library's)
    loop_specs = Specs(pm_min_deg=35.05, ms_max_db=5.98, steady_state_error=0.0, period_s=PERIOD_S,
                       sensor_bandwidth_Hz=SENSOR_HZ, peak_voltage_per_mm_V=headroom)
    # the last loop: seed 1 with peak |u| <= 0.46 V/mm (instead of the 0.465 V headroom): a neighbouring search
    for kind, seed, peak in (("bmethod-i", 0, headroom), ("bmethod-i", 1, headroom), ("bmethod-i", 2, headroom),
                             ("bmethod-w", 0, headroom), ("bmethod-i", 1, 0.46)):
        base = auto_design(kind, plant, loop_specs.replace(peak_voltage_per_mm_V=peak), seed=seed, generations=60)
        design, twin = judged_model_following(base.design, loop, plant, overshoot_pct=LIMITS["overshoot_pct"],
                                              offsets=FILTER_GAP_OFFSETS, bandwidths_rad_s=MODEL_BANDWIDTHS_RAD_S)
        row = describe(design, loop, f"A: margins loop (seed {seed}, peak u <= {peak:.3g} V/mm) + model-following "
                                     "filter", kind)
        row.update(pm_deg=base.sampled.frequency.phase_margin_deg, ms_db=base.sampled.frequency.Ms_db,
                   filter_gap_m=twin["filter_gap_m"], model_bandwidth_rad_s=twin["model_bandwidth_rad_s"])
        row["misses"] = misses(row, bound_s)
        rows.append(row)

    # Route B: everything in one search, judged on the twin (2-DOF: controller + a searched prefilter)
    full = Specs(settling_time_s=LIMITS["settling_time_s"], overshoot_pct=LIMITS["overshoot_pct"],
                 steady_state_error=LIMITS["steady_state_error"], pm_min_deg=LIMITS["pm_min_deg"],
                 ms_max_db=LIMITS["ms_max_db"], period_s=PERIOD_S, sensor_bandwidth_Hz=SENSOR_HZ,
                 peak_voltage_per_mm_V=headroom)
    subsets = {"all": full, "without PM, Ms": full.replace(pm_min_deg=None, ms_max_db=None),
               "without settling": full.replace(settling_time_s=None)}
    for name, specs in subsets.items():
        result = auto_design("bmethod-i", plant, specs, seed=0, judge=twin_judge(loop), prefilter=True,
                             generations=60)
        row = describe(result.design, loop, f"B: one search judged on the twin, specs {name}", "bmethod-i")
        row.update(pm_deg=result.sampled.frequency.phase_margin_deg, ms_db=result.sampled.frequency.Ms_db)
        row["misses"] = misses(row, bound_s)
        rows.append(row)

    # Route C: two degrees of freedom: route A's margins loop tracks a planned move (the minimum-time move of the
    # rig with input_fraction of the driver's range around u0, the rest left to the feedback) fed forward
    base = auto_design("bmethod-i", plant, loop_specs, seed=0, generations=60)
    for fraction in INPUT_FRACTIONS:
        twin = trajectory_step(loop, base.design, input_fraction=fraction)
        row = {"route": f"C: margins loop (seed 0) + planned move fed forward ({fraction:g} of the driver range)",
               "kind": "bmethod-i + trajectory", "controller": base.design.expression, "prefilter": None,
               "twin_settling_s": twin["settling_time_s"], "twin_overshoot_pct": twin["overshoot_pct"],
               "twin_static_error": twin["steady_state_error"],
               "peak_voltage_per_mm_V": twin["peak_voltage_per_mm_V"], "peak_coil_voltage_V": twin["peak_coil_voltage_V"],
               "driver_saturation_s": twin["driver_saturation_s"], "planned_move_s": twin["move_time_s"],
               "pm_deg": base.sampled.frequency.phase_margin_deg, "ms_db": base.sampled.frequency.Ms_db}
        row["misses"] = misses(row, bound_s)
        rows.append(row)

    for row in rows:
        ts = row["twin_settling_s"]
        print(f"{row['route']} [{row['kind']}]: twin {'-' if ts is None else f'{ts * 1e3:.1f}'} ms, "
              f"{row['twin_overshoot_pct']:.2f} % overshoot, static error {100 * row['twin_static_error']:.3f} %, "
              f"PM {row['pm_deg']:.1f} deg, Ms {row['ms_db']:.2f} dB, x{(ts or np.inf) / bound_s:.2f} bound; "
              f"misses: " + (", ".join(f"{k} ({v[0]:.4g} vs {v[1]:g})" for k, v in row["misses"].items())
                             or "nothing"))
    meets = [r for r in rows if not r["misses"]]
    print("MUST-SHOW MET" if meets else "MUST-SHOW NOT MET", f"({time.time() - start:.0f} s)")
    out = Path(__file__).parent / "results"
    out.mkdir(exist_ok=True)
    (out / "sampled_design.json").write_text(json.dumps(
        {"bound_s": bound_s, "limits": LIMITS, "rows": rows, "machine": platform.platform(),
         "python": sys.version.split()[0], "seconds": time.time() - start}, indent=1, default=str))


if __name__ == "__main__":
    main()
