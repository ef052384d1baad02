"""Simulation scenarios: a TOML file (or dict) validated into a frozen :class:`Scenario`.

Every table and key is checked; an unknown key raises ScenarioError naming it. Units are in the key names.
The rig is resolved when the scenario is loaded: ``scenario.rig`` names a bundled rig or a rig file (a relative
path is relative to the scenario file's folder), a ``[rig]`` table holds a whole rig file inline, or the caller
passes a :class:`~maglab.rig.Rig` object. See docs/simulation.md for the full schema;
``bundled_scenario_names()`` lists the shipped files.
"""

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from maglab.errors import RigError, ScenarioError
from maglab.rig import DEFAULT_RIG, Rig, bundled_rig_names, load_rig, rig_from_dict, rig_to_dict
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
    """A validated scenario: its :class:`~maglab.rig.Rig`, one dict per table (only the keys given), plus the
    disturbances list.

    ``rig_file`` says where the rig came from, for :meth:`to_dict`: a bundled rig name, an absolute path to a rig
    file, or "" when the rig was given as an object or inline (then it is written inline). Defaults are applied
    where the scenario is run (:mod:`maglab.sim.setup`), from the rig and docs/simulation.md.
    """

    name: str
    rig: Rig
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
    rig_file: str = ""

    def to_dict(self, relative_to=None):
        """The scenario as plain data (the tables as given, disturbances as a list) that reloads to this scenario.

        Parameters
        ----------
        relative_to : str or path-like, optional
            The folder the data will be written into: a rig file is then named by its path relative to that
            folder (how :func:`load_scenario` resolves it). Default: its absolute path.

        Returns
        -------
        dict
            ``scenario.rig`` is the bundled rig's name or the rig file's path; a rig that has no file (given as an
            object, changed from a bundled one, or inline) is written whole as a ``[rig]`` table.
        """
        out = {"scenario": {"name": self.name, "duration_s": self.duration_s, "seed": self.seed}}
        reference = self.rig_file or _bundled_name_of(self.rig)
        if reference is None:
            out["rig"] = rig_to_dict(self.rig)
        elif reference in bundled_rig_names():
            out["scenario"]["rig"] = reference
        else:
            out["scenario"]["rig"] = reference if relative_to is None else os.path.relpath(reference, relative_to)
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
        return dataclasses.replace(scenario_from_dict(data, source=self.source, rig=self.rig),
                                   rig_file=self.rig_file)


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
        if not isinstance(value, (list, tuple)) or not value:  # a tuple: Scenario.replace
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


def _bundled_name_of(rig):
    """The bundled rig's name if ``rig`` is that bundled rig unchanged, else None."""
    if rig.name in bundled_rig_names() and load_rig(rig.name) == rig:
        return rig.name
    return None


def _resolve_rig(reference, inline, base_dir):
    """(Rig, rig_file) from ``scenario.rig`` (a bundled name or a path, relative to ``base_dir``) or a ``[rig]``
    table."""
    try:
        if inline is not None:
            if not isinstance(inline, dict):
                raise ScenarioError(f"The '[rig]' entry of {OWNER} must be a table (a rig file). "
                                    f"Got {inline!r} instead.")
            return rig_from_dict(inline), ""
        if reference in bundled_rig_names():
            return load_rig(reference), reference
        path = Path(reference)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        path = path.resolve()
        if not path.is_file():
            raise ScenarioError(f"The 'scenario.rig' parameter of {OWNER} must be a bundled rig "
                                f"({', '.join(bundled_rig_names())}) or a rig file. Got {reference!r} instead "
                                f"(no file '{path}').")
        return load_rig(path), str(path)
    except RigError as error:
        where = "[rig]" if inline is not None else "scenario.rig"
        raise ScenarioError(f"The '{where}' parameter of {OWNER}: {error}") from None


def scenario_from_dict(data, source="", base_dir=None, rig=None):
    """Validate a parsed scenario and build the :class:`Scenario` with its rig resolved.

    Parameters
    ----------
    data : dict
        The parsed TOML tables (see docs/simulation.md).
    source : str
        Where the data came from (kept for messages and ``Scenario.source``).
    base_dir : str or path-like, optional
        The folder a relative ``scenario.rig`` path is relative to (the scenario file's folder); default: the
        current directory.
    rig : maglab.rig.Rig, optional
        The rig to simulate; it overrides ``scenario.rig`` and ``[rig]`` (which are then not loaded).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming the bad key or value (a rig file's own error is quoted).
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"A scenario must be a TOML table. Got {type(data).__name__} instead.")
    allowed = set(_SCHEMA) | {"disturbances", "rig"}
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
    if "rig" in head and "rig" in data:
        raise ScenarioError(f"{OWNER} must give its rig either as 'scenario.rig' (a name or path) or as a '[rig]' "
                            f"table, not both.")
    if rig is not None:
        if not isinstance(rig, Rig):
            raise ScenarioError(f"The 'rig' argument of scenario_from_dict must be a maglab Rig. "
                                f"Got {type(rig).__name__} instead.")
        rig_file = ""
    else:
        rig, rig_file = _resolve_rig(head.get("rig", DEFAULT_RIG), data.get("rig"), base_dir)
    return Scenario(name=head["name"], rig=rig, duration_s=head["duration_s"],
                    seed=head.get("seed", 0), description=head.get("description", ""),
                    disturbances=_disturbances(data), source=str(source), rig_file=rig_file, **tables)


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
        raw, source, base_dir = text_path.read_bytes(), str(text_path), text_path.parent
    else:
        if str(name_or_path) not in bundled_scenario_names():
            raise ScenarioError(f"Unknown scenario '{name_or_path}' (bundled: {', '.join(bundled_scenario_names())}); "
                                f"give a .toml path or a bundled name.")
        entry = _bundled_dir() / f"{name_or_path}.toml"
        raw, source, base_dir = entry.read_bytes(), f"bundled:{name_or_path}", None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ScenarioError(f"Scenario '{source}' is not valid TOML: {error}") from None
    return scenario_from_dict(data, source=source, base_dir=base_dir)
