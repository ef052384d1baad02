"""Rig-file schema and validation: a parsed TOML dict becomes a :class:`Rig`, or one RigError lists every problem
of the file (each naming its field), separated by '; '."""

import dataclasses

from maglab.errors import RigError
from maglab.rig.magnet import FORCE_LAWS, mudry_to_thesis
from maglab.rig.model import CURRENT_LAGS, CurrentDriver, Rig, VoltageDriver
from maglab.rig.sensor import SensorCalibration
from maglab.rig.uncertainty import check_rig_uncertainty
from maglab.validate import check_choice, check_positive, check_real

OWNER = "Rig"

# Constraints per key: "positive", "real", "nonnegative"; lists are handled in _sensor.
TABLE_KEYS = {
    "ball": {"mass_kg": "positive", "gravity_m_per_s2": "positive"},
    "coil": {"resistance_ohm": "positive"},
    "travel": {"z_max_m": "positive"},
    "operating_point": {"z0_m": "positive"},
    "sampling": {"period_s": "positive"},
}
MAGNET_KEYS = {
    "reluctance": {"L0_H": "positive", "k1_H_m": "positive", "k2_m": "positive", "gamma": "positive",
                   "a_m": "positive"},
    "constant_inductance": {"L_H": "positive", "k_N_m2_per_A2": "positive", "z_offset_m": "nonnegative"},
    "exponential": {"p1_N_m_per_A2": "positive", "p2_m": "positive", "L_face_H": "positive",
                    "L_decay_m": "positive"},
    "fitted": {"L_H": "positive", "b0_A2_per_N": "positive", "b1_A2_per_N_m": "real",
               "b2_A2_per_N_m2": "real", "b3_A2_per_N_m3": "real"},
}
# The coil-inductance keys of each law: required with a voltage driver, optional with a current driver.
INDUCTANCE_KEYS = {"reluctance": ("L0_H",), "constant_inductance": ("L_H",), "exponential": ("L_face_H", "L_decay_m"),
                   "fitted": ("L_H",)}
DRIVER_KEYS = {
    "voltage": {"gain_V_per_V": "positive", "offset_V": "real", "output_min_V": "real", "output_max_V": "real"},
    "current": {"gain_A_per_V": "positive", "offset_A": "real", "output_min_A": "real", "output_max_A": "real"},
}
CURRENT_LAG_KEYS = {"static": {}, "first_order": {"bandwidth_Hz": "positive"},
                    "gap_exponential": {"tau_p1_s_m": "positive", "tau_p2_m": "positive"}}
SENSOR_KEYS = {"kind", "breakpoints_m", "slopes_V_per_m", "intercepts_V", "bandwidth_Hz"}
TOP_LEVEL = {"name", "description", "ball", "magnet", "coil", "driver", "travel", "operating_point", "sampling",
             "sensor", "uncertainty", "sources"}


class _Problems:
    """The problems found in one rig file, in the order found."""

    def __init__(self):
        self.messages = []

    def add(self, message):
        self.messages.append(message)
        return None

    def check(self, function, *args, **kwargs):
        """``function(*args, **kwargs)``, or None after recording the RigError it raises."""
        try:
            return function(*args, **kwargs)
        except RigError as error:
            return self.add(str(error))

    def raise_if_any(self):
        if len(self.messages) == 1:
            raise RigError(self.messages[0])
        if self.messages:
            raise RigError(f"{len(self.messages)} problems in the rig file: " + "; ".join(self.messages))


def _value(table, key, constraint, where, problems):
    """The checked value of ``where.key``, or None (a missing or bad value is recorded in ``problems``)."""
    if key not in table:
        return problems.add(f"The '{where}.{key}' parameter of {OWNER} is missing.")
    name = f"{where}.{key}"
    if constraint == "positive":
        return problems.check(check_positive, table[key], name, OWNER, RigError)
    if constraint == "nonnegative":
        return problems.check(check_real, table[key], name, OWNER, RigError, minimum=0.0)
    return problems.check(check_real, table[key], name, OWNER, RigError)


def _optional(table, key, constraint, where, problems):
    return _value(table, key, constraint, where, problems) if key in table else None


def _table(data, name, problems):
    table = data.get(name)
    if not isinstance(table, dict):
        return problems.add(f"The '[{name}]' table of {OWNER} is missing or not a table. Got {table!r} instead.")
    return table


def _reject_unknown(table, allowed, where, problems):
    for key in table:
        if key not in allowed:
            listed = ", ".join(sorted(allowed))
            problems.add(f"Unknown key '{where}.{key}' in {OWNER} (allowed: {listed}).")


def _simple_table(data, name, problems):
    """The table's checked values (None for bad ones), or None when the table itself is missing."""
    table = _table(data, name, problems)
    if table is None:
        return None
    keys = TABLE_KEYS[name]
    _reject_unknown(table, keys, name, problems)
    return {key: _value(table, key, constraint, name, problems) for key, constraint in keys.items()}


