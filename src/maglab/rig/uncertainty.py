"""The ``[uncertainty]`` table of a rig file: one distribution per parameter key, checked against the parameter's
physical range (docs/robust.md). Sampling the distributions is :mod:`maglab.robust.uncertainty`'s job.

An entry maps a key to exactly one of ``normal_sigma = s`` (normal around the nominal, truncated at +-3 sigma),
``uniform = [low, high]`` (absolute values), ``percent = p`` (uniform within nominal * (1 +- p/100)) or
``percent = [p_low, p_high]`` (uniform within nominal * (1 + p_low/100) .. nominal * (1 + p_high/100), e.g.
``[0, 30]`` for a coil that only heats). Keys: the rig's own values the compiled physics uses as is
(``ball.mass_kg``, ``coil.resistance_ohm``, ``driver.gain_*``/``driver.offset_*``, the force law's fields) and the
loop's :data:`LOOP_KEYS`.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from maglab.validate import check_real

TRUNCATION_SIGMAS = 3.0
KINDS = ("normal_sigma", "uniform", "percent")
# Loop parameters that are not rig values: their physical range, and their nominal value (None: the scenario's,
# known once a scenario is prepared). The sensor's offset and noise are in the sensor's unit, named by suffix.
LOOP_KEYS = {"sensor.gain": "positive", "sensor.offset_V": "real", "sensor.offset_m": "real",
             "sensor.noise_rms_V": "nonnegative", "sensor.noise_rms_m": "nonnegative",
             "loop.delay_samples": "nonnegative"}
LOOP_NOMINALS = {"sensor.gain": 1.0, "sensor.offset_V": 0.0, "sensor.offset_m": 0.0}
RIG_ATTRIBUTES = {"ball.mass_kg": "mass_kg", "coil.resistance_ohm": "coil_resistance_ohm"}


@dataclass(frozen=True)
class Distribution:
    """One parameter's distribution: ``kind`` in KINDS, its range ``low``..``high`` (the truncation for a normal),
    the ``nominal`` value and, for a normal, ``sigma``."""

    key: str
    kind: str
    nominal: float
    low: float
    high: float
    sigma: float = 0.0

    def sample(self, u):
        """Values for uniform numbers ``u`` in [0, 1): inverse CDF of the (truncated) distribution."""
        if self.kind == "normal_sigma":
            if self.sigma == 0.0:
                return np.full(u.shape, self.nominal)
            lo, hi = ndtr(-TRUNCATION_SIGMAS), ndtr(TRUNCATION_SIGMAS)
            return self.nominal + self.sigma * ndtri(lo + u * (hi - lo))
        return self.low + u * (self.high - self.low)

    def to_dict(self):
        out = {"kind": self.kind, "nominal": self.nominal, "low": self.low, "high": self.high}
        return out | ({"sigma": self.sigma} if self.kind == "normal_sigma" else {})


def _has_field(obj, name):
    return name in {f.name for f in dataclasses.fields(obj)}


def rig_value(rig, key):
    """The nominal value of a rig key (``ball.mass_kg``, ``driver.gain_V_per_V``, ``magnet.k1_H_m``, ...) on
    ``rig`` (None when the rig has no such value)."""
    if key in RIG_ATTRIBUTES:
        return getattr(rig, RIG_ATTRIBUTES[key])
    section, _, name = key.partition(".")
    holder = {"driver": rig.driver, "magnet": rig.magnet}.get(section)
    if holder is None or not _has_field(holder, name):
        return None
    return getattr(holder, name)


def key_constraint(key, rig, constraints, owner, error):
    """The physical range of ``key`` on ``rig`` ("positive", "nonnegative", "real"), or raise ``error`` naming the
    key and the allowed ones. ``constraints``: the rig schema's ranges of the rig's tables
    (:func:`maglab.rig.schema.rig_constraints`)."""
    if key in LOOP_KEYS:
        return LOOP_KEYS[key]
    section, _, name = key.partition(".")
    if section in constraints and name in constraints[section] and rig_value(rig, key) is not None:
        return constraints[section][name]
    allowed = sorted(set(LOOP_KEYS) | set(RIG_ATTRIBUTES)
                     | {f"driver.{k}" for k in constraints["driver"] if k.startswith(("gain", "offset"))}
                     | {f"magnet.{k}" for k in constraints["magnet"] if _has_field(rig.magnet, k)})
    raise error(f"Unknown key '{key}' in {owner} for rig '{rig.name}' (allowed: {', '.join(allowed)}).")


def _spec(where, spec, owner, error):
    """(kind, value) of one entry, its shape and numbers checked (not yet against a nominal value)."""
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in KINDS:
        raise error(f"The '{where}' parameter of {owner} must be a table with one of {', '.join(KINDS)}. "
                    f"Got {spec!r} instead.")
    kind, value = next(iter(spec.items()))
    if kind == "normal_sigma":
        return kind, check_real(value, f"{where}.normal_sigma", owner, error, minimum=0.0)
    if kind == "percent" and not isinstance(value, list):
        return kind, check_real(value, f"{where}.percent", owner, error, minimum=0.0, maximum=100.0)
    if not isinstance(value, list) or len(value) != 2:
        raise error(f"The '{where}.{kind}' parameter of {owner} must be [low, high]. Got {value!r} instead.")
    low, high = (check_real(v, f"{where}.{kind}[{k}]", owner, error, minimum=-100.0 if kind == "percent" else None)
                 for k, v in enumerate(value))
    if low > high:
        raise error(f"The '{where}.{kind}' parameter of {owner} must have low <= high. Got {value!r} instead.")
    return kind, (low, high)


def distribution(key, spec, nominal, constraint, owner, error):
    """The :class:`Distribution` of ``key`` around ``nominal``; raise ``error`` (one message naming the key) for a
    malformed entry or one whose range (its bounds; nominal +- 3 sigma for a normal) leaves the physical range
    ``constraint``: nothing is clipped."""
    where = f"uncertainty.{key}"
    kind, value = _spec(where, spec, owner, error)
    sigma = 0.0
    if kind == "normal_sigma":
        sigma = value
        low, high = nominal - TRUNCATION_SIGMAS * sigma, nominal + TRUNCATION_SIGMAS * sigma
        span = f"nominal {nominal:g} +- {TRUNCATION_SIGMAS:g} sigma"
    elif kind == "percent":
        p_low, p_high = (-value, value) if not isinstance(value, tuple) else value
        if nominal == 0.0 and (p_low, p_high) != (0.0, 0.0):
            raise error(f"The '{where}.percent' parameter of {owner} is relative to a nominal value of 0; give "
                        f"'uniform' or 'normal_sigma' in the parameter's unit instead.")
        low, high = sorted((nominal * (1.0 + p_low / 100.0), nominal * (1.0 + p_high / 100.0)))
        span = (f"nominal {nominal:g} +- {value:g} %" if not isinstance(value, tuple)
                else f"nominal {nominal:g} {p_low:+g} % .. {p_high:+g} %")
    else:
        low, high = value
        span = "uniform"
    if (constraint == "positive" and low <= 0.0) or (constraint == "nonnegative" and low < 0.0):
        bound = "> 0" if constraint == "positive" else ">= 0"
        raise error(f"The '{where}' distribution of {owner} reaches {low:.6g} ({span}); {key} must stay {bound} "
                    f"over the whole range (normal distributions are truncated at +-{TRUNCATION_SIGMAS:g} sigma, "
                    f"never clipped). Narrow it.")
    return Distribution(key=key, kind=kind, nominal=nominal, low=low, high=high, sigma=sigma)


def check_rig_uncertainty(table, rig, constraints, owner, error):
    """The rig file's ``[uncertainty]`` table, checked for ``rig``: every key known, every entry well formed, and
    the distributions of values whose nominal the rig knows (its own values, ``sensor.gain``, the sensor offsets)
    inside their physical range; those centred on a scenario's value (noise, delay) are checked when a scenario
    is prepared (``constraints``: as :func:`key_constraint`). Returns a plain copy ({key: {kind: value}})."""
    if not isinstance(table, dict):
        raise error(f"The '[uncertainty]' table of {owner} must map parameter keys to distributions. "
                    f"Got {table!r} instead.")
    for key, spec in table.items():
        constraint = key_constraint(key, rig, constraints, owner, error)
        nominal = LOOP_NOMINALS.get(key, None if key in LOOP_KEYS else rig_value(rig, key))
        if nominal is None:
            _spec(f"uncertainty.{key}", spec, owner, error)
        else:
            distribution(key, spec, float(nominal), constraint, owner, error)
    return {key: {kind: list(value) if isinstance(value, list) else value for kind, value in spec.items()}
            for key, spec in table.items()}

