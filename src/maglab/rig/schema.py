"""Rig-file schema and validation: a parsed TOML dict becomes a :class:`Rig`, or a RigError names the bad field."""


from maglab.errors import RigError
from maglab.rig.magnet import FORCE_LAWS, mudry_to_thesis
from maglab.rig.model import CurrentDriver, Rig, VoltageDriver
from maglab.rig.sensor import SensorCalibration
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
    "constant_inductance": {"L_H": "positive", "k_N_m2_per_A2": "positive", "z_offset_m": "positive"},
    "exponential": {"p1_N_m_per_A2": "positive", "p2_m": "positive", "L_face_H": "positive",
                    "L_decay_m": "positive"},
    "fitted": {"L_H": "positive", "b0_A2_per_N": "positive", "b1_A2_per_N_m": "real",
               "b2_A2_per_N_m2": "real", "b3_A2_per_N_m3": "real"},
}
DRIVER_KEYS = {
    "voltage": {"gain_V_per_V": "positive", "offset_V": "real", "output_min_V": "real", "output_max_V": "real"},
    "current": {"gain_A_per_V": "positive", "offset_A": "real", "output_min_A": "real", "output_max_A": "real",
                "bandwidth_Hz": "positive"},
}
SENSOR_KEYS = {"kind", "breakpoints_m", "slopes_V_per_m", "intercepts_V", "bandwidth_Hz"}
TOP_LEVEL = {"name", "description", "ball", "magnet", "coil", "driver", "travel", "operating_point", "sampling",
             "sensor", "sources"}


def _value(table, key, constraint, where):
    if key not in table:
        raise RigError(f"The '{where}.{key}' parameter of {OWNER} is missing.")
    value = table[key]
    name = f"{where}.{key}"
    if constraint == "positive":
        return check_positive(value, name, OWNER, RigError)
    if constraint == "nonnegative":
        return check_real(value, name, OWNER, RigError, minimum=0.0)
    return check_real(value, name, OWNER, RigError)


def _table(data, name):
    table = data.get(name)
    if not isinstance(table, dict):
        raise RigError(f"The '[{name}]' table of {OWNER} is missing or not a table. Got {table!r} instead.")
    return table


def _reject_unknown(table, allowed, where):
    for key in table:
        if key not in allowed:
            listed = ", ".join(sorted(allowed))
            raise RigError(f"Unknown key '{where}.{key}' in {OWNER} (allowed: {listed}).")


def _simple_table(data, name):
    table = _table(data, name)
    keys = TABLE_KEYS[name]
    _reject_unknown(table, keys, name)
    return {key: _value(table, key, constraint, name) for key, constraint in keys.items()}


def _magnet(data):
    table = _table(data, "magnet")
    law = check_choice(table.get("law", "reluctance"), "magnet.law", OWNER, sorted(FORCE_LAWS), RigError)
    keys = MAGNET_KEYS[law]
    _reject_unknown(table, set(keys) | {"law"}, "magnet")
    if law == "reluctance":
        has_thesis = "k1_H_m" in table or "k2_m" in table
        has_mudry = "gamma" in table or "a_m" in table
        if has_thesis and has_mudry:
            raise RigError("The '[magnet]' table of Rig must give either k1_H_m and k2_m, or gamma and a_m, "
                           "not both.")
        L0 = _value(table, "L0_H", "positive", "magnet")
        if has_mudry:
            _, k1, k2 = mudry_to_thesis(L0, _value(table, "gamma", "positive", "magnet"),
                                        _value(table, "a_m", "positive", "magnet"))
        else:
            k1 = _value(table, "k1_H_m", "positive", "magnet")
            k2 = _value(table, "k2_m", "positive", "magnet")
        return FORCE_LAWS[law](L0, k1, k2)
    values = {key: _value(table, key, constraint, "magnet") for key, constraint in keys.items()}
    return FORCE_LAWS[law](**values)


