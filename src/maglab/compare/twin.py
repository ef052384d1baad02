"""The twin run of a scenario with a few rig parameters changed: the loop delay, the ball's mass, the coil's
resistance and the sensor's gain (the parameters ``maglab compare`` fits).

The controller stays the nominal one (designed and linearized on the scenario's rig, equilibrium input u0 of the
nominal mass): only the simulated rig changes, as when a real rig differs from its model. The delay is in
samples and may be fractional (linear interpolation between the delayed samples); the sensor's gain scales its
output while the controller inverts the nominal calibration.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from maglab.errors import DataError
from maglab.plant.physics import Q_R
from maglab.sim import kernel as K
from maglab.sim.loops import run_compiled
from maglab.sim.setup import prepare

PARAMETERS = ("delay_samples", "mass_ratio", "resistance_ratio", "sensor_gain")


@dataclass(frozen=True)
class RigOffsets:
    """How the simulated rig differs from the scenario's: the loop delay (samples, >= 0, the measurement's
    total delay), and the ratios of mass, coil resistance and sensor gain to their nominal values (1 = nominal)."""

    delay_samples: float = 0.0
    mass_ratio: float = 1.0
    resistance_ratio: float = 1.0
    sensor_gain: float = 1.0

    def replace(self, **values):
        return dataclasses.replace(self, **values)


def nominal_offsets(setup):
    """The offsets of the scenario itself (its integer ``sensor.delay_samples``, nominal ratios)."""
    return RigOffsets(delay_samples=float(setup.delay_samples))


def twin_setup(scenario, duration_s, rig=None, noise_rms=None, seed=None, quantized=True):
    """The prepared run (maglab.sim.setup.TwinSetup) of ``scenario`` over ``duration_s`` seconds.

    ``noise_rms``: None keeps the scenario's sensor noise; a number replaces it by white noise of that RMS (the
    sensor's unit; 0: none) drawn with ``seed`` (default: the scenario's). ``quantized=False`` removes the ADC's
    and DAC's rounding (their ranges still clip): the expected response of converters dithered by noise, smooth
    in the parameters, which is what the fit needs."""
    setup = prepare(scenario.replace(scenario={"duration_s": float(duration_s)}), rig=rig)
    if noise_rms is not None:
        setup = with_noise(setup, noise_rms, scenario.seed if seed is None else seed)
    if not quantized:
        digital = setup.digital.copy()
        digital[[K.D_ADC_BITS, K.D_DAC_BITS]] = 0.0
        setup = dataclasses.replace(setup, digital=digital)
    return setup


def with_noise(setup, noise_rms, seed):
    """``setup`` with white sensor noise of ``noise_rms`` (the sensor's unit) drawn with ``seed``."""
    rng = np.random.default_rng(seed)
    return dataclasses.replace(setup, noise=rng.standard_normal(setup.noise.shape) * noise_rms)


def with_offsets(setup, offsets):
    """``setup`` (a TwinSetup) on the rig changed by ``offsets`` (a :class:`RigOffsets`)."""
    delay = float(offsets.delay_samples)
    if not math.isfinite(delay) or delay < 0.0:
        raise DataError(f"The loop delay must be >= 0 samples. Got {delay!r} instead.")
    whole = math.ceil(delay - 1e-12)
    params, digital = setup.params.copy(), setup.digital.copy()
    params[Q_R] *= offsets.resistance_ratio
    digital[K.D_SENSOR_GAIN_ERR] = offsets.sensor_gain - 1.0
    digital[K.D_DELAY_SHORT] = whole - delay if whole > 0 else 0.0
    return dataclasses.replace(setup, params=params, digital=digital, delay_samples=int(whole),
                               mass_kg=setup.mass_kg * offsets.mass_ratio)


def run_with_offsets(setup, offsets):
    """The record (maglab.sim.kernel R_* columns) of ``setup`` run on the rig changed by ``offsets``."""
    return run_compiled(with_offsets(setup, offsets))[0]
