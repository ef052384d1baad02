"""Simulation scenarios: a TOML file (or dict) validated into a frozen :class:`Scenario`.

Every table and key is checked; an unknown key raises ScenarioError naming it. Units are in the key names.
See docs/simulation.md for the full schema; ``bundled_scenario_names()`` lists the shipped files.
"""

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from maglab.errors import ScenarioError
from maglab.validate import check_choice, check_int, check_positive, check_real

OWNER = "Scenario"

SENSOR_KINDS = ("rig", "capacitive", "laser", "coaxial_lasers")
REFERENCE_KINDS = ("constant", "step", "staircase")
DISTURBANCE_KINDS = ("force_step", "force_impulse", "added_mass", "ripple")

# Allowed keys per table; the value says how to check it.
_SCHEMA = {
    "scenario": {"name": "str", "description": "str", "rig": "str", "duration_s": "positive", "seed": "count"},
    "operating_point": {"z0_m": "positive", "start": "str"},
    "controller": {"expression": "str", "design": "str", "method": "str", "prewarp_rad_s": "positive",
                   "anti_windup": "bool", "output_min_V": "real", "output_max_V": "real"},
    "sampling": {"period_s": "positive"},
    "reference": {"kind": "str", "step_m": "real", "time_s": "nonnegative", "levels_m": "reals",
                  "times_s": "reals", "prefilter": "str"},
    "sensor": {"kind": "str", "bandwidth_Hz": "nonnegative", "delay_samples": "count", "noise_rms_V": "nonnegative",
               "noise_rms_m": "nonnegative", "adc_min_V": "real", "adc_max_V": "real", "adc_min_m": "real",
               "adc_max_m": "real", "adc_bits": "count", "distance_m": "positive", "ball_diameter_m": "positive"},
    "dac": {"min_V": "real", "max_V": "real", "bits": "count"},
    "driver": {"bandwidth_Hz": "nonnegative"},
    "integration": {"max_substep_s": "positive", "substeps": "count", "tolerance_m": "positive"},
}
_DISTURBANCE_KEYS = {
    "force_step": {"kind": "str", "time_s": "nonnegative", "force_N": "real", "duration_s": "positive"},
    "force_impulse": {"kind": "str", "time_s": "nonnegative", "impulse_N_s": "real"},
    "added_mass": {"kind": "str", "time_s": "nonnegative", "mass_kg": "real"},
    "ripple": {"kind": "str", "amplitude_V": "nonnegative", "frequency_Hz": "positive", "phase_rad": "real"},
}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: one dict per table (only the keys given), plus the disturbances list.

    Defaults are applied where the scenario is run (:mod:`maglab.sim.setup`), from the rig and docs/simulation.md.
    """

    name: str
    rig: str
    duration_s: float
    seed: int
    description: str = ""
    operating_point: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    sampling: dict = field(default_factory=dict)
    reference: dict = field(default_factory=dict)
    sensor: dict = field(default_factory=dict)
    dac: dict = field(default_factory=dict)
    driver: dict = field(default_factory=dict)
    integration: dict = field(default_factory=dict)
    disturbances: tuple = ()
    source: str = ""

    def to_dict(self):
        """The scenario as plain data (the tables as given, disturbances as a list)."""
        out = {"scenario": {"name": self.name, "rig": self.rig, "duration_s": self.duration_s, "seed": self.seed}}
        if self.description:
            out["scenario"]["description"] = self.description
        for table in ("operating_point", "controller", "sampling", "reference", "sensor", "dac", "driver",
                      "integration"):
            if getattr(self, table):
                out[table] = dict(getattr(self, table))
        if self.disturbances:
            out["disturbances"] = [dict(d) for d in self.disturbances]
        return out

    def replace(self, **tables):
        """A copy with some tables updated key by key, e.g. ``replace(sampling={"period_s": 0.001})``;
        the merged result is validated again."""
        data = self.to_dict()
        for table, values in tables.items():
            if table == "disturbances":
                data["disturbances"] = list(values)
            else:
                data.setdefault(table, {}).update(values)
        return scenario_from_dict(data, source=self.source)


def _check(value, kind, name):
    if kind == "str":
        if not isinstance(value, str) or not value.strip():
            raise ScenarioError(f"The '{name}' parameter of {OWNER} must be a non-empty string. Got {value!r} instead.")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ScenarioError(f"The '{name}' parameter of {OWNER} must be true or false. Got {value!r} instead.")
        return value
    if kind == "count":
        return check_int(value, name, OWNER, ScenarioError, minimum=0)
    if kind == "positive":
        return check_positive(value, name, OWNER, ScenarioError)
    if kind == "nonnegative":
        return check_real(value, name, OWNER, ScenarioError, minimum=0.0)
    if kind == "real":
        return check_real(value, name, OWNER, ScenarioError)
    if kind == "reals":
        if not isinstance(value, list) or not value:
            raise ScenarioError(f"The '{name}' parameter of {OWNER} must be a non-empty list of numbers. "
                                f"Got {value!r} instead.")
        return tuple(check_real(v, f"{name}[{k}]", OWNER, ScenarioError) for k, v in enumerate(value))
    raise AssertionError(kind)


def _table(data, name, schema):
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise ScenarioError(f"The '[{name}]' entry of {OWNER} must be a table. Got {table!r} instead.")
    for key in table:
        if key not in schema:
            raise ScenarioError(f"Unknown key '{name}.{key}' in {OWNER} (allowed: {', '.join(sorted(schema))}).")
    return {key: _check(value, schema[key], f"{name}.{key}") for key, value in table.items()}


def _disturbances(data):
    items = data.get("disturbances", [])
    if not isinstance(items, list):
        raise ScenarioError(f"The 'disturbances' entry of {OWNER} must be an array of tables ([[disturbances]]). "
                            f"Got {items!r} instead.")
    out = []
    for k, item in enumerate(items):
        where = f"disturbances[{k}]"
        if not isinstance(item, dict):
            raise ScenarioError(f"The '{where}' entry of {OWNER} must be a table. Got {item!r} instead.")
        kind = check_choice(item.get("kind"), f"{where}.kind", OWNER, DISTURBANCE_KINDS, ScenarioError)
        out.append(_table({where: item}, where, _DISTURBANCE_KEYS[kind]))
    return tuple(out)


def _cross_checks(tables):
    controller = tables["controller"]
    if ("expression" in controller) == ("design" in controller):
        raise ScenarioError(f"The '[controller]' table of {OWNER} must give exactly one of 'expression' or 'design'.")
    op = tables["operating_point"]
    if "start" in op:
        check_choice(op["start"], "operating_point.start", OWNER, ("equilibrium", "support"), ScenarioError)
    ref = tables["reference"]
    kind = check_choice(ref.get("kind", "step"), "reference.kind", OWNER, REFERENCE_KINDS, ScenarioError)
    if kind == "staircase":
        if "levels_m" not in ref or "times_s" not in ref or len(ref["levels_m"]) != len(ref["times_s"]):
            raise ScenarioError(f"A staircase reference of {OWNER} needs 'reference.levels_m' and 'reference.times_s' "
                                f"of equal length. Got {ref.get('levels_m')!r} and {ref.get('times_s')!r}.")
        if any(t2 <= t1 for t1, t2 in zip(ref["times_s"], ref["times_s"][1:])):
            raise ScenarioError(f"The 'reference.times_s' parameter of {OWNER} must increase. "
                                f"Got {list(ref['times_s'])!r} instead.")
    sensor = tables["sensor"]
    check_choice(sensor.get("kind", "rig"), "sensor.kind", OWNER, SENSOR_KINDS, ScenarioError)
    for low, high, table in (("adc_min_V", "adc_max_V", "sensor"), ("adc_min_m", "adc_max_m", "sensor"),
                             ("min_V", "max_V", "dac"), ("output_min_V", "output_max_V", "controller")):
        values = tables[table]
        if low in values and high in values and values[low] >= values[high]:
            raise ScenarioError(f"The '{table}.{high}' parameter of {OWNER} must be greater than {table}.{low} "
                                f"({values[low]!r}). Got {values[high]!r} instead.")


def scenario_from_dict(data, source=""):
    """Validate a parsed scenario (dict) and build the :class:`Scenario`; raise ScenarioError naming the key."""
    if not isinstance(data, dict):
        raise ScenarioError(f"A scenario must be a TOML table. Got {type(data).__name__} instead.")
    allowed = set(_SCHEMA) | {"disturbances"}
    for key in data:
        if key not in allowed:
            raise ScenarioError(f"Unknown key '{key}' in {OWNER} (allowed: {', '.join(sorted(allowed))}).")
    tables = {name: _table(data, name, schema) for name, schema in _SCHEMA.items()}
    _cross_checks(tables)
    head = tables.pop("scenario")
    for key in ("name", "duration_s"):
        if key not in head:
            raise ScenarioError(f"The 'scenario.{key}' parameter of {OWNER} is missing.")
    if not math.isfinite(head["duration_s"]):
        raise ScenarioError(f"The 'scenario.duration_s' parameter of {OWNER} must be finite.")
    return Scenario(name=head["name"], rig=head.get("rig", "mcgill-2015"), duration_s=head["duration_s"],
                    seed=head.get("seed", 0), description=head.get("description", ""),
                    disturbances=_disturbances(data), source=str(source), **tables)


def _bundled_dir():
    return resources.files("maglab.sim") / "scenarios"


def bundled_scenario_names():
    """Names of the scenarios shipped with maglab (src/maglab/sim/scenarios/*.toml)."""
    return sorted(p.name[:-5] for p in _bundled_dir().iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path):
    """Load a scenario from a TOML path or a bundled name (``"default"``); raise ScenarioError if invalid."""
    text_path = Path(str(name_or_path))
    if text_path.suffix == ".toml" or text_path.exists():
        if not text_path.is_file():
            raise ScenarioError(f"Scenario file not found: '{text_path}'.")
        raw, source = text_path.read_bytes(), str(text_path)
    else:
        if str(name_or_path) not in bundled_scenario_names():
            raise ScenarioError(f"Unknown scenario '{name_or_path}' (bundled: {', '.join(bundled_scenario_names())}); "
                                f"give a .toml path or a bundled name.")
        entry = _bundled_dir() / f"{name_or_path}.toml"
        raw, source = entry.read_bytes(), f"bundled:{name_or_path}"
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ScenarioError(f"Scenario '{source}' is not valid TOML: {error}") from None
    return scenario_from_dict(data, source=source)
