"""The designer's controller families: their parameters (name, unit, slider range, default) and the one call into
``maglab.design`` that turns a parameter dict into a :class:`~maglab.design.Design`.

The page draws one slider and one number box per :class:`Parameter`; optional parameters (``optional=True``, None =
the factor is absent) get a checkbox. No validation is done here beyond the presence of each name: the design
functions check every value and their messages (``The 'ks' parameter of Method B must be ...``) reach the page.
"""

from dataclasses import asdict, dataclass

from maglab.design import bmethod, lead_lag_controller, pd, pd_filtered, pid, pid_pole_placement
from maglab.design.leadlag import lead_lag_from_section
from maglab.errors import DesignError, MaglabError

DESIGNER = "the designer"


@dataclass(frozen=True)
class Parameter:
    """One slider: ``name`` (the design function's keyword, unit in the name), its range and its default."""

    name: str
    label: str
    minimum: float
    maximum: float
    default: float | None
    log: bool = True
    integer: bool = False
    optional: bool = False

    def to_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class Family:
    """A controller family: its parameters and the field an error without a named parameter belongs to."""

    name: str
    label: str
    parameters: tuple
    default_field: str

    def to_dict(self, defaults=None):
        params = [p.to_dict() for p in self.parameters]
        for p in params:
            if defaults and p["name"] in defaults:
                p["default"] = defaults[p["name"]]
        return {"name": self.name, "label": self.label, "parameters": params, "default_field": self.default_field}


METHOD_B = Family("bmethod", "Method B: J = Ks P2 J1 J11 J2 J3", (
    Parameter("ks", "Ks (Table 4.1)", 1.0, 5000.0, 80.0),
    Parameter("omega2_rad_s", "omega2 (J3) rad/s", 10.0, 20000.0, 490.0),
    Parameter("k", "k (J3 order)", 1, 8, 3, log=False, integer=True),
    Parameter("omega1_rad_s", "omega1 (J1 low-pass) rad/s", 1.0, 20000.0, None, optional=True),
    Parameter("lag_zero_rad_s", "J11 lag zero s1 rad/s", 0.01, 1000.0, None, optional=True),
    Parameter("lag_pole_rad_s", "J11 lag pole p1 rad/s", 0.001, 1000.0, None, optional=True),
    Parameter("lead_zero_rad_s", "J2 lead zero rad/s", 1.0, 10000.0, None, optional=True),
    Parameter("lead_pole_rad_s", "J2 lead pole rad/s", 1.0, 10000.0, None, optional=True),
), "ks")
PD = Family("pd", "PD: C = gain (1 + Td s)/(1 + Tf s)", (
    Parameter("gain", "gain V/m (signed)", -5000.0, 0.0, -500.0, log=False),
    Parameter("td_s", "Td s", 1e-4, 1.0, 0.03),
    Parameter("filter_time_s", "Tf s", 1e-5, 0.1, 0.003),
), "gain")
PID = Family("pid", "PID: C = kp + ki/s + kd s/(1 + Tf s)", (
    Parameter("kp", "kp V/m", -5000.0, 5000.0, -500.0, log=False),
    Parameter("ki", "ki V/(m s)", -100000.0, 100000.0, -1000.0, log=False),
    Parameter("kd", "kd V s/m", -100.0, 100.0, -15.0, log=False),
    Parameter("filter_time_s", "Tf s", 1e-5, 0.1, 0.003),
), "kp")
LEAD_LAG = Family("lead_lag", "lead/lag: C = gain (1 + s/z1)/(1 + s/p1) (1 + s/z2)/(1 + s/p2)", (
    Parameter("gain", "gain C(0) V/m (signed)", -5000.0, 0.0, -500.0, log=False),
    Parameter("zero1_rad_s", "section 1 zero rad/s", 0.1, 10000.0, 33.0),
    Parameter("pole1_rad_s", "section 1 pole rad/s", 0.1, 100000.0, 330.0),
    Parameter("zero2_rad_s", "section 2 zero rad/s", 0.1, 10000.0, None, optional=True),
    Parameter("pole2_rad_s", "section 2 pole rad/s", 0.1, 100000.0, None, optional=True),
), "gain")
FAMILIES = {family.name: family for family in (METHOD_B, PD, PID, LEAD_LAG)}


