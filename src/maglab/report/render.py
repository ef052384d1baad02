"""Turn a :class:`~maglab.report.pipeline.ReportResult` into report sections (tables and figures)."""

import math

from maglab.report.document import Code, Figure, Section, Table, Warn

ROBUST_HOLD_WARN = 0.95   # a hold fraction below this is shown as a warning


def fmt(value, digits=4, scale=1.0, unit=""):
    """A number for a table: ``digits`` significant figures after scaling; "-" when missing, "inf" when infinite."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    value = float(value) * scale
    if math.isinf(value):
        return "inf" + unit
    if math.isnan(value):
        return "-"
    return f"{value:.{digits}g}{unit}"


def _rig_section(data, figures):
    rig = data["rig"]
    magnet = rig["magnet"]
    driver = rig["driver"]
    rows = [("mass", fmt(rig["mass_kg"], scale=1e3), "g"),
            ("magnet law", magnet["law"], ""),
            *[(key, fmt(value, 5), "") for key, value in magnet.items() if key != "law" and value is not None],
            *([("coil resistance", fmt(rig["coil_resistance_ohm"], 5), "ohm")]
              if rig["coil_resistance_ohm"] is not None else []),
            ("driver", driver["mode"] + (f" ({driver['lag']} current loop)" if "lag" in driver else ""), ""),
            *[(f"driver {key}", fmt(value, 5), "") for key, value in driver.items() if key not in ("mode", "lag")],
            ("operating point z0", fmt(rig["z0_m"], scale=1e3), "mm"),
            ("sample period", fmt(rig["sample_period_s"], scale=1e3), "ms")]
    sources = tuple((key, text) for key, text in rig["sources"].items())
    model = data["linear_model"]
    op = model["operating_point"]
    poles = ", ".join(fmt(p if not isinstance(p, dict) else p["re"], 6) for p in model["poles"])
    factors = "".join(f"(s - p{k + 1})" for k in range(len(model["poles"])))
    coil = f"coil voltage {fmt(op['coil_voltage_V'], unit=' V')}, " if op["coil_voltage_V"] is not None else ""
    paragraphs = (rig["description"],
                  f"Linearized at z0 = {op['z0_m'] * 1e3:g} mm (i0 = {op['i0_A']:.4g} A, {coil}driver input "
                  f"{op['driver_input_V']:.4g} V): P(s) = {model['gain']:.6g} / ({factors}) with poles {poles} rad/s "
                  "(driver input V to gap m; z grows downward).")
    return Section("The rig and its linear model", paragraphs,
                   (Table("Rig parameters (SI units)", ("parameter", "value", "unit"), tuple(rows)),
                    Table("Where each value comes from", ("value", "source"), sources)))


def _lab_section(data, figures):
    lab, specs = data["lab"], data["specs"]
    limits = tuple((key, fmt(value, 5)) for key, value in specs.items() if value is not None)
    measured = ", ".join(lab.get("measurements", {})) or "none (the rig file's values are used as they are)"
    rows = (("rig", Code(lab["rig"])), ("operating gap z0", f"{fmt(lab['z0_m'], scale=1e3)} mm"),
            ("measurements", measured), ("designs", ", ".join(lab["designs"])), ("seed", str(lab["seed"])),
            ("reference step of the linear step responses", f"{fmt(lab['step_m'], scale=1e3)} mm"))
    text = (f"The job of this report, from {data['lab_source']}; lab.toml next to this page is the same job, "
            "resolved (absolute paths, defaults written out): `maglab report lab.toml` runs it again. "
            "The specifications hold on the sampled loop (period_s).")
    return Section("The job (lab file)", ((lab["description"],) if lab["description"] else ()) + (text,),
                   (Table("Lab file", ("key", "value"), rows),
                    Table("Specifications ([specs], Specs of maglab.design.specs)", ("limit", "value"), limits)))


def _result_rows(result):
    """(parameter, value, one sigma) rows of an identification result's numbers (scalars, short lists, fits)."""
    rows = []

    def add(key, value, sigma):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return
        rows.append((key, fmt(value, 5), fmt(sigma, 2)))

    def walk(prefix, table):
        sigmas = table.get("uncertainties") or {}
        for key, value in table.items():
            if key in ("uncertainties", "file", "method") or key.startswith("residuals"):
                continue
            if isinstance(value, list) and len(value) <= 6:
                sig = sigmas.get(key) or [None] * len(value)
                for k, (v, sk) in enumerate(zip(value, sig)):
                    add(f"{prefix}{key}[{k}]", v, sk)
            elif isinstance(value, dict) and key == "fits":
                for column, fit in value.items():
                    walk(f"{column}: ", fit)
            else:
                add(f"{prefix}{key}", value, sigmas.get(key))

    walk("", result)
    return tuple(rows)


