""""Tune": the library's automatic designer (:func:`maglab.design.auto.auto_design`: a seeded search on the SAMPLED
loop under the request's specs, verified by ``analyze_discrete_loop``) started at the page's current point, on a
background thread whose progress the page polls; its design comes back as the page's parameters.

Every family of the page is tuned (page -> auto_design kind: ``bmethod`` -> ``bmethod``, ``pd`` -> ``pd``,
``pid`` -> ``pid``, ``lead_lag`` -> ``lead``). The current point is mapped onto the search's coordinates
(:func:`start_point`) and is a member of the search's first population, so its best screened candidates are at
least as good as the current one; it still explores the family's whole box (a search confined around the
point on the continuous loop, ``design.tune``, was tried first and, at the rig's 10 ms period, ran to omega2
values whose sampled loop is unstable).
"""

import itertools
import threading

import numpy as np

from maglab.design.auto import MIN_SECTION_PHASE_DEG, auto_design, plant_scales
from maglab.design.leadlag import lead_lag_from_section
from maglab.errors import DesignError, MaglabError
from maglab.web.families import DESIGNER, build_design

AUTO_KINDS = {"bmethod": "bmethod", "pd": "pd", "pid": "pid", "lead_lag": "lead"}   # page family -> auto kind
TUNABLE = tuple(AUTO_KINDS)
MAX_JOBS = 20
FLAT_LEAD_DEG = 1.0   # the search's smallest lead phase: the start of a Method B without a lead


def _section(zero_rad_s, pole_rad_s):
    """(phi_max_deg, omega_max_rad_s) of one lead/lag section (eq. 4.36 inverted)."""
    section = lead_lag_from_section(zero_rad_s, pole_rad_s)
    return section.phi_max_deg, section.omega_max_rad_s


def _pid_series(kp, ki, kd, tf):
    """(k, wi, wz) of ``k (1 + wi/s)(1 + s/wz)/(1 + tf s)`` equal to ``kp + ki/s + kd s/(1 + tf s)``; DesignError
    when the zeros are not real and negative (the search's PID has real zeros)."""
    a, b, c = kp * tf + kd, kp + ki * tf, ki
    roots = np.roots([a, b, c]) if a != 0 else np.array([-c / b]) if b != 0 else np.array([])
    if len(roots) != 2 or np.any(np.abs(np.imag(roots)) > 1e-9 * np.abs(roots)) or np.any(np.real(roots) >= 0):
        raise DesignError(f"The current PID has zeros {', '.join(f'{complex(r):.4g}' for r in roots) or 'none'}; the "
                          "search's PID has two real negative zeros, so it starts from its own population.")
    wi, wz = sorted(-np.real(roots))
    return ki / wi, wi, wz


def start_point(family_name, plant, params, period_s):
    """The page's design (``family_name`` with ``params`` on ``plant``) as :func:`auto_design`'s ``start`` (its
    search coordinates at ``period_s``), and a note on what the mapping changed (empty when nothing).

    Method B: the loop DC gain |J(0)|, omega2, the lead as (phi_max, omega_max) (no lead: phi = 1 deg, the
    search's flattest), the lag as (s1, s1/p1) (no lag: ratio 1); J1 (omega1) is not searched. PD and lead/lag:
    the loop DC gain |C(0)| |P(0)|-scale of the search; PID through its series form (real zeros only)."""
    scales = plant_scales(plant, period_s)
    design = build_design(family_name, plant, params, analyze=False)
    p, ref, a = design.parameters, scales.reference_gain, scales.instability_rad_s
    notes = []
    if family_name == "bmethod":
        lead = p["leads"][0] if p["leads"] else None
        lag = p["static_error_lag"]
        phi, wm = _section(lead["zero_rad_s"], lead["pole_rad_s"]) if lead else (FLAT_LEAD_DEG, a)
        if p.get("omega1_rad_s") is not None:
            notes.append("J1 (omega1) is not searched: the tuned design has none")
        return {"loop_dc_gain": p["loop_dc_gain"], "omega2_rad_s": p["omega2_rad_s"], "lead_phi_max_deg": phi,
                "lead_omega_max_rad_s": wm, "s1_rad_s": lag["zero_rad_s"] if lag else a / 10.0,
                "lag_ratio": lag["zero_rad_s"] / lag["pole_rad_s"] if lag else 1.0}, notes
    if family_name == "pd":
        return {"loop_dc_gain": abs(p["gain"]) * ref, "zero_rad_s": 1.0 / p["td_s"],
                "filter_ratio": p["td_s"] / p["filter_time_s"]}, notes
    if family_name == "pid":
        k, wi, wz = _pid_series(p["kp"], p["ki"], p["kd"], p["filter_time_s"])
        return {"pd_dc_gain": abs(k) * ref, "integral_rad_s": wi, "zero_rad_s": wz,
                "filter_ratio": 1.0 / (wz * p["filter_time_s"])}, notes
    sections = [(s["phi_max_deg"], s["omega_max_rad_s"]) for s in p["sections"]]
    second = sections[1] if len(sections) > 1 else (MIN_SECTION_PHASE_DEG, sections[0][1])
    return {"loop_dc_gain": abs(p["gain"]) * ref, "lead_phi_max_deg": sections[0][0],
            "lead_omega_max_rad_s": sections[0][1], "second_phi_max_deg": second[0],
            "second_omega_max_rad_s": second[1]}, notes


