"""The designer's JSON API as plain functions of one :class:`DesignerSession` (the HTTP server only routes to them).

Every request is a dict (docs/designer.md); every user error becomes :class:`FieldError` with the library's own
message (the CLI's text) and the request field it belongs to, so the page can show it beside that field.
"""

import dataclasses
import json
import re
import threading
import warnings
from contextlib import contextmanager

import numpy as np
import tomli_w

from maglab.design.auto import excess
from maglab.design.specs import default_specs
from maglab.discrete import discretize
from maglab.discrete.export import (
    c_source,
    coefficients_json,
    difference_equations_text,
)
from maglab.discrete.loop import analyze_discrete_loop
from maglab.discrete.sampling import check_sampling_rule
from maglab.errors import DesignError, MaglabError
from maglab.lab.schema import DEFAULTS
from maglab.lti import Loop, analyze, as_system
from maglab.lti.step import step_response
from maglab.lti.text import to_expression
from maglab.plant import linearize
from maglab.report.twin import twin_scenario
from maglab.rig import bundled_rig_names, load_rig
from maglab.sim.simulator import simulate
from maglab.validate import check_int, check_positive, check_real
from maglab.web.families import (
    DESIGNER,
    FAMILIES,
    build_design,
    family_named,
    plant_defaults,
)
from maglab.web.report_section import report_section
from maglab.web.responses import (
    circles,
    frequency_curves,
    marker,
    sampled_step,
    step_curves,
    until,
)
from maglab.web.tune import TuneJobs

DEFAULT_STEP_M = DEFAULTS["step_m"]      # the lab file's default reference step (m)
MAX_STORED_DESIGNS = 50
STORED_STEP_POINTS = 400   # the continuous unit step kept with a stored design, drawn beside the current one
MAX_CACHED_PLANTS = 256
MAX_CACHED_EVALUATIONS = 16
DESIGN_KEYS = ("plant", "family", "params", "period_s", "delay_samples", "band")   # what an analysis depends on
MAX_FREQUENCY_POINTS = 20000
MAX_STEP_POINTS = 20000
_NAMED = re.compile(r"^The '([A-Za-z0-9_\-\[\].]+)' (?:parameter|field|expression)")
EXPORT_FORMATS = ("design_json", "design_toml", "equations", "c", "coefficients_json", "report_markdown")
SPEC_LIMITS = ("settling_time_s", "overshoot_pct", "pm_min_deg", "gm_min_db", "ms_max_db", "cmax_db",
               "peak_voltage_per_mm_V", "steady_state_error")   # the Specs limits the page edits
SPEC_VALUE_KEYS = {"pm_min_deg": "phase_margin_deg", "gm_min_db": "gain_margin_db", "ms_max_db": "ms_db"}
TWIN_SERIES = ("time_s", "reference_m", "gap_m", "control_V", "driver_input_V")


class FieldError(MaglabError):
    """A user error and the request field it belongs to (``field``)."""

    def __init__(self, message, field):
        super().__init__(message)
        self.field = field


@contextmanager
def field_errors(default_field, aliases=None):
    """Turn a MaglabError raised inside into a FieldError: the parameter its message names (``The 'ks' parameter
    of ...``, mapped through ``aliases``), else ``default_field``."""
    try:
        yield
    except FieldError:
        raise
    except MaglabError as error:
        match = _NAMED.match(str(error))
        named = match.group(1) if match else None
        field = (aliases or {}).get(named, named) if named else default_field
        raise FieldError(str(error), field or default_field) from None


@dataclasses.dataclass(frozen=True)
class PlantChoice:
    """The plant of a request: P(s) and, when it comes from a rig, that rig at the request's gap."""

    tf: object
    rig: object
    z0_m: float | None
    expression: str


@dataclasses.dataclass(frozen=True)
class Evaluated:
    """One evaluated design: the plant, the Design, its loop, the DifferenceEquation and the sampled analysis."""

    plant: PlantChoice
    design: object
    loop: Loop
    deq: object
    sampled: object
    request: dict
    samples: dict | None   # the sampled unit step over the longer of the two horizons (responses.sampled_step)


def _number(request, name, default, check):
    value = request.get(name, default)
    with field_errors(name):
        return check(value, name, DESIGNER, DesignError)