def _identification_section(data, figures):
    ident = data["identification"]
    if not ident["measurements"]:
        return Section("Identification", (Warn("No measurements in the lab file: nothing is identified, and the rig "
                                               f"file's values ({data['lab']['rig']}) are used as they are. Add "
                                               "[measurements.*] tables (maglab lab init shows them) to identify "
                                               "the rig."),))
    paragraphs = ["Each measurement is identified as by maglab identify METHOD FILE (docs/identification.md); its "
                  "rig fragment replaces the rig file's values before anything is linearized or designed. "
                  "Uncertainties are one-sigma standard errors."]
    tables = []
    for m in ident["measurements"]:
        options = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in m["options"].items())
        paragraphs.append(f"{m['method']}: {m['file']}" + (f" ({options})" if options else ""))
        tables.append(Table(f"{m['method']} ({m['file'].rsplit('/', 1)[-1]})", ("parameter", "identified",
                                                                                "one sigma"),
                            _result_rows(m["result"])))
    changes = tuple((c["quantity"], fmt(c["file_value"], 5), fmt(c["identified_value"], 5),
                     "-" if c["change_pct"] is None else f"{c['change_pct']:+.3g} %", c["source"])
                    for c in ident["changes"])
    tables.append(Table("The rig: file value, identified value and change (100 (identified - file)/|file|)",
                        ("value", "rig file", "identified", "change", "from"), changes))
    shown = tuple(f for name, f in figures.items() if name.startswith("identification_"))
    return Section("Identification from the lab's measurements", tuple(paragraphs), tuple(tables), shown)


ANALYSIS_ROWS = (  # (label, path in LoopAnalysis.to_dict(), scale, unit)
    ("closed loop stable (poles and Nyquist)", ("closed_loop_stable",), 1.0, ""),
    ("settling time (2 % band)", ("step", "settling_time_s"), 1e3, " ms"),
    ("overshoot (100 (y_peak - y_final)/|y_final|)", ("step", "overshoot_pct"), 1.0, " %"),
    ("rise time (10-90 %)", ("step", "rise_time_s"), 1e3, " ms"),
    ("peak time", ("step", "peak_time_s"), 1e3, " ms"),
    ("final value (unit step)", ("step", "final_value"), 1.0, ""),
    ("gain margin nearest 0 dB", ("margins", "gain_margin_db"), 1.0, " dB"),
    ("phase margin", ("margins", "phase_margin_deg"), 1.0, " deg"),
    ("gain crossover omega_c", ("margins", "w_c_rad_s"), 1.0, " rad/s"),
    ("Ms", ("margins", "Ms_db"), 1.0, " dB"),
    ("Cmax = ||C||inf", ("controller", "hinf_db"), 1.0, " dB"),
)


def _at(table, path):
    for key in path:
        if table is None:
            return None
        table = table[key]
    return table


def _poor(text, poor):
    return Warn(text) if poor else text


def _sampled_rows(data, names):
    """The sampled loop's verdict rows of the design table (warning cells where the sampled loop is poor)."""
    sampled = data["discretization"]
    period_ms = data["settings"]["sample_period_s"] * 1e3
    verdicts = {n: data["designs"][n]["sampled_verdict"] for n in names}
    limits = data["settings"]["poor_sampled_loop"]

    def row(label, cell):
        return (label, *(cell(n) for n in names))

    return (
        row(f"SAMPLED loop (Ts = {period_ms:g} ms, Tustin): stable",
            lambda n: _poor(fmt(sampled[n]["stable"]), not sampled[n]["stable"])),
        row("sampled: max |pole z|", lambda n: _poor(fmt(sampled[n]["max_pole_magnitude"], 5),
                                                      not sampled[n]["stable"])),
        row("sampled: phase margin", lambda n: _poor(fmt(sampled[n]["phase_margin_deg"], unit=" deg"),
                                                      sampled[n]["phase_margin_deg"] is None
                                                      or sampled[n]["phase_margin_deg"] < limits["pm_below_deg"])),
        row("sampled: Ms", lambda n: _poor(fmt(sampled[n]["Ms_db"], unit=" dB"),
                                           sampled[n]["Ms_db"] is None or sampled[n]["Ms_db"] > limits["ms_above_db"])),
        row("sampled: overshoot", lambda n: fmt(sampled[n]["overshoot_pct"], unit=" %")),
        row("sampling rule T < 2 pi/(5 w_max)", lambda n: "met" if sampled[n]["sampling_rule"] == "met" else
            Warn("broken")),
        row("sampled loop verdict", lambda n: Warn("POOR: " + "; ".join(verdicts[n]["reasons"]))
            if verdicts[n]["poor"] else "good"),
    )


