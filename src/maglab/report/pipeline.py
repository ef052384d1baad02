"""The main job, computed: identify, linearize, design, analyse, discretize, simulate, sample the rig's
uncertainty and compare.

:func:`run_report` returns a :class:`ReportResult` (plain data for ``report.json`` plus the figures); the
rendering lives in :mod:`maglab.report.render`. Everything is computed with the library's public functions, so
the numbers are those of ``maglab analyze`` / ``maglab discretize`` / ``maglab simulate`` for the same designs.
"""

import warnings
from dataclasses import dataclass, field

import tomli_w

from maglab.design.specs import driver_input_range_V
from maglab.discrete import SamplingRuleWarning, discretize
from maglab.discrete.loop import analyze_discrete_loop
from maglab.errors import LabError
from maglab.identify import residual_figure
from maglab.lab import default_lab, identify_rig
from maglab.lti.text import to_expression
from maglab.plant import linearize
from maglab.plotting import figure_bytes
from maglab.report import figures
from maglab.report.bound import ratios_to_bound, report_bound
from maglab.report.designs import BAND, report_designs
from maglab.report.reproduce import reproduction_rows
from maglab.report.robust import robust_runs
from maglab.report.tracking import report_tracking
from maglab.report.twin import (
    controller_expression,
    disturbance_force_N,
    twin_runs,
    twin_step_metrics,
)
from maglab.rig.summary import rig_summary

OVERSHOOT_DEFINITION = ("overshoot = 100 (y_peak - y_final)/|y_final| (%) and settling in the band around y_final of "
                        "width band |y_final|, y the step response (linear loops: of the unit reference step; twin: "
                        "the gap's deviation from z0)")
# A sampled loop is called poor (and shown so) when unstable, or PM < POOR_PM_DEG, or Ms > POOR_MS_DB.
POOR_PM_DEG = 30.0
POOR_MS_DB = 6.0


@dataclass(frozen=True)
class ReportResult:
    """What the report says: ``data`` is report.json, ``figures`` name -> (caption, PNG bytes), ``texts`` the
    other files (name -> text): the resolved lab file it ran and the rig file after identification."""

    data: dict
    figures: dict = field(default_factory=dict)
    texts: dict = field(default_factory=dict)


# Report design names -> lab design kinds (maglab.lab.DESIGN_KINDS), by the start of the name.
_KIND_PREFIXES = (("pid", "pid"), ("pd", "pd"), ("lead", "lead"), ("method b with integral", "bmethod-i"),
                  ("method b", "bmethod"), ("bmethod", "bmethod"))


def design_kind(name):
    """The lab design kind of a report design name ("PID" -> "pid", "Method B tuned + prefilter" -> "bmethod")."""
    lowered = name.lower()
    return next((kind for prefix, kind in _KIND_PREFIXES if lowered.startswith(prefix)), lowered)


def _identification_stage(lab, progress):
    """The lab's rig (measurements merged in) and report.json's ``identification``; one residual figure each.
    Progress is reported once the rig is identified, so a bad measurement is the only line printed."""
    identified = identify_rig(lab)
    progress(f"rig: {lab.rig.name}")
    for measurement in lab.measurements:
        progress(f"identification: {measurement.method} from {measurement.file.name}")
    data = {"measurements": [{"method": m.method, "file": str(m.file), "options": m.options | m.fragment_options,
                              "result": result.to_dict()} for m, result in identified.results],
            "changes": list(identified.changes)}
    figs = {f"identification_{m.method}": (f"Identification from {m.file.name} ({m.method}): data, fit and "
                                           "residuals", figure_bytes(residual_figure(result)))
            for m, result in identified.results}
    return identified, data, figs


def _design_stage(plant, lab, progress):
    """(name -> Design, name -> note, name -> search summary) for the lab's design kinds, specs and seed
    (the thesis' reference design ships only when the lab asks for Method B)."""
    designs, notes, search = report_designs(plant, lab.specs, lab.designs, seed=lab.seed, progress=progress)
    chosen = {name: design for name, design in designs.items() if design_kind(name) in lab.designs}
    return chosen, notes, search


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
            "gain_margin_db": sampled.frequency.gain_margin_db,
            "difference_equation": deq.to_dict(),
        }
    return out


def sampled_verdict(sampled):
    """Is the sampled loop poor? ``{"poor": bool, "reasons": [text]}`` from one entry of :func:`_discretization`
    (unstable, PM < POOR_PM_DEG or Ms > POOR_MS_DB; a missing PM or Ms counts as poor)."""
    reasons = []
    if not sampled["stable"]:
        reasons.append(f"unstable (max |pole z| = {sampled['max_pole_magnitude']:.4g})")
    else:
        pm, ms = sampled["phase_margin_deg"], sampled["Ms_db"]
        if pm is None or pm < POOR_PM_DEG:
            reasons.append("no phase margin" if pm is None else f"PM = {pm:.3g} deg < {POOR_PM_DEG:g} deg")
        if ms is None or ms > POOR_MS_DB:
            reasons.append("Ms undefined" if ms is None else f"Ms = {ms:.3g} dB > {POOR_MS_DB:g} dB")
    return {"poor": bool(reasons), "reasons": reasons}