def _driver(data):
    table = _table(data, "driver")
    mode = check_choice(table.get("mode", "voltage"), "driver.mode", OWNER, sorted(DRIVER_KEYS), RigError)
    keys = DRIVER_KEYS[mode]
    _reject_unknown(table, set(keys) | {"mode"}, "driver")
    values = {key: _value(table, key, constraint, "driver") for key, constraint in keys.items()}
    low, high = list(values)[2:4]
    if values[low] >= values[high]:
        raise RigError(f"The 'driver.{high}' parameter of {OWNER} must be greater than driver.{low} "
                       f"({values[low]!r}). Got {values[high]!r} instead.")
    return (VoltageDriver if mode == "voltage" else CurrentDriver)(**values)


def _real_list(table, key, length=None):
    values = table.get(key)
    name = f"sensor.{key}"
    if not isinstance(values, list) or (length is not None and len(values) != length):
        need = f"a list of {length} numbers" if length is not None else "a list of numbers"
        raise RigError(f"The '{name}' parameter of {OWNER} must be {need}. Got {values!r} instead.")
    return tuple(check_real(v, f"{name}[{k}]", OWNER, RigError) for k, v in enumerate(values))


def _sensor(data):
    if "sensor" not in data:
        return None
    table = _table(data, "sensor")
    _reject_unknown(table, SENSOR_KEYS, "sensor")
    kind = check_choice(table.get("kind"), "sensor.kind", OWNER, ["capacitive", "laser"], RigError)
    slopes = _real_list(table, "slopes_V_per_m")
    breakpoints = _real_list(table, "breakpoints_m", len(slopes) - 1)
    intercepts = _real_list(table, "intercepts_V", len(slopes))
    if any(b2 <= b1 for b1, b2 in zip(breakpoints, breakpoints[1:])):
        raise RigError(f"The 'sensor.breakpoints_m' parameter of {OWNER} must be increasing. "
                       f"Got {list(breakpoints)!r} instead.")
    if not (all(s > 0 for s in slopes) or all(s < 0 for s in slopes)):
        raise RigError(f"The 'sensor.slopes_V_per_m' parameter of {OWNER} must all have one sign "
                       f"(a monotonic curve). Got {list(slopes)!r} instead.")
    bandwidth = _value(table, "bandwidth_Hz", "positive", "sensor")
    return SensorCalibration(kind, breakpoints, slopes, intercepts, bandwidth)


def _sources(data):
    sources = data.get("sources", {})
    if not isinstance(sources, dict) or not all(isinstance(v, str) for v in sources.values()):
        raise RigError(f"The '[sources]' table of {OWNER} must map 'table.key' to text. Got {sources!r} instead.")
    for key in sources:
        table, _, name = key.partition(".")
        known = data.get(table)
        if not isinstance(known, dict) or name not in known:
            raise RigError(f"The '[sources]' entry '{key}' of {OWNER} names no value of the rig file.")
    return dict(sources)


def rig_from_dict(data, default_name="rig"):
    """Validate a parsed rig file (dict) and build the :class:`Rig`; raise RigError naming the first bad field."""
    if not isinstance(data, dict):
        raise RigError(f"A rig file must be a TOML table. Got {type(data).__name__} instead.")
    _reject_unknown(data, TOP_LEVEL, "rig")
    ball = _simple_table(data, "ball")
    coil = _simple_table(data, "coil")
    travel = _simple_table(data, "travel")
    operating_point = _simple_table(data, "operating_point")
    sampling = _simple_table(data, "sampling")
    z0, z_max = operating_point["z0_m"], travel["z_max_m"]
    if not 0.0 < z0 < z_max:
        raise RigError(f"The 'operating_point.z0_m' parameter of {OWNER} must lie in (0, travel.z_max_m = "
                       f"{z_max!r}). Got {z0!r} instead.")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise RigError(f"The 'name' parameter of {OWNER} must be a non-empty string. Got {name!r} instead.")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise RigError(f"The 'description' parameter of {OWNER} must be a string. Got {description!r} instead.")
    rig = Rig(name=name, description=description, mass_kg=ball["mass_kg"],
              gravity_m_per_s2=ball["gravity_m_per_s2"], magnet=_magnet(data),
              coil_resistance_ohm=coil["resistance_ohm"], driver=_driver(data), z_max_m=z_max, z0_m=z0,
              sample_period_s=sampling["period_s"], sensor=_sensor(data), sources=_sources(data))
    return rig