def _design_section(data, figures):
    designs = data["designs"]
    names = tuple(designs)
    rows = tuple((label, *(fmt(_at(designs[n]["analysis"], path), scale=scale, unit=unit) for n in names))
                 for label, path, scale, unit in ANALYSIS_ROWS)
    effort = ("peak driver input |u| per mm of step (linear)",
              *(fmt(_at(designs[n]["analysis"], ("control_effort", "peak_abs")), scale=1e-3, unit=" V")
                for n in names))
    rows += (effort,) + _sampled_rows(data, names)

    def margins_of(n, kind):
        return ", ".join(fmt(g["db"], 4) for g in designs[n]["analysis"]["margins"]["gain_margins"]
                         if g["kind"] == kind) or "-"

    margins = tuple((n, margins_of(n, "lower"), margins_of(n, "upper")) for n in names)
    how = tuple(f"{n}: {designs[n]['how']}" for n in names)
    controllers = tuple((n, Code(designs[n]["controller"]), Code(designs[n]["prefilter"] or "-")) for n in names)
    settings = data["settings"]
    poor = [n for n in names if designs[n]["sampled_verdict"]["poor"]]
    warning = (Warn(f"Poor sampled loop at Ts = {settings['sample_period_s'] * 1e3:g} ms (unstable, PM < "
                    f"{settings['poor_sampled_loop']['pm_below_deg']:g} deg or Ms > "
                    f"{settings['poor_sampled_loop']['ms_above_db']:g} dB): "
                    + "; ".join(f"{n} ({', '.join(designs[n]['sampled_verdict']['reasons'])})" for n in poor)
                    + ". The continuous analysis overstates these designs: read the sampled rows."),) if poor else ()
    intro = (f"All loops use unity negative feedback on J = C P with this rig's P(s). Step metrics use the "
             f"{settings['settling_band'] * 100:g} % settling band; in every table of this report "
             f"{settings['overshoot_definition']}. Cmax is the peak gain of C (infinite for a "
             "controller with an integrator). Gain margins: every crossing of the negative real axis; the table "
             "shows the one nearest 0 dB, as MATLAB's margin, and the list below gives them all. The last rows are "
             "the loop that runs: C(z) (Tustin) with the ZOH-sampled plant at the rig's sample period.")
    return Section("Designs and their analysis (in the style of Tables 4.1-4.4)", warning + (intro, *how),
                   (Table("Continuous and sampled analysis", ("metric", *names), rows),
                    Table("All gain margins of the continuous loop (dB)", ("design", "lower (gain reduction)",
                                                                           "upper (gain increase)"), margins),
                    Table("Controllers and prefilters (zpk, rad/s; paste into maglab analyze --controller)",
                          ("design", "C(s)", "prefilter F(s)"), controllers)),
                   (figures["step_linear"], figures["bode_controllers"], figures["nyquist"]))