class DesignerSession:
    """State of one ``maglab designer`` run: its default rig and specs, cached plants, the stored designs."""

    def __init__(self, rig, specs=None, z0_m=None, source="default"):
        self.rig = rig
        self.z0_m = rig.z0_m if z0_m is None else z0_m
        self.specs = specs if specs is not None else default_specs(rig)
        self.source = source
        self._plants = {}
        self._evaluations = {}   # DESIGN_KEYS of a request (JSON) -> Evaluated, oldest first
        self._stored = []
        self._lock = threading.Lock()
        self._tune_jobs = TuneJobs()

    # --- plant -----------------------------------------------------------------------------------------------
    def _rig_named(self, name):
        if name == self.rig.name:
            return self.rig
        names = bundled_rig_names()
        if name not in names:
            raise FieldError(f"The 'rig' parameter of {DESIGNER} must be one of {', '.join([self.rig.name, *names])}. "
                             f"Got {name!r} instead.", "rig")
        return load_rig(name)

    def plant(self, spec):
        """The :class:`PlantChoice` of a request's ``plant`` object: ``{"rig": NAME, "z0_m": M}`` (the rig's
        linearization) or ``{"expression": TEXT}`` (read by :func:`maglab.lti.as_system` as ``--plant``)."""
        spec = {"rig": self.rig.name, "z0_m": self.z0_m} if spec is None else spec
        if not isinstance(spec, dict):
            raise FieldError(f"The 'plant' parameter of {DESIGNER} must be an object. Got {spec!r} instead.", "plant")
        if spec.get("expression") is not None:
            with field_errors("plant_expression", {"--plant": "plant_expression"}):
                zpk_ = as_system(spec["expression"], "--plant")
            return PlantChoice(tf=zpk_.to_tf(), rig=None, z0_m=None, expression=to_expression(zpk_))
        rig = self._rig_named(spec.get("rig", self.rig.name))
        z0 = _number(spec, "z0_m", rig.z0_m, check_positive)
        key = (rig.name, z0)
        with self._lock:
            cached = self._plants.get(key)
        if cached is None:
            with field_errors("z0_m"):
                model = linearize(rig, z0)
            cached = PlantChoice(tf=model.tf, rig=dataclasses.replace(rig, z0_m=z0), z0_m=z0,
                                 expression=to_expression(model.tf))
            with self._lock:
                if len(self._plants) >= MAX_CACHED_PLANTS:   # a gap slider makes one entry per position
                    self._plants.clear()
                self._plants[key] = cached
        return cached

    # --- one design --------------------------------------------------------------------------------------------
    def _evaluate(self, request):
        """The :class:`Evaluated` design of ``request``, from the cache when only the marker, the step size, the
        point counts or the specs changed since (a marker drag re-analyses nothing)."""
        if not isinstance(request, dict):
            raise FieldError(f"The request of {DESIGNER} must be a JSON object. Got {request!r} instead.", "request")
        try:
            key = json.dumps([request.get(name) for name in DESIGN_KEYS], sort_keys=True)
        except (TypeError, ValueError):
            key = None
        with self._lock:
            cached = self._evaluations.get(key) if key is not None else None
        if cached is not None:
            return dataclasses.replace(cached, request=request)
        ev = self._analyse(request)
        if key is not None:
            with self._lock:
                if len(self._evaluations) >= MAX_CACHED_EVALUATIONS:
                    self._evaluations.pop(next(iter(self._evaluations)))
                self._evaluations[key] = ev
        return ev

    def _analyse(self, request):
        plant = self.plant(request.get("plant"))
        family_name = request.get("family", "bmethod")
        with field_errors("family"):
            family = family_named(family_name)
        with field_errors(family.default_field):
            design = build_design(family.name, plant.tf, request.get("params", {}), analyze=False)
        period = _number(request, "period_s", self.rig.sample_period_s, check_positive)
        delay = request.get("delay_samples", 0)
        with field_errors("delay_samples"):
            delay = check_int(delay, "delay_samples", DESIGNER, DesignError, minimum=0, maximum=10)
        band = request.get("band", self.specs.settling_band)
        with field_errors("band"):
            band = check_real(band, "band", DESIGNER, DesignError, minimum=0.0, maximum=0.5, strict_min=True)
        with field_errors("period_s"), warnings.catch_warnings():
            warnings.simplefilter("ignore")   # the sampling rule is reported in the answer instead
            deq = discretize(design.controller, period)
            sampled = analyze_discrete_loop(deq, plant.tf, delay, band=band,
                                            sampling=check_sampling_rule(design.controller, period))
        loop = Loop(plant=plant.tf, controller=design.controller)
        analysis = analyze(loop, band)   # in the request's band
        if not analysis.closed_loop_stable:
            raise FieldError(f"The closed loop of this {family.label} design is unstable (closed-loop poles "
                             f"{', '.join(f'{complex(p):.4g}' for p in analysis.closed_loop_poles)}).",
                             family.default_field)
        design = dataclasses.replace(design, analysis=analysis)
        samples = None
        if sampled.stable:
            horizon = max(sampled.step.horizon_s or 1.0, analysis.step.horizon_s or 1.0)
            samples = sampled_step(deq, plant.tf, sampled.delay_samples, horizon)
        return Evaluated(plant=plant, design=design, loop=loop, deq=deq, sampled=sampled, request=request,
                         samples=samples)

    def request_specs(self, request):
        """The session's specs with the request's ``specs`` object ``{NAME: limit or null}`` over them (NAME one
        of :data:`SPEC_LIMITS`), validated by :class:`~maglab.design.specs.Specs` (the CLI's messages); the error's
        field is ``specs.NAME``."""
        changes = request.get("specs") if isinstance(request, dict) else None
        if changes is None:
            return self.specs
        if not isinstance(changes, dict):
            raise FieldError(f"The 'specs' parameter of {DESIGNER} must be an object. Got {changes!r} instead.",
                             "specs")
        for name in changes:
            if name not in SPEC_LIMITS:
                raise FieldError(f"Unknown specification '{name}' in {DESIGNER} (allowed: "
                                 f"{', '.join(SPEC_LIMITS)}).", "specs")
        with field_errors("specs", {name: f"specs.{name}" for name in SPEC_LIMITS}):
            return self.specs.replace(**changes)

    def _spec_checks(self, ev, specs):
        """Pass/fail of every limit of ``specs``, on the sampled loop (Specs' convention: the 1 mm peak
        voltage from the sampled step's controller output), Cmax = ||C||inf of the continuous controller."""
        analysis, sampled = ev.design.analysis, ev.sampled
        if not sampled.stable:
            return [{"name": "stable", "limit": None, "value": None, "pass": False}]
        samples = until(ev.samples, sampled.step.horizon_s or 1.0)
        margins = [m.db for m in sampled.frequency.gain_margins]
        lower = max([m for m in margins if m < 0], default=-np.inf)
        upper = min([m for m in margins if m >= 0], default=np.inf)
        step, freq = sampled.step, sampled.frequency

        def finite(v):
            return np.inf if v is None else v
        values = {"settling_time_s": finite(step.settling_time_s), "overshoot_pct": finite(step.overshoot_pct),
                  "steady_state_error": abs(finite(step.steady_state_error)),
                  "cmax_db": analysis.controller.hinf_db,
                  "peak_voltage_per_mm_V": float(np.max(np.abs(samples["u_per_unit"]))) * 1e-3,
                  "phase_margin_deg": np.nan if freq.phase_margin_deg is None else freq.phase_margin_deg,
                  "gain_margin_db": min(-lower, upper), "ms_db": finite(freq.Ms_db)}
        out = []
        for name, amount in excess(specs, values).items():
            key = SPEC_VALUE_KEYS.get(name, name)
            out.append({"name": name, "limit": getattr(specs, name), "value": values[key],
                        "pass": bool(float(amount) == 0.0)})
        return out

    def _metrics(self, ev, mark):
        """The page's flat metrics: analyze --json keys (continuous), ``sampled_*`` for the sampled loop."""
        a = ev.design.analysis
        step, margins, ctrl = a.step.to_dict(), a.margins.to_dict(), a.controller.to_dict()
        out = {key: step[key] for key in ("settling_time_s", "overshoot_pct", "rise_time_s", "peak_time_s",
                                          "final_value", "steady_state_error")}
        out.update({key: margins[key] for key in ("phase_margin_deg", "gain_margin_db", "w_c_rad_s", "delay_margin_s",
                                                  "Ms_db", "Mt_db", "w_BT_rad_s")})
        out.update({"hinf": ctrl["hinf"], "hinf_db": ctrl["hinf_db"]})
        effort = a.control_effort
        step_m = _number(ev.request, "step_m", DEFAULT_STEP_M, check_positive)
        out["control_peak_V"] = None if effort is None else effort.peak_abs * step_m
        s = ev.sampled
        out.update({"sampled_" + key: s.step.to_dict()[key] for key in ("settling_time_s", "overshoot_pct")})
        out.update({"sampled_phase_margin_deg": s.frequency.phase_margin_deg, "sampled_Ms_db": s.frequency.Ms_db,
                    "sampled_max_pole_magnitude": s.max_pole_magnitude})
        out.update({"marker_w_rad_s": mark["w_rad_s"], "S_abs": mark["S_abs"], "T_abs": mark["T_abs"]})
        return out

    def evaluate(self, request):
        """``POST /api/evaluate``: the design's analyses, metrics, spec checks and every plotted curve."""
        specs = self.request_specs(request)
        ev = self._evaluate(request)
        a = ev.design.analysis
        w_marker = _number(request, "marker_w_rad_s", a.margins.w_c_rad_s or 100.0, check_positive)
        points = request.get("frequency_points", 1000)
        with field_errors("frequency_points"):
            points = check_int(points, "frequency_points", DESIGNER, DesignError, minimum=10,
                               maximum=MAX_FREQUENCY_POINTS)
        step_points = request.get("step_points", 2000)
        with field_errors("step_points"):
            step_points = check_int(step_points, "step_points", DESIGNER, DesignError, minimum=10,
                                    maximum=MAX_STEP_POINTS)
        step_m = _number(request, "step_m", DEFAULT_STEP_M, check_positive)
        mark = marker(ev.loop, w_marker)
        horizon = a.step.horizon_s if a.step.horizon_s else 1.0
        with field_errors("step_points"):
            steps = step_curves(ev.loop, until(ev.samples, horizon), horizon, step_points, step_m)
        ks_range = ev.design.parameters.get("ks_range")
        return {"analysis": a.to_dict(), "sampled": ev.sampled.to_dict(), "expression": ev.design.expression,
                "plant_expression": ev.plant.expression, "parameters": ev.design.parameters,
                "ks_range": ks_range, "metrics": self._metrics(ev, mark), "specs": self._spec_checks(ev, specs),
                "spec_limits": specs.to_dict(),
                "marker": mark, "circles": circles(a.margins.Ms, a.margins.Mt),
                "frequency": frequency_curves(ev.loop, points), "step": steps, "notes": list(ev.design.notes)}

    # --- twin, export, store -----------------------------------------------------------------------------------
    def twin(self, request):
        """``POST /api/twin``: the design on the nonlinear twin of the request's rig (the request's step, 1 mm by default, at 0.05 s, the
        report's scenario, with saturation), beside the sampled linear step."""
        ev = self._evaluate(request)
        if ev.plant.rig is None:
            raise FieldError("The twin needs a rig: choose a rig and gap as the plant, not an expression.", "plant")
        duration = _number(request, "duration_s", 0.5, check_positive)
        step_m = _number(request, "step_m", DEFAULT_STEP_M, check_positive)
        rig = dataclasses.replace(ev.plant.rig, sample_period_s=ev.deq.period_s)
        with field_errors("duration_s"):
            result = simulate(twin_scenario(rig, ev.design, "step", duration, step_m=step_m))
        linear = None
        if ev.sampled.stable:
            samples = sampled_step(ev.deq, ev.plant.tf, ev.sampled.delay_samples, duration)
            linear = {"time_s": 0.05 + samples["t_s"], "gap_m": rig.z0_m + step_m * samples["y"],
                      "control_V": step_m * samples["u_per_unit"]}
        return {"metrics": result.metrics.to_dict(), "warnings": list(result.warnings),
                "series": {name: result.series[name] for name in TWIN_SERIES if name in result.series},
                "linear": linear, "z0_m": rig.z0_m, "step_m": step_m}

    def export(self, request):
        """``POST /api/export``: ``format`` one of design_json, design_toml (reloadable by ``maglab analyze
        --plant ... --controller ...``), equations, c, coefficients_json, report_markdown (a report section);
        returns ``{format, files}``."""
        fmt = request.get("format") if isinstance(request, dict) else None
        if fmt not in EXPORT_FORMATS:
            raise FieldError(f"The 'format' parameter of {DESIGNER} must be one of {', '.join(EXPORT_FORMATS)}. "
                             f"Got {fmt!r} instead.", "format")
        ev = self._evaluate(request)
        name = "maglab_controller"
        if fmt == "equations":
            return {"format": fmt, "files": {f"{name}.txt": difference_equations_text(ev.deq)}}
        if fmt == "c":
            return {"format": fmt, "files": c_source(ev.deq, name)}
        if fmt == "coefficients_json":
            return {"format": fmt, "files": {f"{name}.json": coefficients_json(ev.deq, method="tustin")}}
        data = design_record(ev)
        if fmt == "report_markdown":
            mark = marker(ev.loop, ev.design.analysis.margins.w_c_rad_s or 100.0)
            text = report_section(data, self._metrics(ev, mark), self._spec_checks(ev, self.request_specs(request)),
                                  ev.sampled.step.settling_band)
            return {"format": fmt, "files": {"design.md": text}}
        text = json.dumps(data, indent=2) + "\n" if fmt == "design_json" else tomli_w.dumps(data)
        return {"format": fmt, "files": {f"design.{fmt.split('_')[1]}": text}}

    def store(self, request):
        """``POST /api/designs``: evaluate and keep the design (``name`` optional); returns the stored list."""
        ev = self._evaluate(request)
        mark = marker(ev.loop, ev.design.analysis.margins.w_c_rad_s or 100.0)
        name = request.get("name") or f"design {len(self._stored) + 1}"
        if not isinstance(name, str) or len(name) > 80:
            raise FieldError(f"The 'name' parameter of {DESIGNER} must be a text of at most 80 characters. "
                             f"Got {name!r} instead.", "name")
        horizon = ev.design.analysis.step.horizon_s or 1.0
        t, y = step_response(ev.loop.T_zpk, horizon, STORED_STEP_POINTS)
        entry = {"name": name, "record": design_record(ev), "metrics": self._metrics(ev, mark),
                 "specs": self._spec_checks(ev, self.request_specs(request)), "step": {"t_s": t, "y": y}}
        with self._lock:
            if len(self._stored) >= MAX_STORED_DESIGNS:
                raise FieldError(f"At most {MAX_STORED_DESIGNS} designs can be stored in one session.", "name")
            self._stored.append(entry)
        return self.stored()

    def tune(self, request):
        """``POST /api/tune``: start :func:`maglab.design.auto.auto_design` of the request's family on its plant
        from its parameters (:func:`maglab.web.tune.start_point`), under the request's specs at its period and
        delay; returns the job ``{id, done, message, start, notes, result, error}``."""
        if not isinstance(request, dict):
            raise FieldError(f"The request of {DESIGNER} must be a JSON object. Got {request!r} instead.", "request")
        plant = self.plant(request.get("plant"))
        period = _number(request, "period_s", self.rig.sample_period_s, check_positive)
        delay = request.get("delay_samples", 0)
        with field_errors("delay_samples"):
            delay = check_int(delay, "delay_samples", DESIGNER, DesignError, minimum=0, maximum=10)
        specs = self.request_specs(request).replace(period_s=period, delay_samples=delay)
        with field_errors("family"):
            return self._tune_jobs.start(request.get("family", "bmethod"), plant.tf, specs, request.get("params", {}))

    def tune_status(self, request):
        """``POST /api/tune/status`` with ``{"job": ID}``: the job's progress and, once done, the tuned ``params``."""
        with field_errors("job"):
            return self._tune_jobs.status(request.get("job") if isinstance(request, dict) else None)

    def stored(self):
        """``GET /api/designs``: the stored designs, in order, with their metrics (for side-by-side comparison)."""
        with self._lock:
            return {"designs": list(self._stored)}

    def describe(self):
        """``GET /api/session``: the families (defaults for the session's plant), rigs, defaults and specs."""
        defaults = plant_defaults(self.plant(None).tf)
        return {"families": [f.to_dict(defaults.get(f.name)) for f in FAMILIES.values()],
                "rigs": [self.rig.name] + [n for n in bundled_rig_names() if n != self.rig.name],
                "rig": self.rig.name, "z0_m": self.z0_m, "period_s": self.rig.sample_period_s,
                "specs": self.specs.to_dict(), "source": self.source, "export_formats": list(EXPORT_FORMATS)}


def design_record(ev):
    """The design as plain data: family and parameters, the plant and controller as ``zpk`` text (``maglab analyze
    --plant PLANT --controller CONTROLLER`` reloads it), the sampling and the command line."""
    plant = {"expression": ev.plant.expression}
    if ev.plant.rig is not None:
        plant.update({"rig": ev.plant.rig.name, "z0_m": ev.plant.z0_m})
    params = {k: v for k, v in ev.request.get("params", {}).items() if v is not None}
    return {"family": ev.request.get("family", "bmethod"), "parameters": params, "plant": plant,
            "controller": {"expression": ev.design.expression},
            "sampling": {"period_s": ev.deq.period_s, "delay_samples": ev.sampled.delay_samples},
            "analyze_command": f"maglab analyze --plant '{ev.plant.expression}' "
                               f"--controller '{ev.design.expression}'"}
