"""The main job, computed: identify, linearize, design, analyse, discretize, simulate and compare.

:func:`run_report` returns a :class:`ReportResult` (plain data for ``report.json`` plus the figures); the
rendering lives in :mod:`maglab.report.render`. Everything is computed with the library's public functions, so
the numbers are those of ``maglab analyze`` / ``maglab discretize`` / ``maglab simulate`` for the same designs.
"""

import warnings
from dataclasses import dataclass, field

from maglab.design import lag_prefilter, pd_filtered, pid_pole_placement
from maglab.design.thesis import J21, TABLE43_K, TABLE43_OMEGA2, thesis_bmethod
from maglab.design.tune import Constraints, differential_evolution_search
from maglab.design.tune_families import MethodBZeroErrorFamily
from maglab.discrete import SamplingRuleWarning, discretize
from maglab.discrete.loop import analyze_discrete_loop
from maglab.identify import identify_force_field, residual_plot_png
from maglab.lti.text import to_expression
from maglab.plant import linearize
from maglab.report import figures
from maglab.report.reproduce import reproduction_rows
from maglab.rig import bundled_data_path, load_rig
from maglab.rig.summary import rig_summary
from maglab.sim.scenario import load_scenario, scenario_from_dict
from maglab.sim.simulator import simulate

# The report's design limits (stated in the report): Mudry's t_reg and zeta for the PD and PID pole placement;
# Method B tuned for the shortest 2 % settling under Cmax and PM limits, its overshoot removed by a lag prefilter.
MUDRY_SETTLING_S = 0.1
MUDRY_ZETA = 0.7
CMAX_LIMIT_DB = 90.0
PM_LIMIT_DEG = 45.0
PREFILTER_OVERSHOOT_PCT = 2.0
TUNE_BOUNDS = {"ks": (100.0, 3000.0), "s1_rad_per_s": (0.5, 50.0), "p1_rad_per_s": (0.001, 1.0)}
TUNE_GENERATIONS = 40
STEP_M = 0.001
DISTURBANCE_FORCE_N = 0.01          # a 10 mN downward force step (about 9 % of the McGill ball's weight)
BAND = 0.02
MIN_TWIN_DURATION_S = 1.0
MAX_TWIN_DURATION_S = 20.0


@dataclass(frozen=True)
class ReportResult:
    """What the report says: ``data`` is report.json, ``figures`` name -> (caption, PNG bytes)."""

    data: dict
    figures: dict = field(default_factory=dict)


def _identification(progress):
    progress("identification: Mudry's force field (shipped CSV)")
    path = bundled_data_path("mudry_force_field.csv")
    heig = load_rig("heig-vd-2008")
    result = identify_force_field(path, tau_s=0.022, resistance_ohm=heig.coil_resistance_ohm)
    data = result.to_dict()
    data["rig_file_values"] = {"L0_H": heig.magnet.L0_H, "gamma": heig.magnet.gamma, "a_m": heig.magnet.a_m,
                               "delta_L_max_H": heig.magnet.delta_L_max_H}
    return data, ("Residuals of the force-field fits (Mudry's data)", residual_plot_png(result))