def _discrete_section(data, figures):
    sampled = data["discretization"]
    designs = data["designs"]
    period_ms = data["settings"]["sample_period_s"] * 1e3
    limits = data["settings"]["poor_sampled_loop"]
    rows = []
    for n, s in sampled.items():
        a = designs[n]["analysis"]
        pm_poor = s["phase_margin_deg"] is None or s["phase_margin_deg"] < limits["pm_below_deg"]
        ms_poor = s["Ms_db"] is None or s["Ms_db"] > limits["ms_above_db"]
        rows.append((n, str(s["sections"]), _poor(fmt(s["stable"]), not s["stable"]),
                     _poor(fmt(s["max_pole_magnitude"], 5), not s["stable"]),
                     f"{fmt(a['margins']['phase_margin_deg'], unit=' deg')} / "
                     f"{fmt(s['phase_margin_deg'], unit=' deg')}" if not pm_poor else
                     Warn(f"{fmt(a['margins']['phase_margin_deg'], unit=' deg')} / "
                          f"{fmt(s['phase_margin_deg'], unit=' deg')}"),
                     _poor(f"{fmt(a['margins']['Ms_db'], unit=' dB')} / {fmt(s['Ms_db'], unit=' dB')}", ms_poor),
                     f"{fmt(a['step']['settling_time_s'], scale=1e3, unit=' ms')} / "
                     f"{fmt(s['settling_time_s'], scale=1e3, unit=' ms')}",
                     f"{fmt(a['step']['overshoot_pct'], unit=' %')} / {fmt(s['overshoot_pct'], unit=' %')}"))
    rules = tuple(f"{n}: {s['sampling_rule']}" if s["sampling_rule"] == "met" else Warn(f"{n}: {s['sampling_rule']}")
                  for n, s in sampled.items())
    return Section(f"Discretization (Tustin, Ts = {period_ms:g} ms, first/second-order sections)",
                   ("The sampled loop C(z) with the ZOH-sampled plant, analysed with the same metrics as the "
                    "continuous loop (step metrics on the samples). Each pair reads continuous / sampled.", *rules),
                   (Table("Continuous / sampled loop", ("design", "sections", "sampled stable", "max |pole z|",
                                                        "phase margin", "Ms", "settling (2 %)", "overshoot"),
                          tuple(rows)),))


def twin_cause(name, step, settings):
    """Why a twin step run is not a response, in one line: the metrics' reason, the first contact with a stop and
    the time the DAC and the driver spent saturated (with the controller's peak output against the headroom)."""
    lo, hi = settings["dac_range_V"]
    parts = [f"{name}: {step['reason']}"]
    if step["first_contact_s"] is not None:
        parts.append(f"first contact with the {step['hit_stop']} at {step['first_contact_s']:.3g} s")
    if step["dac_saturation_s"] > 0 or step["driver_saturation_s"] > 0:
        parts.append(f"saturated for {step['dac_saturation_s']:.3g} s (DAC, {lo:.4g} to {hi:.4g} V) and "
                     f"{step['driver_saturation_s']:.3g} s (driver); peak controller output {step['peak_control_V']:.4g}"
                     f" V from u0 = {settings['u0_V']:.4g} V")
    return "; ".join(parts) + "."


def _twin_metric(data, n, key, scale, unit):
    """A twin step metric in the report's definition, or the reason it has none (a warning cell)."""
    metrics = data["twin_step"][n]
    if metrics[key] is not None:
        return fmt(metrics[key], scale=scale, unit=unit)
    return Warn("n/a: " + (metrics["reason"] or "no value"))