def page_parameters(family_name, parameters):
    """The page's parameters of an auto design's ``parameters`` (Method B: at most one lead, no (1 + s/s0)^q)."""
    if family_name == "pid":
        return {key: parameters[key] for key in ("kp", "ki", "kd", "filter_time_s")}
    if family_name == "pd":
        return {key: parameters[key] for key in ("gain", "td_s", "filter_time_s")}
    if family_name == "lead_lag":
        sections = parameters["sections"]
        out = {"gain": parameters["gain"], "zero1_rad_s": sections[0]["zero_rad_s"],
               "pole1_rad_s": sections[0]["pole_rad_s"], "zero2_rad_s": None, "pole2_rad_s": None}
        if len(sections) > 1:
            out.update({"zero2_rad_s": sections[1]["zero_rad_s"], "pole2_rad_s": sections[1]["pole_rad_s"]})
        return out
    leads, lag = parameters.get("leads") or [], parameters.get("static_error_lag")
    if len(leads) > 1 or parameters.get("q"):
        raise DesignError(f"The tuned Method B has {len(leads)} leads and q = {parameters.get('q')}; {DESIGNER} "
                          "shows one lead and q = 0.")
    return {"ks": parameters["ks"], "omega2_rad_s": parameters["omega2_rad_s"], "k": int(parameters["k"]),
            "omega1_rad_s": parameters.get("omega1_rad_s"),
            "lag_zero_rad_s": lag["zero_rad_s"] if lag else None, "lag_pole_rad_s": lag["pole_rad_s"] if lag else None,
            "lead_zero_rad_s": leads[0]["zero_rad_s"] if leads else None,
            "lead_pole_rad_s": leads[0]["pole_rad_s"] if leads else None}


class TuneJobs:
    """Background tuning runs: ``start`` returns a job, ``status`` its progress and, when done, the result."""

    def __init__(self):
        self._jobs = {}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()

    def start(self, family_name, plant, specs, params):
        """Start :func:`auto_design` of ``family_name`` on ``plant`` under ``specs`` (period and delay included),
        from the page's ``params`` (:func:`start_point`; a point the search cannot start from is reported in the
        job's messages and the search starts from its own population).

        Returns the job ``{id, done, message, start, result, error}``; DesignError when the family cannot be
        tuned or a run is already going."""
        if family_name not in TUNABLE:
            raise DesignError(f"The 'family' parameter of tune in {DESIGNER} must be one of {', '.join(TUNABLE)}. "
                              f"Got {family_name!r} instead.")
        try:
            start, notes = start_point(family_name, plant, params, specs.period_s)
            start = {name: float(value) for name, value in start.items()}
        except MaglabError as error:
            start, notes = None, [str(error)]
        with self._lock:
            if any(not j["done"] for j in self._jobs.values()) or len(self._jobs) >= MAX_JOBS:
                raise DesignError("A tuning run is already going (or this session ran too many); wait for it.")
            job_id = next(self._ids)
            job = {"id": job_id, "done": False, "message": "starting from the current point" if start else
                   "starting from the search's own population", "start": start, "notes": notes,
                   "result": None, "error": None}
            self._jobs[job_id] = job

        def progress(message):
            job["message"] = message

        def run():
            try:
                auto = auto_design(AUTO_KINDS[family_name], plant, specs, seed=0, progress=progress, start=start)
                job["result"] = {"params": page_parameters(family_name, auto.design.parameters),
                                 "meets_specs": bool(auto.meets), "evaluated": auto.evaluated,
                                 "violations": [v["name"] for v in auto.violations]}
            except MaglabError as error:
                job["error"] = str(error)
            finally:
                job["done"] = True

        threading.Thread(target=run, name=f"maglab-tune-{job_id}", daemon=True).start()
        return dict(job)

    def status(self, job_id):
        """The job's state: ``{id, done, message, start, notes, result, error}``."""
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            raise DesignError(f"The 'job' parameter of tune in {DESIGNER} must be a job's id. Got {job_id!r} instead.")
        return dict(job)
