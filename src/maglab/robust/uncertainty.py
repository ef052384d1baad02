"""The rig's uncertainty for a prepared run: the distributions of the rig file's ``[uncertainty]`` table (or of a
separate file's, which wins), centred on the run's nominal values, sampled into per-run overrides of the batched
twin (docs/robust.md).

The table's format and its checks are :mod:`maglab.rig.uncertainty`'s (keys, ``normal_sigma``/``uniform``/
``percent``, the physical range of each parameter): a distribution that leaves the range (a mass must stay > 0)
is rejected with one message, nothing is clipped silently. Here the loop's keys get the scenario's nominal values
(its sensor noise, its delay), and keys of the other sensor unit (``sensor.offset_m`` for a run whose sensor reads
in V) do not apply to the run: they are listed in :attr:`Uncertainty.not_applied`.
"""

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maglab.errors import MaglabError
from maglab.plant.physics import N_PLANT, plant_parameters
from maglab.rig.schema import rig_constraints
from maglab.rig.uncertainty import (
    LOOP_KEYS,
    LOOP_NOMINALS,
    RIG_ATTRIBUTES,
    distribution,
    key_constraint,
    rig_value,
)
from maglab.sim.batch import RunOverrides, scenario_noise_rms

OWNER = "Uncertainty"
SENSOR_UNIT_KEYS = {"sensor.offset": ("sensor.offset_V", "sensor.offset_m"),
                    "sensor.noise_rms": ("sensor.noise_rms_V", "sensor.noise_rms_m")}


class UncertaintyError(MaglabError):
    """An uncertainty table (a parameter key or its distribution) is invalid, or a rig has none."""


@dataclass(frozen=True)
class Uncertainty:
    """The validated distributions of one rig in one scenario, in the table's order; ``source`` says where the
    table came from; ``not_applied``: keys of the table in the other sensor unit than the run's."""

    distributions: tuple
    source: str = ""
    not_applied: tuple = ()

    @property
    def keys(self):
        return tuple(d.key for d in self.distributions)

    def to_dict(self):
        return {d.key: d.to_dict() for d in self.distributions}


def with_values(rig, values):
    """A copy of ``rig`` with rig keys set ({"ball.mass_kg": 0.011, "magnet.k1_H_m": 4.4e-4, ...}); loop keys
    (sensor.*, loop.*) are ignored."""
    changes, driver, magnet = {}, {}, {}
    for key, value in values.items():
        section, _, name = key.partition(".")
        if key in RIG_ATTRIBUTES:
            changes[RIG_ATTRIBUTES[key]] = float(value)
        elif section == "driver":
            driver[name] = float(value)
        elif section == "magnet":
            magnet[name] = float(value)
    if driver:
        changes["driver"] = dataclasses.replace(rig.driver, **driver)
    if magnet:
        changes["magnet"] = dataclasses.replace(rig.magnet, **magnet)
    return dataclasses.replace(rig, **changes)


def _nominal(key, setup):
    if key in LOOP_NOMINALS:
        return LOOP_NOMINALS[key]
    if key in SENSOR_UNIT_KEYS["sensor.noise_rms"]:
        return scenario_noise_rms(setup)
    if key == "loop.delay_samples":
        return float(setup.delay_samples)
    return float(rig_value(setup.rig, key))


def _applies(key, setup):
    """False for a sensor offset or noise key in the other unit than the run's sensor."""
    return not any(key in keys and not key.endswith("_" + setup.sensor_unit) for keys in SENSOR_UNIT_KEYS.values())


def uncertainty_from_table(table, setup, source="table"):
    """Validate an ``[uncertainty]`` table (key -> {distribution}) for the prepared run ``setup`` (its rig and
    its sensor/delay nominal values).

    Parameters
    ----------
    table : dict
        Parameter key -> one-entry table (``normal_sigma``, ``uniform`` or ``percent``).
    setup : maglab.sim.setup.TwinSetup
        The nominal run the distributions are centred on.
    source : str
        Where the table comes from (shown in the record).

    Returns
    -------
    Uncertainty

    Raises
    ------
    UncertaintyError
        An unknown key, a malformed distribution, or one that leaves the parameter's physical range.
    """
    if not isinstance(table, dict):
        raise UncertaintyError(f"The '[uncertainty]' entry of {OWNER} must be a table. Got {table!r} instead.")
    constraints = rig_constraints(setup.rig)
    out, skipped = [], []
    for key, spec in table.items():
        constraint = key_constraint(key, setup.rig, constraints, OWNER, UncertaintyError)
        if key not in LOOP_KEYS and key != "ball.mass_kg":
            _plant_slot(setup.rig, key)
        if not _applies(key, setup):
            skipped.append(key)
            continue
        out.append(distribution(key, spec, _nominal(key, setup), constraint, OWNER, UncertaintyError))
    return Uncertainty(tuple(out), source=source, not_applied=tuple(skipped))