def _twin_section(data, figures):
    twin, sampled, settings = data["twin"], data["discretization"], data["settings"]
    step_mm = settings["step_m"] * 1e3
    ratios = data["bound"]["ratio_to_bound"]
    step_rows = tuple((n, _twin_metric(data, n, "settling_time_s", 1e3, " ms"),
                       fmt(ratios[n], 3, unit=" x"),
                       fmt(sampled[n]["settling_time_s"], scale=1e3, unit=" ms"),
                       _twin_metric(data, n, "overshoot_pct", 1.0, " %"), fmt(sampled[n]["overshoot_pct"], unit=" %"),
                       fmt(r["step"]["static_error_m"], scale=1e6, unit=" um"),
                       fmt(r["step"]["peak_control_V"], unit=" V"),
                       f"{fmt(r['step']['dac_saturation_s'], scale=1e3, unit=' ms')} / "
                       f"{fmt(r['step']['driver_saturation_s'], scale=1e3, unit=' ms')}",
                       _poor(fmt(r["step"]["levitated"]), not r["step"]["levitated"]))
                      for n, r in twin.items())
    dist_rows = tuple((n, fmt(r["disturbance"]["peak_gap_deviation_m"], scale=1e6, unit=" um"),
                       fmt(r["disturbance"]["static_error_m"], scale=1e6, unit=" um"),
                       fmt(r["disturbance"]["peak_control_V"], unit=" V"),
                       _poor(fmt(r["disturbance"]["levitated"]), not r["disturbance"]["levitated"]))
                      for n, r in twin.items())
    driver = data["rig"]["driver"]
    if driver["mode"] == "voltage":
        limits = f"{driver['output_min_V']:g} to {driver['output_max_V']:g} V"
    else:
        limits = f"{driver['output_min_A']:g} to {driver['output_max_A']:g} A, current driver"
    sensor = "the rig's sensor calibration" if data["rig"]["sensor"] else "an ideal laser sensor"
    lo, hi = settings["dac_range_V"]
    text = (f"The nonlinear plant with its driver limits ({limits}), {sensor}, a 16-bit DAC over the driver's input "
            f"range ({lo:.4g} to {hi:.4g} V; the equilibrium input u0 = {settings['u0_V']:.4g} V), and each "
            f"controller as difference equations at Ts = {settings['sample_period_s'] * 1e3:g} ms: a "
            f"{step_mm:g} mm step (the lab's step_m, through the design's prefilter), then a "
            f"{settings['disturbance_force_N'] * 1e3:.3g} mN downward force step (10 % of the ball's weight). "
            f"As in every table of this report, {settings['overshoot_definition']}. 'Sampled linear' columns are "
            "the sampled linear loop's prediction; 'n/a' says why the twin has no such number.")
    lost = [twin_cause(n, r["step"], settings) for n, r in twin.items() if data["twin_step"][n]["reason"]]
    warning = (Warn("On the twin, these step runs are not responses: " + " ".join(lost)),) if lost else ()
    return Section("Digital twin", warning + (text, _bound_text(data["bound"])),
                   (Table(f"{step_mm:g} mm step on the twin vs the linear prediction",
                          ("design", "settling (twin)", "twin settling / bound", "settling (sampled linear)",
                           "overshoot (twin)",
                           "overshoot (sampled linear)", "static error", "peak controller output u",
                           "saturated: DAC / driver", "levitated at the end"), step_rows),
                    Table("Force-step disturbance", ("design", "peak gap deviation", "static error",
                                                     "peak controller output u", "levitated at the end"),
                          dist_rows)),
                   tuple(figures[name] for name in ("twin_step", "twin_disturbance", "bound") if name in figures))


def _tracking_section(data, figures):
    tracking, bound = data["tracking"], data["bound"]
    step_mm = data["settings"]["step_m"] * 1e3
    if tracking["reason"] is not None:
        return Section("Two degrees of freedom", (Warn(f"No planned move on this rig: {tracking['reason']}"),), ())
    rows = tuple((n, fmt(t["settling_time_s"], scale=1e3, unit=" ms") if t["reason"] is None else
                  Warn("n/a: " + t["reason"]), fmt(t["ratio_to_bound"], 3, unit=" x"),
                  fmt(t["overshoot_pct"], unit=" %"), fmt(t["steady_state_error"], scale=100.0, unit=" %"),
                  fmt(t["peak_coil_voltage_V"], unit=" V"), _poor(fmt(t["levitated"]), t["levitated"] is False))
                 for n, t in tracking["designs"].items())
    text = (f"The same loops, each tracking one planned move of the {step_mm:g} mm step fed forward: the rig's "
            f"minimum-time move with {tracking['input_fraction']:g} of the driver's range around the operating "
            f"point (the rest left to the feedback), {fmt(tracking['move_time_s'], scale=1e3, unit=' ms')} into a "
            "0.2 % band, applied per sample with the design's controller correcting the difference between the "
            "planned and the measured gap (maglab track, docs/bound.md). The feedforward adds no loop: each "
            "design keeps its sampled margins, and a fast step on the nominal twin says nothing about them (a loop "
            "with poor margins tracks the plan too; see the sampled-loop verdicts and the robustness section). Twin of maglab.judge.TwinLoop (the rig's sensor, 16-bit ADC and "
            "DAC, the driver's limits); settling in the 2 % band from the step; static error against the "
            "commanded gap after the run"
            + ("" if bound["minimum_time_s"] is None else
               f"; x bound against the {bound['minimum_time_s'] * 1e3:.4g} ms minimum-time bound") + ".")
    return Section("Two degrees of freedom: the planned move fed forward", (text,),
                   (Table(f"{step_mm:g} mm step, planned move fed forward", ("design", "settling (twin)",
                                                                           "x bound", "overshoot", "static error",
                                                                           "peak coil voltage", "levitated"),
                          rows),),
                   tuple(figures[name] for name in ("tracking",) if name in figures))


