"""The rig's nonlinear 3-state model as CasADi expressions, for the optimal-control problems of the bound.

The input of these expressions is the driver's *output* ``w`` (coil voltage V, or commanded current A), kept inside
the driver's output range by the optimiser's bounds: the clamp ``clip(gain u + offset, min, max)`` of the driver is
then the identity and the driver input follows as ``driver.input_for(w)``. The expressions are the physics of
:meth:`maglab.plant.MaglevPlant.derivatives` (tests check them equal to 1e-10 for every force law and driver mode):

    z' = v;  v' = g - F(i, z)/m;  L(z) i' = U - R i - i L'(z) v  (motional EMF only for energy-consistent laws),
    current driver: i' = 2 pi f_d (I_cmd - i).
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from maglab.errors import MaglabError
from maglab.plant import MaglevPlant


def _reluctance(law, i, z, force_only):
    gap = law.k2_m + z
    force = law.k1_H_m * i**2 / (2.0 * gap**2)
    return force if force_only else (force, law.L0_H + law.k1_H_m / gap, -law.k1_H_m / gap**2)


def _constant_inductance(law, i, z, force_only):
    force = law.k_N_m2_per_A2 * i**2 / (z + law.z_offset_m) ** 2
    return force if force_only else (force, law.L_H, 0.0)


def _exponential(law, i, z, force_only):
    force = i**2 * (law.p1_N_m_per_A2 / law.p2_m) * ca.exp(-z / law.p2_m)
    if force_only:
        return force
    inductance = law.L_face_H * ca.exp(-z / law.L_decay_m)
    return force, inductance, -inductance / law.L_decay_m


def _fitted(law, i, z, force_only):
    denominator = law.b0_A2_per_N + z * (law.b1_A2_per_N_m + z * (law.b2_A2_per_N_m2 + z * law.b3_A2_per_N_m3))
    return i**2 / denominator if force_only else (i**2 / denominator, law.L_H, 0.0)


# law name -> (law, i, z) -> (force N, inductance H, dL/dz H/m) as CasADi expressions
_LAW_EXPRESSIONS = {"reluctance": _reluctance, "constant_inductance": _constant_inductance,
                    "exponential": _exponential, "fitted": _fitted}


def law_expressions(law, i, z, force_only=False):
    """(F(i, z) in N, L(z) in H, dL/dz in H/m) of force law ``law`` for CasADi symbols ``i`` (A), ``z`` (m);
    with ``force_only`` just F (a current-driven rig's law needs no inductance)."""
    try:
        build = _LAW_EXPRESSIONS[law.name]
    except KeyError:
        raise MaglabError(f"The minimum-time bound has no CasADi model of the force law '{law.name}'. "
                          f"Known laws: {', '.join(sorted(_LAW_EXPRESSIONS))}.") from None
    return build(law, i, z, force_only)


@dataclass(frozen=True)
class OcpModel:
    """A controlled system for the minimum-time problem: ``x' = f(x, w)`` with position ``x[0]`` (m).

    ``f``: CasADi Function (x, w) -> dx/dt; ``w_min``/``w_max``: bounds of the scalar input ``w``;
    ``x0``: initial state (an equilibrium); ``equilibrium(position) -> (x, w)``: an equilibrium at a position,
    used for initial guesses; ``x_scale``/``w_scale``: typical magnitudes for scaling the NLP;
    ``fast_time_s``: the fastest time constant, which sets the integrator's step;
    ``position_min``/``position_max``: the travel (stops) the position must stay within.
    """

    f: ca.Function
    w_min: float
    w_max: float
    x0: np.ndarray
    equilibrium: object
    x_scale: np.ndarray
    w_scale: float
    fast_time_s: float
    position_min: float = -np.inf
    position_max: float = np.inf


STATIC_CURRENT_LAG_S = 1e-4  # a static current driver is modelled as a 0.1 ms first-order current loop


def _current_time_constant(driver, z):
    """The current loop's time constant (s) at gap ``z`` (a CasADi expression for the gap-dependent lag)."""
    if driver.lag == "gap_exponential":
        return driver.tau_p1_s_m / driver.tau_p2_m * ca.exp(-z / driver.tau_p2_m)
    if driver.lag == "first_order":
        return 1.0 / (2.0 * np.pi * driver.bandwidth_Hz)
    return STATIC_CURRENT_LAG_S


def rig_dynamics(rig):
    """CasADi Function (x = (z, v, i), w = driver output) -> dx/dt of ``rig``, the physics of MaglevPlant
    (a static current driver gets a :data:`STATIC_CURRENT_LAG_S` current loop: the model keeps i as a state)."""
    x = ca.SX.sym("x", 3)
    w = ca.SX.sym("w")
    z, v, i = x[0], x[1], x[2]
    law = rig.magnet
    if rig.driver.mode == "current":
        force = law_expressions(law, i, z, force_only=True)
        di = (w - i) / _current_time_constant(rig.driver, z)
    else:
        force, inductance, dinductance = law_expressions(law, i, z)
        emf = i * dinductance * v if law.motional_emf else 0.0
        di = (w - rig.coil_resistance_ohm * i - emf) / inductance
    acceleration = rig.gravity_m_per_s2 - force / rig.mass_kg
    return ca.Function("maglev", [x, w], [ca.vertcat(v, acceleration, di)])


def driver_output_range(rig):
    """(min, max) of the driver's output: coil voltage (V) or commanded current (A)."""
    driver = rig.driver
    if driver.mode == "current":
        return driver.output_min_A, driver.output_max_A
    return driver.output_min_V, driver.output_max_V


def _fastest_time_constant_s(rig):
    """The current loop's smallest time constant over the travel, or the smallest L(z)/R over it (s)."""
    gaps = np.linspace(0.0, rig.z_max_m, 201)
    if rig.driver.mode == "current":
        if rig.driver.lag == "static":
            return STATIC_CURRENT_LAG_S
        return float(np.min(rig.driver.time_constant_s(gaps)))
    return float(np.min(rig.magnet.inductance_H(gaps)) / rig.coil_resistance_ohm)


def rig_model(rig, z0_m):
    """The :class:`OcpModel` of ``rig`` starting at rest at the equilibrium gap ``z0_m`` (m)."""
    plant = MaglevPlant(rig)
    current_mode = rig.driver.mode == "current"

    def equilibrium(z_m):
        op = plant.equilibrium(z_m)
        return np.array([op.z0_m, 0.0, op.i0_A]), (op.i0_A if current_mode else op.coil_voltage_V)

    x0, _ = equilibrium(z0_m)
    low, high = driver_output_range(rig)
    return OcpModel(f=rig_dynamics(rig), w_min=low, w_max=high, x0=x0, equilibrium=equilibrium,
                    x_scale=np.array([1e-3, 0.1, max(x0[2], 1e-3)]), w_scale=max(high - low, 1e-9),
                    fast_time_s=_fastest_time_constant_s(rig), position_min=0.0, position_max=rig.z_max_m)