def run_uncertainty(setup, table=None, source=None):
    """The uncertainty of a prepared run: ``table`` (e.g. from ``--uncertainty FILE``, named ``source``) when
    given, else the rig file's own ``[uncertainty]`` table.

    Raises
    ------
    UncertaintyError
        The rig has no table and none is given, or the table is invalid for the run.
    """
    if table is not None:
        return uncertainty_from_table(table, setup, source or "file")
    if not setup.rig.uncertainty:
        raise UncertaintyError(f"Rig '{setup.rig.name}' has no [uncertainty] table: add one to its rig file "
                               f"(docs/robust.md) or give one with --uncertainty FILE.")
    return uncertainty_from_table(setup.rig.uncertainty, setup, f"rig file of '{setup.rig.name}'")


def read_uncertainty_table(path):
    """The ``[uncertainty]`` table of a TOML file (an error naming the file if it has none or cannot be read)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise UncertaintyError(f"The uncertainty file '{path}' cannot be read: {error}") from None
    if "uncertainty" not in data:
        raise UncertaintyError(f"The uncertainty file '{path}' has no [uncertainty] table.")
    return data["uncertainty"]


def sample_values(uncertainty, samples, seed):
    """{key: (samples,) values} drawn with ``numpy.random.default_rng(seed)``, one uniform column per key in the
    table's order (so a seed gives the same rigs wherever the runs are computed)."""
    rng = np.random.default_rng(seed)
    values = {}
    for d in uncertainty.distributions:
        values[d.key] = d.sample(rng.random(samples))
        if d.key == "loop.delay_samples":
            values[d.key] = np.rint(values[d.key])
    return values


def overrides_for(setup, values, samples):
    """The batched twin's :class:`~maglab.sim.batch.RunOverrides` of sampled ``values`` ({key: array}); keys
    not sampled keep the setup's nominal value.

    A rig-file key sets the plant-vector slot it maps to: the one slot of
    :func:`maglab.plant.physics.plant_parameters` that changes, and equals the new value, when only that key
    changes (a key the compiled physics does not use as is is refused)."""
    params = np.tile(setup.params, (samples, 1))
    mass = np.full(samples, setup.rig.mass_kg)
    for key, column in values.items():
        if key == "ball.mass_kg":
            mass = np.asarray(column, float)
        elif key not in LOOP_KEYS:
            params[:, _plant_slot(setup.rig, key)] = column
    nominal_noise = scenario_noise_rms(setup)
    return RunOverrides(
        params=params, mass_kg=mass,
        sensor_gain=np.asarray(values.get("sensor.gain", np.ones(samples)), float),
        sensor_offset=np.asarray(_unit_value(values, "sensor.offset", np.zeros(samples)), float),
        noise_rms=np.asarray(_unit_value(values, "sensor.noise_rms", np.full(samples, nominal_noise)), float),
        delay_samples=np.asarray(values.get("loop.delay_samples", np.full(samples, setup.delay_samples)),
                                 float).astype(np.int64))


def _unit_value(values, name, default):
    """The sampled column of the sensor key ``name`` (in whichever unit was sampled), or ``default``."""
    for key in SENSOR_UNIT_KEYS[name]:
        if key in values:
            return values[key]
    return default


def _plant_slot(rig, key):
    nominal = rig_value(rig, key)
    probe = nominal * 1.5 + 1.0
    changed = np.flatnonzero(plant_parameters(with_values(rig, {key: probe})) != plant_parameters(rig))
    if changed.size != 1 or changed[0] >= N_PLANT or \
            not math.isclose(plant_parameters(with_values(rig, {key: probe}))[changed[0]], probe):
        raise UncertaintyError(f"The '{key}' parameter of {OWNER} is not one the batched twin can vary as is.")
    return int(changed[0])