def _bound_text(bound):
    """The minimum-time bound in one paragraph (or why the report has none)."""
    if bound["minimum_time_s"] is None:
        return Warn(f"No minimum-time bound on this rig: {bound['reason']}")
    return (f"Minimum-time bound (maglab bound): no controller can settle this {bound['step_m'] * 1e3:g} mm step "
            f"into the {bound['band'] * 100:g} % band faster than {bound['minimum_time_s'] * 1e3:.4g} ms on the "
            f"nonlinear model with the driver's limits and the input held per {bound['period_s'] * 1e3:g} ms "
            "sample (full state known, no sensor lag, no computation delay). 'Twin settling / bound' is each "
            "design's twin settling time divided by it.")


def _p50_p90(stats, scale=1.0, unit=""):
    """"p50 / p90" of a percentile record ("-" when no run qualifies)."""
    return "-" if stats is None else f"{fmt(stats['p50'], scale=scale, unit=unit)} / " \
                                     f"{fmt(stats['p90'], scale=scale, unit=unit)}"


def _robust_row(name, entry):
    if entry.get("reason"):
        return (name, Warn(f"not sampled: {entry['reason']}"), "-", "-", "-", "-", "-", "-")
    linear = entry["linear"]
    pm, ms = linear["phase_margin_deg"], linear["ms"]
    hold = f"{entry['hold_fraction'] * 100:.1f} %"
    return (name, Warn(hold) if entry["hold_fraction"] < ROBUST_HOLD_WARN else hold,
            _p50_p90(entry["settling_time_s"], 1e3, " ms"), _p50_p90(entry["overshoot_pct"], unit=" %"),
            "-" if linear["stable_fraction"] is None else f"{linear['stable_fraction'] * 100:.0f} %",
            "-" if pm is None else f"{fmt(pm['min'], 3)} .. {fmt(pm['max'], 3)} deg (p50 {fmt(pm['p50'], 3)})",
            "-" if ms is None else fmt(ms["max"]), ", ".join(entry["most_sensitive"]) or "-")


def _robust_section(data, figures):
    robust = data.get("robust")
    if not robust:
        return None
    sampled = next((e for e in robust.values() if not e.get("reason")), None)
    text = ("No design could be sampled." if sampled is None else
            f"Each design's {data['settings']['step_m'] * 1e3:g} mm twin step on {sampled['runs']} rigs sampled from "
            f"the {sampled['uncertainty_source']}'s [uncertainty] table (seed {sampled['seed']}; maglab robust "
            f"runs the same, docs/robust.md). Holds: the ball stays in flight from its first flight to the end. "
            f"Settling: the {sampled['settling_band'] * 100:g} % band of the step around the run's final gap, from "
            f"the step, over the runs that settle (maglab robust's definition, not the twin table's). Linear: the "
            f"first {sampled['linear']['runs']} sampled rigs' sampled loops (stable fraction, phase-margin range, "
            f"largest Ms).")
    rows = tuple(_robust_row(name, entry) for name, entry in robust.items())
    return Section("Robustness over the rig's uncertainty", (text,),
                   (Table("Monte Carlo of the twin step", ("design", "holds", "settling p50 / p90",
                                                           "overshoot p50 / p90", "linear: stable",
                                                           "linear: phase margin", "linear: max Ms",
                                                           "most sensitive"), rows),))


def _reproduction_section(data, figures):
    if data["reproduction"] is None:
        return None
    rows = tuple((r["source"], r["quantity"], r["unit"], fmt(r["source_value"], 5), fmt(r["maglab_value"], 5),
                  (f"{r['difference'] * 100:+.2f} %" if r["relative"] else f"{r['difference']:+.3g}"),
                  "yes" if r["within_tolerance"] else "NO") for r in data["reproduction"])
    ok = sum(r["within_tolerance"] for r in data["reproduction"])
    return Section("Reproduction of the sources",
                   (f"{ok} of {len(rows)} reference numbers within tolerance (maglab reproduce prints the same table). "
                    "These are maglab's own checks against its sources (the thesis and Mudry's note), the same on "
                    "every rig: they do not depend on this report's rig.",),
                   (Table("Source value vs maglab", ("source", "quantity", "unit", "source", "maglab", "difference",
                                                     "ok"), rows),))


def report_sections(result):
    """The report's sections, in reading order."""
    figures = {name: Figure(name, caption, png) for name, (caption, png) in result.figures.items()}
    builders = (_lab_section, _rig_section, _identification_section, _design_section, _discrete_section, _twin_section,
                _tracking_section, _robust_section, _reproduction_section)
    sections = (build(result.data, figures) for build in builders)
    return [section for section in sections if section is not None]