def _designs(plant, progress):
    """(name -> Design, notes): Mudry-style PD, PID by pole placement, tuned Method B with a lag prefilter,
    and the thesis' J21 design for reference."""
    omega_n = 3.0 / (MUDRY_ZETA * MUDRY_SETTLING_S)
    designs, notes = {}, {}
    progress("design: PD with derivative filter (Mudry's t_reg = 0.1 s, zeta = 0.7)")
    designs["PD"] = pd_filtered(plant, MUDRY_ZETA, omega_n)
    notes["PD"] = (f"PD with derivative filter (N = 10) placing Mudry's pole pair zeta = {MUDRY_ZETA}, "
                   f"omega_n = 3/(zeta t_reg) = {omega_n:.1f} rad/s on the third-order plant.")
    progress("design: PID by pole placement")
    designs["PID"] = pid_pole_placement(plant, MUDRY_ZETA, omega_n)
    notes["PID"] = (f"PID with derivative filter by pole placement: zeta = {MUDRY_ZETA}, omega_n = {omega_n:.1f} "
                    "rad/s and a real pole at -omega_n.")
    progress("design: Method B as in the thesis (Table 4.4, J21)")
    designs["Method B (thesis J21)"] = thesis_bmethod(leads=(J21,), plant=plant)
    notes["Method B (thesis J21)"] = ("Generalized Method B with the thesis' parameters (Ks = 270, J11 = "
                                      "(1 + s/3)/(1 + s/0.019), J21, w2 = 3000, k = 3) on this rig's P(s).")
    family = MethodBZeroErrorFamily(plant, w2_rad_per_s=TABLE43_OMEGA2, k=TABLE43_K, lead=J21)
    constraints = Constraints(cmax_max=10 ** (CMAX_LIMIT_DB / 20.0), pm_min_deg=PM_LIMIT_DEG)

    def tune_progress(generation, total):
        if generation in (1, total) or generation % 10 == 0:
            progress(f"tuning Method B: generation {generation}/{total}")

    tuned = differential_evolution_search(family, TUNE_BOUNDS, constraints, seed=0, maxiter=TUNE_GENERATIONS,
                                          progress=tune_progress).require_feasible()
    best = tuned.best["parameters"]
    loop_design = thesis_bmethod(leads=(J21,), ks=best["ks"], plant=plant,
                                 static_error_lag=(best["s1_rad_per_s"], best["p1_rad_per_s"]))
    progress("design: lag prefilter for the tuned Method B")
    designs["Method B tuned + prefilter"] = lag_prefilter(loop_design, band=BAND,
                                                          max_overshoot_pct=PREFILTER_OVERSHOOT_PCT)
    notes["Method B tuned + prefilter"] = (
        f"Method B (zero static error, J21 lead) tuned by differential evolution (seed 0, {tuned.evaluated} "
        f"candidates) for the shortest 2 % settling under Cmax <= {CMAX_LIMIT_DB:g} dB and PM >= "
        f"{PM_LIMIT_DEG:g} deg: Ks = {best['ks']:.4g}, s1 = {best['s1_rad_per_s']:.4g} rad/s, p1 = "
        f"{best['p1_rad_per_s']:.4g} rad/s; then a lag prefilter (zero and pole optimized) keeps the overshoot "
        f"below {PREFILTER_OVERSHOOT_PCT:g} %.")
    return designs, notes, tuned.to_dict()


def _analysis_row(design):
    a = design.analysis
    step, margins, norms = a.step, a.margins, a.controller
    lower = [g.db for g in margins.gain_margins if g.kind == "lower"]
    upper = [g.db for g in margins.gain_margins if g.kind == "upper"]
    return {
        "closed_loop_stable": a.closed_loop_stable,
        "settling_time_s": step.settling_time_s, "settling_band": step.settling_band,
        "overshoot_pct": step.overshoot_pct, "rise_time_s": step.rise_time_s, "peak_time_s": step.peak_time_s,
        "final_value": step.final_value, "steady_state_error": step.steady_state_error,
        "gain_margin_db": margins.gain_margin_db, "gain_margins_lower_db": lower, "gain_margins_upper_db": upper,
        "phase_margin_deg": margins.phase_margin_deg, "w_c_rad_s": margins.w_c_rad_s, "Ms_db": margins.Ms_db,
        "Cmax": norms.hinf, "Cmax_db": norms.hinf_db,
        "peak_control_V_per_m": a.control_effort.peak_abs if a.control_effort is not None else None,
        "nyquist": a.nyquist.to_dict(),
    }


def _discretization(designs, plant, period_s, progress):
    out = {}
    for name, design in designs.items():
        progress(f"discretize: {name} at Ts = {period_s * 1e3:g} ms (Tustin)")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SamplingRuleWarning)
            deq = discretize(design.controller, period_s, method="tustin")
        rule = [str(w.message) for w in caught if issubclass(w.category, SamplingRuleWarning)]
        prefilter = None if design.prefilter is None else discretize(design.prefilter, period_s, method="tustin")
        sampled = analyze_discrete_loop(deq, plant, band=BAND, prefilter=prefilter)
        out[name] = {
            "sections": len(deq.sections), "sampling_rule": rule[0] if rule else "met",
            "stable": sampled.stable, "max_pole_magnitude": sampled.max_pole_magnitude,
            "settling_time_s": sampled.step.settling_time_s, "overshoot_pct": sampled.step.overshoot_pct,
            "phase_margin_deg": sampled.frequency.phase_margin_deg, "Ms_db": sampled.frequency.Ms_db,
            "difference_equation": deq.to_dict(),
        }
    return out


def controller_expression(design):
    """The design's controller as zpk text (from its well-conditioned zpk when the designer kept one)."""
    return to_expression(design.controller_zpk if design.controller_zpk is not None else design.controller)