def _magnet(data, current_mode, problems):
    table = _table(data, "magnet", problems)
    if table is None:
        return None
    law = problems.check(check_choice, table.get("law", "reluctance"), "magnet.law", OWNER, sorted(FORCE_LAWS),
                         RigError)
    if law is None:
        return None
    keys = MAGNET_KEYS[law]
    _reject_unknown(table, set(keys) | {"law"}, "magnet", problems)
    optional = INDUCTANCE_KEYS[law] if current_mode else ()
    if law == "reluctance":
        return _reluctance(table, optional, problems)
    values = {key: (_optional if key in optional else _value)(table, key, constraint, "magnet", problems)
              for key, constraint in keys.items()}
    if any(values[key] is None for key in keys if key not in optional):
        return None
    return FORCE_LAWS[law](**values)


def _reluctance(table, optional, problems):
    has_thesis = "k1_H_m" in table or "k2_m" in table
    has_mudry = "gamma" in table or "a_m" in table
    if has_thesis and has_mudry:
        return problems.add("The '[magnet]' table of Rig must give either k1_H_m and k2_m, or gamma and a_m, "
                            "not both.")
    if has_mudry:  # Mudry's parameterization needs L0 to give k1
        L0, gamma, a = (_value(table, key, "positive", "magnet", problems) for key in ("L0_H", "gamma", "a_m"))
        return None if None in (L0, gamma, a) else FORCE_LAWS["reluctance"](*mudry_to_thesis(L0, gamma, a))
    L0 = (_optional if "L0_H" in optional else _value)(table, "L0_H", "positive", "magnet", problems)
    k1, k2 = (_value(table, key, "positive", "magnet", problems) for key in ("k1_H_m", "k2_m"))
    if k1 is None or k2 is None or (L0 is None and "L0_H" not in optional):
        return None
    return FORCE_LAWS["reluctance"](L0, k1, k2)


def _current_lag(table, problems):
    """(lag, its checked parameters): ``lag`` given, or inferred from the keys present (none: static)."""
    present = [lag for lag, keys in CURRENT_LAG_KEYS.items() if any(key in table for key in keys)]
    if "lag" in table:
        lag = problems.check(check_choice, table["lag"], "driver.lag", OWNER, list(CURRENT_LAGS), RigError)
        if lag is None:
            return None, {}
    elif len(present) > 1:
        return problems.add(f"The '[driver]' table of {OWNER} must give bandwidth_Hz (a first-order current loop) "
                            f"or tau_p1_s_m and tau_p2_m (a gap-dependent one), not both."), {}
    else:
        lag = present[0] if present else "static"
    for other in present:
        if other != lag:
            keys = ", ".join(f"driver.{key}" for key in CURRENT_LAG_KEYS[other])
            problems.add(f"The '{keys}' parameter of {OWNER} does not apply to driver.lag = '{lag}'.")
    values = {key: _value(table, key, constraint, "driver", problems)
              for key, constraint in CURRENT_LAG_KEYS[lag].items()}
    return lag, values


def _driver(data, problems):
    """(driver or None, mode or None)."""
    table = _table(data, "driver", problems)
    if table is None:
        return None, None
    mode = problems.check(check_choice, table.get("mode", "voltage"), "driver.mode", OWNER, sorted(DRIVER_KEYS),
                          RigError)
    if mode is None:
        return None, None
    keys = DRIVER_KEYS[mode]
    allowed = set(keys) | {"mode"}
    if mode == "current":
        allowed |= {"lag"} | {key for lag_keys in CURRENT_LAG_KEYS.values() for key in lag_keys}
    _reject_unknown(table, allowed, "driver", problems)
    values = {key: _value(table, key, constraint, "driver", problems) for key, constraint in keys.items()}
    lag, lag_values = _current_lag(table, problems) if mode == "current" else (None, {})
    low, high = list(values)[2:4]
    if values[low] is not None and values[high] is not None and values[low] >= values[high]:
        problems.add(f"The 'driver.{high}' parameter of {OWNER} must be greater than driver.{low} "
                     f"({values[low]!r}). Got {values[high]!r} instead.")
        return None, mode
    if None in values.values() or None in lag_values.values() or (mode == "current" and lag is None):
        return None, mode
    if mode == "voltage":
        return VoltageDriver(**values), mode
    return CurrentDriver(**values, lag=lag, **lag_values), mode


def _real_list(table, key, problems, length=None):
    values = table.get(key)
    name = f"sensor.{key}"
    if not isinstance(values, list) or (length is not None and len(values) != length):
        need = f"a list of {length} numbers" if length is not None else "a list of numbers"
        return problems.add(f"The '{name}' parameter of {OWNER} must be {need}. Got {values!r} instead.")
    checked = tuple(problems.check(check_real, v, f"{name}[{k}]", OWNER, RigError) for k, v in enumerate(values))
    return None if None in checked else checked


