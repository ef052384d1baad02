"""Loading rig files (bundled rigs by name, or a user's TOML file by path) and writing a Rig back as one."""

import tomllib
from dataclasses import asdict
from importlib import resources
from pathlib import Path

from maglab.errors import RigError
from maglab.rig.schema import CURRENT_LAG_KEYS, rig_from_dict
from maglab.rig.uncertainty import LOOP_KEYS

DEFAULT_RIG = "mcgill-2015"
_DATA = resources.files("maglab.rig") / "data"


def bundled_rig_names():
    """Names of the rigs shipped with maglab (sorted)."""
    return sorted(p.name[: -len(".toml")] for p in _DATA.iterdir() if p.name.endswith(".toml"))


def bundled_data_path(filename):
    """Path of a data file shipped with maglab's rigs (e.g. ``mudry_force_field.csv``)."""
    return Path(str(_DATA / filename))


def read_rig_dict(name_or_path):
    """The parsed TOML dict of a bundled rig name or a rig-file path."""
    text_source = str(name_or_path)
    if text_source in bundled_rig_names():
        path = _DATA / f"{text_source}.toml"
    else:
        path = Path(text_source)
        if not path.is_file():
            names = ", ".join(bundled_rig_names())
            raise RigError(f"No rig named '{text_source}': not a bundled rig ({names}) nor a file.")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise RigError(f"The rig file '{text_source}' is not valid TOML: {error}.") from None
    except (OSError, UnicodeDecodeError) as error:
        raise RigError(f"The rig file '{text_source}' cannot be read: {error}.") from None


def merge_fragment(rig_dict, fragment, replace=()):
    """A copy of the parsed rig file ``rig_dict`` with an identification ``fragment`` (its tables) merged in.

    Tables named in ``replace`` are replaced whole and lose their old ``[sources]`` and ``[uncertainty]``
    entries (e.g. a new sensor calibration with another number of zones, a force law fitted anew; the loop's
    uncertainty keys such as ``sensor.gain`` stay); the others are updated key by key. Validate the result with
    :func:`rig_from_dict`.
    """
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in rig_dict.items()}
    stale = {key for key in data.get("uncertainty", {}) if key not in LOOP_KEYS and key.partition(".")[0] in replace}
    if "uncertainty" in data:
        data["uncertainty"] = {k: v for k, v in data["uncertainty"].items() if k not in stale}
    sources = {k: v for k, v in data.get("sources", {}).items()
               if k.partition(".")[0] not in replace and k.partition(".")[2] not in stale}
    for table, values in fragment.items():
        if table == "sources":
            sources.update(values)
        elif table in replace:
            data[table] = dict(values)
        else:
            data.setdefault(table, {}).update(values)
    data["sources"] = sources
    return data


def load_rig(name_or_path=DEFAULT_RIG):
    """Load and validate a rig: a bundled name or a path to a TOML rig file (docs/rigs.md).

    Parameters
    ----------
    name_or_path : str or Path
        A bundled rig name (``"mcgill-2015"``, ``"heig-vd-2008"``) or the path of a TOML file; every value in
        the file is in SI units, named with its unit (``mass_kg``, ``z0_m``, ``resistance_ohm``, ...).

    Returns
    -------
    Rig
        The validated rig (ball, magnet force law, coil, driver, sensor, travel and operating gap ``z0_m`` in m).

    Raises
    ------
    RigError
        A missing file or key, a mistyped or out-of-range value (the message names the key and the value).
    """
    default_name = Path(str(name_or_path)).stem
    return rig_from_dict(read_rig_dict(name_or_path), default_name=default_name)


def driver_table(driver):
    """The driver's own keys as plain data: ``mode``, gain, offset and limits, and for a current driver its
    ``lag`` with that lag's parameters only (a static driver has none)."""
    table = {"mode": driver.mode, **asdict(driver)}
    if driver.mode == "current":
        unused = {key for lag, keys in CURRENT_LAG_KEYS.items() if lag != driver.lag for key in keys}
        table = {key: value for key, value in table.items() if key not in unused}
    return table


def rig_to_dict(rig):
    """A :class:`Rig` as the tables of a rig file: ``rig_from_dict(rig_to_dict(rig)) == rig``, and TOML-ready.

    Values the rig does not have are left out, not written as None (TOML has no null): the coil resistance and
    the inductance keys of a current-driven rig without them, the parameters of the current lags not chosen, the
    ``[sensor]`` and ``[uncertainty]`` tables of a rig without them. ``[sources]`` entries are kept for the keys written.
    """
    tables = {
        "ball": {"mass_kg": rig.mass_kg, "gravity_m_per_s2": rig.gravity_m_per_s2},
        "magnet": {"law": rig.magnet.name, **{k: v for k, v in asdict(rig.magnet).items() if v is not None}},
        "driver": driver_table(rig.driver),
        "travel": {"z_max_m": rig.z_max_m},
        "operating_point": {"z0_m": rig.z0_m},
        "sampling": {"period_s": rig.sample_period_s},
    }
    if rig.coil_resistance_ohm is not None:
        tables["coil"] = {"resistance_ohm": rig.coil_resistance_ohm}
    if rig.sensor is not None:
        tables["sensor"] = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(rig.sensor).items()}
    if rig.uncertainty:
        tables["uncertainty"] = {key: dict(spec) for key, spec in rig.uncertainty.items()}
    sources = {key: text for key, text in rig.sources.items()
               if key.partition(".")[2] in tables.get(key.partition(".")[0], {})}
    return {"name": rig.name, "description": rig.description, **tables, **({"sources": sources} if sources else {})}