def _scenario_with(rig, design, kind, duration_s):
    """The twin scenario for one design on ``rig`` (at its z0 and sample period): a 1 mm step (through the design's
    prefilter) or a force step; the rig's own sensor when it has a calibration, else an ideal laser."""
    data = load_scenario("default").to_dict()
    data["scenario"].update(name=kind, rig=rig.name, duration_s=duration_s,
                            description=f"maglab report: {kind} on {rig.name}")
    data["operating_point"]["z0_m"] = rig.z0_m
    data["sampling"]["period_s"] = rig.sample_period_s
    data["controller"] = {"expression": controller_expression(design), "method": "tustin", "anti_windup": True}
    data["reference"] = {"kind": "step", "step_m": STEP_M, "time_s": 0.05}
    if design.prefilter is not None:
        data["reference"]["prefilter"] = to_expression(design.prefilter)
    if rig.sensor is None:
        data["sensor"] = {"kind": "laser"}
    if kind == "disturbance":
        data["reference"] = {"kind": "constant"}
        data["disturbances"] = [{"kind": "force_step", "time_s": 0.05, "force_N": DISTURBANCE_FORCE_N,
                                 "duration_s": 10.0}]
    return scenario_from_dict(data, source=f"maglab report ({rig.name})")


def _twin_duration_s(sampled_settling_s):
    """Twin run length (s): long enough for the sampled loop's predicted settling, so no slow tail is cut off."""
    if sampled_settling_s is None:
        return MIN_TWIN_DURATION_S
    return float(min(max(2.0 * sampled_settling_s + 0.2, MIN_TWIN_DURATION_S), MAX_TWIN_DURATION_S))


def _twin(rig, designs, sampled, progress):
    runs, scenarios = {}, {}
    for name, design in designs.items():
        duration = _twin_duration_s(sampled[name]["settling_time_s"])
        for kind in ("step", "disturbance"):
            progress(f"twin: {name}, {'1 mm step' if kind == 'step' else 'force step'} ({duration:.1f} s)")
            scenario = _scenario_with(rig, design, kind, duration)
            result = simulate(scenario)
            runs.setdefault(name, {})[kind] = result
            scenarios.setdefault(name, {})[kind] = scenario.to_dict()
    return runs, scenarios


def run_report(rig_name=None, progress=lambda message: None):
    """Compute everything the report shows for ``rig_name`` (default: the bundled default rig)."""
    rig = load_rig() if rig_name is None else load_rig(rig_name)
    progress(f"rig: {rig.name}")
    identification, residual_figure = _identification(progress)
    progress(f"linearize at z0 = {rig.z0_m * 1e3:g} mm")
    model = linearize(rig)
    plant = model.tf
    designs, notes, tuning = _designs(plant, progress)
    analysis = {name: _analysis_row(d) for name, d in designs.items()}
    sampled = _discretization(designs, plant, rig.sample_period_s, progress)
    runs, scenarios = _twin(rig, designs, sampled, progress)
    progress("reproduce the sources' numbers")
    reproduction = [row.to_dict() for row in reproduction_rows()]
    progress("figures")
    figs = {
        "identification_residuals": residual_figure,
        "step_linear": ("Step responses of the linear loops (1 m reference scaled to 1 mm)",
                        figures.linear_steps_png(designs)),
        "bode_controllers": ("Controllers |C(jw)| and sensitivities |S(jw)|", figures.bode_png(designs)),
        "nyquist": ("Nyquist plots of J = C P near -1 with the Ms circles", figures.nyquist_png(designs)),
        "twin_step": ("Digital twin: 1 mm step, gap and coil voltage", figures.twin_png(runs, "step")),
        "twin_disturbance": (f"Digital twin: {DISTURBANCE_FORCE_N * 1e3:g} mN force step",
                             figures.twin_png(runs, "disturbance")),
    }
    data = {
        "rig": rig_summary(rig),
        "identification": identification,
        "linear_model": model.to_dict(),
        "settings": {"settling_band": BAND, "mudry_settling_time_s": MUDRY_SETTLING_S, "mudry_zeta": MUDRY_ZETA,
                     "cmax_limit_db": CMAX_LIMIT_DB, "pm_limit_deg": PM_LIMIT_DEG,
                     "prefilter_overshoot_limit_pct": PREFILTER_OVERSHOOT_PCT, "step_m": STEP_M,
                     "disturbance_force_N": DISTURBANCE_FORCE_N, "sample_period_s": rig.sample_period_s},
        "designs": {name: {"how": notes[name], "controller": controller_expression(d),
                           "prefilter": None if d.prefilter is None else to_expression(d.prefilter),
                           "parameters": d.parameters, "analysis": analysis[name]}
                    for name, d in designs.items()},
        "tuning": {k: tuning[k] for k in ("method", "evaluated", "feasible_count", "best", "constraints", "notes")},
        "discretization": sampled,
        "twin": {name: {kind: run.metrics.to_dict() | {"warnings": list(run.warnings), "compiled": run.compiled}
                        for kind, run in kinds.items()} for name, kinds in runs.items()},
        "scenarios": scenarios,
        "reproduction": reproduction,
    }
    return ReportResult(data=data, figures=figs)