def _sensor(data, problems):
    if "sensor" not in data:
        return None
    table = _table(data, "sensor", problems)
    if table is None:
        return None
    _reject_unknown(table, SENSOR_KEYS, "sensor", problems)
    kind = problems.check(check_choice, table.get("kind"), "sensor.kind", OWNER, ["capacitive", "laser"], RigError)
    slopes = _real_list(table, "slopes_V_per_m", problems)
    n_zones = None if slopes is None else len(slopes)
    breakpoints = _real_list(table, "breakpoints_m", problems, None if n_zones is None else n_zones - 1)
    intercepts = _real_list(table, "intercepts_V", problems, n_zones)
    if breakpoints is not None and any(b2 <= b1 for b1, b2 in zip(breakpoints, breakpoints[1:])):
        breakpoints = problems.add(f"The 'sensor.breakpoints_m' parameter of {OWNER} must be increasing. "
                                   f"Got {list(breakpoints)!r} instead.")
    if slopes is not None and not (all(s > 0 for s in slopes) or all(s < 0 for s in slopes)):
        slopes = problems.add(f"The 'sensor.slopes_V_per_m' parameter of {OWNER} must all have one sign "
                              f"(a monotonic curve). Got {list(slopes)!r} instead.")
    bandwidth = _value(table, "bandwidth_Hz", "positive", "sensor", problems)
    if None in (kind, slopes, breakpoints, intercepts, bandwidth):
        return None
    return SensorCalibration(kind, breakpoints, slopes, intercepts, bandwidth)


def _sources(data, problems):
    sources = data.get("sources", {})
    if not isinstance(sources, dict) or not all(isinstance(v, str) for v in sources.values()):
        return problems.add(f"The '[sources]' table of {OWNER} must map 'table.key' to text. "
                            f"Got {sources!r} instead.")
    for key in sources:
        table, _, name = key.partition(".")
        known = data.get(table)
        if not isinstance(known, dict) or name not in known:
            problems.add(f"The '[sources]' entry '{key}' of {OWNER} names no value of the rig file.")
    return dict(sources)


def _text(data, key, default, problems, non_empty=False):
    value = data.get(key, default)
    if not isinstance(value, str) or (non_empty and not value):
        need = "a non-empty string" if non_empty else "a string"
        return problems.add(f"The '{key}' parameter of {OWNER} must be {need}. Got {value!r} instead.")
    return value


def rig_from_dict(data, default_name="rig"):
    """Validate a parsed rig file (dict) and build the :class:`Rig`.

    Raises
    ------
    RigError
        Naming every bad field of the file (one message, the problems separated by '; ').
    """
    if not isinstance(data, dict):
        raise RigError(f"A rig file must be a TOML table. Got {type(data).__name__} instead.")
    problems = _Problems()
    _reject_unknown(data, TOP_LEVEL, "rig", problems)
    name = _text(data, "name", default_name, problems, non_empty=True)
    description = _text(data, "description", "", problems)
    ball = _simple_table(data, "ball", problems)
    driver, mode = _driver(data, problems)
    current_mode = mode == "current"
    coil = _simple_table(data, "coil", problems) if "coil" in data or not current_mode else {"resistance_ohm": None}
    magnet = _magnet(data, current_mode, problems)
    travel = _simple_table(data, "travel", problems)
    operating_point = _simple_table(data, "operating_point", problems)
    sampling = _simple_table(data, "sampling", problems)
    z0 = None if operating_point is None else operating_point["z0_m"]
    z_max = None if travel is None else travel["z_max_m"]
    if z0 is not None and z_max is not None and not 0.0 < z0 < z_max:
        problems.add(f"The 'operating_point.z0_m' parameter of {OWNER} must lie in (0, travel.z_max_m = "
                     f"{z_max!r}). Got {z0!r} instead.")
    sensor = _sensor(data, problems)
    sources = _sources(data, problems)
    problems.raise_if_any()
    rig = Rig(name=name, description=description, mass_kg=ball["mass_kg"],
              gravity_m_per_s2=ball["gravity_m_per_s2"], magnet=magnet,
              coil_resistance_ohm=coil["resistance_ohm"], driver=driver, z_max_m=z_max, z0_m=z0,
              sample_period_s=sampling["period_s"], sensor=sensor, sources=sources)
    if "uncertainty" not in data:
        return rig
    uncertainty = check_rig_uncertainty(data["uncertainty"], rig, rig_constraints(rig), OWNER, RigError)
    return dataclasses.replace(rig, uncertainty=uncertainty)


def rig_constraints(rig):
    """The schema's ranges ("positive", "nonnegative", "real") of the values of ``rig``'s ball, coil, driver and
    magnet tables ({table: {key: range}})."""
    return {"ball": TABLE_KEYS["ball"], "coil": TABLE_KEYS["coil"], "driver": DRIVER_KEYS[rig.driver.mode],
            "magnet": MAGNET_KEYS[rig.magnet.name]}