def family_named(name):
    """The :class:`Family` called ``name``; DesignError naming the field ``family`` otherwise."""
    if name not in FAMILIES:
        raise DesignError(f"The 'family' parameter of {DESIGNER} must be one of {', '.join(FAMILIES)}. "
                          f"Got {name!r} instead.")
    return FAMILIES[name]


def _pair(params, zero, pole):
    """(zero, pole) when both are given, None when neither; DesignError naming the missing one otherwise."""
    z, p = params.get(zero), params.get(pole)
    if (z is None) != (p is None):
        missing = pole if p is None else zero
        raise DesignError(f"The '{missing}' parameter of {DESIGNER} must be given with "
                          f"'{zero if missing == pole else pole}'. Got None instead.")
    return None if z is None else (z, p)


def _check_names(family, params):
    if not isinstance(params, dict):
        raise DesignError(f"The 'params' parameter of {DESIGNER} must be an object. Got {params!r} instead.")
    known = {p.name for p in family.parameters}
    for key in params:
        if key not in known:
            raise DesignError(f"Unknown parameter '{key}' for {family.label} (allowed: {', '.join(sorted(known))}).")
    for p in family.parameters:
        if not p.optional and params.get(p.name) is None:
            raise DesignError(f"The '{p.name}' parameter of {DESIGNER} must be given. Got None instead.")


def build_design(family_name, plant, params, analyze=True):
    """The Design of ``family_name`` with ``params`` (name -> value, None = absent factor) on ``plant``.

    Parameters
    ----------
    family_name : str
        One of :data:`FAMILIES`.
    plant : control.TransferFunction
        P(s), driver input (V) to gap (m).
    params : dict
        The family's parameters (SI units, rad/s, s).
    analyze : bool
        False: no LoopAnalysis (the closed loop's stability is still checked), for callers that analyse the loop
        themselves.

    Returns
    -------
    maglab.design.Design
        With its continuous :class:`~maglab.lti.LoopAnalysis` unless ``analyze`` is False. DesignError (a
        MaglabError) on a bad value or an unstable loop, with the design function's own message.
    """
    family = family_named(family_name)
    _check_names(family, params)
    if family is METHOD_B:
        lead = _pair(params, "lead_zero_rad_s", "lead_pole_rad_s")
        return bmethod(plant, params["ks"], omega2_rad_s=params["omega2_rad_s"], k=params["k"],
                       omega1_rad_s=params.get("omega1_rad_s"),
                       static_error_lag=_pair(params, "lag_zero_rad_s", "lag_pole_rad_s"),
                       leads=() if lead is None else (lead,), analyze=analyze)
    if family is PD:
        return pd(plant, params["gain"], params["td_s"], params["filter_time_s"], analyze=analyze)
    if family is PID:
        return pid(plant, params["kp"], params["ki"], params["kd"], params["filter_time_s"], analyze=analyze)
    sections = [lead_lag_from_section(params["zero1_rad_s"], params["pole1_rad_s"])]
    second = _pair(params, "zero2_rad_s", "pole2_rad_s")
    if second is not None:
        sections.append(lead_lag_from_section(*second))
    return lead_lag_controller(plant, params["gain"], *sections, analyze=analyze)


def plant_defaults(plant):
    """Starting values of the PD, PID and lead/lag sliders for ``plant`` (zeta = 0.7, omega_n = 60 rad/s by
    :func:`~maglab.design.pd_filtered` and :func:`~maglab.design.pid_pole_placement`); {} for a family whose
    placement fails on this plant (the static defaults then stand)."""
    out = {}
    try:
        p = pd_filtered(plant, 0.7, 60.0, analyze=False).parameters
        out["pd"] = {"gain": p["gain"], "td_s": p["td_s"], "filter_time_s": p["filter_time_s"]}
        out["lead_lag"] = {"gain": p["gain"], "zero1_rad_s": 1.0 / p["td_s"], "pole1_rad_s": 1.0 / p["filter_time_s"]}
    except MaglabError:
        pass
    try:
        out["pid"] = {k: v for k, v in pid_pole_placement(plant, 0.7, 60.0, analyze=False).parameters.items()
                      if k in ("kp", "ki", "kd", "filter_time_s")}
    except MaglabError:
        pass
    return out