def run_report(lab=None, progress=lambda message: None, reproduce=True):
    """Compute everything the report shows for ``lab``.

    Parameters
    ----------
    lab : maglab.lab.Lab, optional
        The job (default: :func:`maglab.lab.default_lab`). Without a ``[specs]`` table its default specs are
        computed on the rig after identification (:meth:`maglab.lab.Lab.for_rig`).
    progress : callable
        Called with one line per stage.
    reproduce : bool
        Compute the table of the sources' numbers (``maglab reproduce``; the same on every rig). False leaves it
        out: report.json's ``reproduction`` is None and the page has no such section.

    Returns
    -------
    ReportResult
    """
    lab = default_lab() if lab is None else lab
    identified, identification, figs = _identification_stage(lab, progress)
    rig = identified.rig
    lab = lab.for_rig(rig)
    progress(f"linearize at z0 = {rig.z0_m * 1e3:g} mm")
    model = linearize(rig)
    plant = model.tf
    designs, notes, search = _design_stage(plant, lab, progress)
    if not designs:
        raise LabError(f"None of the lab's designs ({', '.join(lab.designs)}) could be designed on this rig: "
                       + " ".join(notes.values()))
    sampled = _discretization(designs, plant, rig.sample_period_s, progress)
    runs, scenarios = twin_runs(rig, designs, sampled, progress, lab.step_m)
    twin_step = {name: twin_step_metrics(kinds["step"], rig.z0_m, lab.specs.settling_band)
                 for name, kinds in runs.items()}
    bound, bound_figs = report_bound(rig, lab.step_m, lab.specs.settling_band, progress)
    bound["ratio_to_bound"] = ratios_to_bound(bound, twin_step)
    tracking, tracking_figs = report_tracking(rig, designs, lab.step_m, bound["minimum_time_s"], progress)
    durations = {name: kinds["step"]["scenario"]["duration_s"] for name, kinds in scenarios.items()}
    robust = robust_runs(rig, designs, durations, lab.step_m, lab.seed, progress)
    reproduction = None
    if reproduce:
        progress("reproduce the sources' numbers")
        reproduction = [row.to_dict() for row in reproduction_rows()]
    force_N = disturbance_force_N(rig)
    progress("figures")
    step_time_s = next(iter(scenarios.values()))["step"]["reference"]["time_s"]
    figs |= {
        "step_linear": (f"Step responses of the linear loops to a {lab.step_m * 1e3:g} mm reference step "
                        "(reference dashed)", figures.linear_steps_png(designs, lab.step_m)),
        "bode_controllers": ("Controllers |C(jw)| and sensitivities |S(jw)|", figures.bode_png(designs)),
        "nyquist": ("Nyquist plots of J = C P near -1 with the Ms circles", figures.nyquist_png(designs)),
        "twin_step": (f"Digital twin: {lab.step_m * 1e3:g} mm step, gap and coil voltage (reference dashed)",
                      figures.twin_png(runs, "step", reference=(step_time_s, rig.z0_m, lab.step_m))),
        "twin_disturbance": (f"Digital twin: {force_N * 1e3:.3g} mN force step (10 % of the ball's weight)",
                             figures.twin_png(runs, "disturbance")),
    } | bound_figs | tracking_figs
    data = {
        "lab_source": lab.source,
        "lab": lab.to_dict(),
        "rig": rig_summary(rig),
        "identification": identification,
        "linear_model": model.to_dict(),
        "specs": lab.specs.to_dict(),
        "settings": {"settling_band": lab.specs.settling_band, "step_m": lab.step_m,
                     "disturbance_force_N": force_N,
                     "dac_range_V": list(driver_input_range_V(rig.driver)),
                     "u0_V": model.operating_point.driver_input_V, "sample_period_s": rig.sample_period_s,
                     "seed": lab.seed, "overshoot_definition": OVERSHOOT_DEFINITION,
                     "poor_sampled_loop": {"pm_below_deg": POOR_PM_DEG, "ms_above_db": POOR_MS_DB}},
        "designs": {name: {"kind": design_kind(name), "how": notes[name], "controller": controller_expression(d),
                           "prefilter": None if d.prefilter is None else to_expression(d.prefilter),
                           "parameters": d.parameters, "analysis": d.analysis.to_dict(),
                           "sampled_verdict": sampled_verdict(sampled[name])}
                    for name, d in designs.items()},
        "design_search": search,
        "discretization": sampled,
        "twin": {name: {kind: run.metrics.to_dict() | {"warnings": list(run.warnings), "compiled": run.compiled}
                        for kind, run in kinds.items()} for name, kinds in runs.items()},
        "twin_step": twin_step,
        "bound": bound,
        "tracking": tracking,
        "scenarios": scenarios,
        "robust": robust,
        "reproduction": reproduction,
    }
    rig_toml = ("# The rig maglab report ran on: the rig file with the lab's measurements merged in.\n"
                + tomli_w.dumps(identified.rig_dict))
    return ReportResult(data=data, figures=figs, texts={"lab.toml": lab.to_toml(), "rig.toml": rig_toml})
