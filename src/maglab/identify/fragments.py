"""Rig TOML fragments from identification results: the tables and keys of a rig file, plus [sources] entries.

A fragment holds only what the measurement gives; merge its tables into a rig file (a [magnet] fragment replaces
the whole [magnet] table, since a rig gives either k1_H_m + k2_m or gamma + a_m).
"""

import tomli_w

from maglab.errors import DataError
from maglab.identify.coil_step import CoilStepResult
from maglab.identify.driver import DriverResult
from maglab.identify.equilibrium import EquilibriumResult
from maglab.identify.force_field import ForceFieldResult
from maglab.identify.sensor import SensorResult
from maglab.validate import check_choice


def _with_sources(tables, method, file, detail=""):
    note = f"identified by maglab identify {method} from {file}" + (f" ({detail})" if detail else "")
    sources = {f"{table}.{key}": note for table, values in tables.items() for key in values}
    return {**tables, "sources": sources}


def _force_field(result, estimator="parabolas"):
    estimator = check_choice(estimator, "fragment_from", "maglab identify force-field", ["parabolas", "direct"],
                             DataError)
    if estimator == "direct":
        direct = result.direct
        if not direct.physical:
            raise DataError(f"{result.file}: the direct fit gives k1 = {direct.k1_H_m:.4g} H m, k2 = a = "
                            f"{direct.k2_m:.4g} m; a reluctance law needs both > 0 (use --fragment-from parabolas).")
        k1, k2, detail = direct.k1_H_m, direct.k2_m, "direct least-squares fit of the reluctance law"
    else:
        if not result.physical:
            raise DataError(f"{result.file}: Mudry's method gives kz = {result.kz_N_per_m:.4g} N/m, a = "
                            f"{result.a_m:.4g} m at z0 = {result.operating_point.z0_m:g} m; a reluctance law needs "
                            "both > 0 (choose another --z0).")
        law = result.parabola_law
        k1, k2, detail = law.k1_H_m, law.k2_m, "Mudry's parabola method, k1 = a Delta L_max, k2 = a"
    magnet = {"law": "reluctance", "k1_H_m": k1, "k2_m": k2}
    tables = {"magnet": magnet}
    if result.L0_H is not None:
        magnet["L0_H"] = result.L0_H
        tables["coil"] = {"resistance_ohm": result.resistance_ohm}
    fragment = _with_sources(tables, "force-field", result.file, detail)
    if result.L0_H is not None:
        fragment["sources"]["magnet.L0_H"] = (f"L0 = tau R with tau = {result.tau_s:g} s, "
                                              f"R = {result.resistance_ohm:g} ohm")
        fragment["sources"]["coil.resistance_ohm"] = "given to maglab identify force-field (--resistance)"
    del fragment["sources"]["magnet.law"]
    return fragment


def _equilibrium(result):
    fragment = _with_sources({"magnet": {"law": "reluctance", "k1_H_m": result.k1_H_m, "k2_m": result.k2_m}},
                             "equilibrium", result.file, "k1 = 2/alpha1^2, k2 = alpha0/alpha1")
    del fragment["sources"]["magnet.law"]
    return fragment


def _coil_step(result):
    return _with_sources({"magnet": {"L0_H": result.L0_H}, "coil": {"resistance_ohm": result.resistance_ohm}},
                         "coil-step", result.file, f"{result.step_voltage_V:g} V step, L0 = tau R")


def _driver(result, mode=None):
    available = {"coil_voltage_V": "voltage", "coil_current_A": "current"}
    modes = [available[c] for c in result.fits]
    mode = modes[0] if mode is None else check_choice(mode, "mode", "maglab identify driver", modes, DataError)
    column = next(c for c, m in available.items() if m == mode)
    fit = result.fits[column]
    gain, offset = list(fit)[:2]
    fragment = _with_sources({"driver": {"mode": mode, gain: fit[gain], offset: fit[offset]}}, "driver", result.file)
    del fragment["sources"]["driver.mode"]
    return fragment


def _sensor(result):
    cal = result.calibration
    sensor = {"kind": cal.kind, "breakpoints_m": list(cal.breakpoints_m), "slopes_V_per_m": list(cal.slopes_V_per_m),
              "intercepts_V": list(cal.intercepts_V)}
    if cal.bandwidth_Hz == cal.bandwidth_Hz:  # not NaN: given by the user
        sensor["bandwidth_Hz"] = cal.bandwidth_Hz
    fragment = _with_sources({"sensor": sensor}, "sensor", result.file,
                             f"{len(cal.slopes_V_per_m)} zones, breakpoints located automatically")
    del fragment["sources"]["sensor.kind"]
    if "bandwidth_Hz" in sensor:
        fragment["sources"]["sensor.bandwidth_Hz"] = "given to maglab identify sensor (--bandwidth-hz)"
    return fragment


_FRAGMENTS = {ForceFieldResult: _force_field, EquilibriumResult: _equilibrium, CoilStepResult: _coil_step,
              DriverResult: _driver, SensorResult: _sensor}


def rig_fragment(result, **options):
    """The rig-file tables (dict) an identification result gives; ``options``: ``estimator`` (force-field,
    "parabolas" or "direct"), ``mode`` (driver, "voltage" or "current")."""
    return _FRAGMENTS[type(result)](result, **options)


def fragment_toml(fragment, method):
    """TOML text of a fragment, headed by a comment saying where it comes from."""
    header = (f"# Rig fragment written by `maglab identify {method}`. Merge these tables into a rig file;\n"
              "# [sources] says where each value comes from.\n")
    return header + tomli_w.dumps(fragment)
