"""Soft start and landing: the reference profile of a run that starts and ends with the ball on its support.

Lift-off: over the first ``lift_off_s`` the reference moves from the support gap (z_max) to the scenario's
reference with a raised-cosine weight, and the controller is pre-loaded
(:meth:`maglab.discrete.DifferenceEquationRunner.preload`) so that its first output is the driver input that
holds the ball at the support: the coil takes the ball's weight at once and the ramp lifts it, without the kick
of a controller that starts from rest with a 14 mm error. Landing: after the scenario's last sample the reference
ramps (raised cosine) from its last value to the support over ``landing_s`` and stays there ``settle_s``; then
the loop ends and the coil goes off.
"""

import math
from dataclasses import dataclass

import numpy as np

from maglab.rt.errors import RealTimeError
from maglab.validate import check_real

OWNER = "SoftStart"
SUPPORT_OFFSET_M = 1e-6   # the equilibrium at the support is taken this far inside the travel


@dataclass(frozen=True)
class SoftStart:
    """Ramp durations (s); 0 turns a ramp off."""

    lift_off_s: float = 0.0
    landing_s: float = 0.0
    settle_s: float = 0.1

    def __post_init__(self):
        for name in ("lift_off_s", "landing_s", "settle_s"):
            check_real(getattr(self, name), name, OWNER, RealTimeError, minimum=0.0)

    def to_dict(self):
        return {"lift_off_s": self.lift_off_s, "landing_s": self.landing_s, "settle_s": self.settle_s}


def raised_cosine(n):
    """n weights rising from 0 to 1 (exclusive of 1) along half a cosine."""
    return 0.5 - 0.5 * np.cos(math.pi * np.arange(n) / n)


def run_reference(reference_m, period_s, support_m, soft):
    """The run's reference (m per cycle): ``reference_m`` with the lift-off blend at its start and the landing
    ramp and settling on the support after its end."""
    reference = np.array(reference_m, dtype=float)
    n_lift = min(reference.size, round(soft.lift_off_s / period_s))
    if n_lift:
        reference[:n_lift] = support_m + (reference[:n_lift] - support_m) * raised_cosine(n_lift)
    n_land = round(soft.landing_s / period_s)
    if not n_land:
        return reference
    last = reference[-1]
    landing = last + (support_m - last) * raised_cosine(n_land)
    return np.concatenate([reference, landing, np.full(round(soft.settle_s / period_s) + 1, support_m)])


def support_hold_input_V(plant, rig):
    """The driver input (V) whose steady current holds the ball at the support gap."""
    return float(plant.equilibrium(rig.z_max_m - SUPPORT_OFFSET_M).driver_input_V)
