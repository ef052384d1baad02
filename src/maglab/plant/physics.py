"""The rig's physics in one definition: compiled (numba) pure functions of a flat parameter vector ``q``.

:class:`maglab.plant.dynamics.MaglevPlant` and the twin's kernel (:mod:`maglab.sim.kernel`) both take their
dynamics from :func:`plant_derivatives` (one force, one current loop, one stop rule). The force and inductance
formulas themselves are those of :mod:`maglab.rig.magnet`, compiled here.

State ``x = (z, v, i)``: gap (m, grows downward), downward velocity (m/s), coil current (A).

- ``z' = v``; ``v' = g + (F_ext - F(i, z)) / m``;
- voltage driver: ``L(z) i' = U - R i - i L'(z) v`` (the motional EMF only for energy-consistent laws);
- current driver: ``i' = (I_cmd - i) / tau(z)`` (first-order or gap-dependent lag), or, static, ``i = I_cmd``
  (the force uses the command; the state ``x[2]`` is not integrated, its rate is 0);
- stops: at the magnet face (z <= 0, v <= 0, v' <= 0) or on the support (z >= z_max, v >= 0, v' >= 0) the ball is
  held (z' = v' = 0); the caller clamps z and zeroes the velocity into the stop.

Forces are evaluated at gaps of at least :data:`MIN_FORCE_GAP_M`, so a law that diverges at the face
(``z_offset_m = 0``) stays finite when an integrator step overshoots it.
"""

import math

import numpy as np
from numba import njit

from maglab.rig import magnet as laws

LAW_CODES = {"reluctance": 0, "constant_inductance": 1, "exponential": 2, "fitted": 3}
LAG_CODES = {"static": 0, "first_order": 1, "gap_exponential": 2}
MIN_FORCE_GAP_M = 1e-9
# Indices of the parameter vector q (see plant_parameters).
Q_G, Q_R, Q_ZMAX, Q_DGAIN, Q_DOFF, Q_DMIN, Q_DMAX, Q_CURRENT_MODE, Q_LAG, Q_LAG_A, Q_LAG_B, Q_LAW, Q_EMF = range(13)
Q_M0, Q_M1, Q_M2, Q_M3, Q_M4 = range(13, 18)
N_PLANT = 18

_reluctance_force = njit(cache=True, error_model="numpy")(laws.reluctance_force_N)
_reluctance_inductance = njit(cache=True, error_model="numpy")(laws.reluctance_inductance_H)
_reluctance_dinductance = njit(cache=True, error_model="numpy")(laws.reluctance_dinductance_dz)
_inverse_square_force = njit(cache=True, error_model="numpy")(laws.inverse_square_force_N)
_exponential_force = njit(cache=True, error_model="numpy")(laws.exponential_force_N)
_exponential_inductance = njit(cache=True, error_model="numpy")(laws.exponential_inductance_H)
_polynomial_force = njit(cache=True, error_model="numpy")(laws.polynomial_force_N)


def _law_values(law):
    """The law's parameters in the order of the Q_M* slots (absent inductances: NaN)."""
    def given(value):
        return math.nan if value is None else value
    if law.name == "reluctance":
        return [given(law.L0_H), law.k1_H_m, law.k2_m]
    if law.name == "constant_inductance":
        return [given(law.L_H), law.k_N_m2_per_A2, law.z_offset_m]
    if law.name == "exponential":
        return [given(law.L_face_H), given(law.L_decay_m), law.p1_N_m_per_A2, law.p2_m]
    return [given(law.L_H), law.b0_A2_per_N, law.b1_A2_per_N_m, law.b2_A2_per_N_m2, law.b3_A2_per_N_m3]


def plant_parameters(rig):
    """The parameter vector ``q`` (length :data:`N_PLANT`) of ``rig`` for the compiled physics."""
    q = np.zeros(N_PLANT)
    drv = rig.driver
    q[Q_G], q[Q_ZMAX] = rig.gravity_m_per_s2, rig.z_max_m
    q[Q_R] = math.nan if rig.coil_resistance_ohm is None else rig.coil_resistance_ohm
    if drv.mode == "current":
        q[Q_DGAIN], q[Q_DOFF], q[Q_DMIN], q[Q_DMAX] = drv.gain_A_per_V, drv.offset_A, drv.output_min_A, \
            drv.output_max_A
        q[Q_CURRENT_MODE], q[Q_LAG] = 1.0, LAG_CODES[drv.lag]
        if drv.lag == "first_order":
            q[Q_LAG_A] = 2.0 * math.pi * drv.bandwidth_Hz
        elif drv.lag == "gap_exponential":
            q[Q_LAG_A], q[Q_LAG_B] = drv.tau_p1_s_m, drv.tau_p2_m
    else:
        q[Q_DGAIN], q[Q_DOFF], q[Q_DMIN], q[Q_DMAX] = drv.gain_V_per_V, drv.offset_V, drv.output_min_V, \
            drv.output_max_V
    law = rig.magnet
    q[Q_LAW], q[Q_EMF] = LAW_CODES[law.name], 1.0 if law.motional_emf else 0.0
    values = _law_values(law)
    q[Q_M0:Q_M0 + len(values)] = values
    return q


@njit(cache=True, error_model="numpy", inline="always")
def magnet_force_N(i, z, q):
    """Upward magnetic force F(i, z) (N) of the law in ``q``."""
    law = int(q[Q_LAW])
    z = max(z, MIN_FORCE_GAP_M)
    if law == 0:
        return _reluctance_force(i, z, q[Q_M1], q[Q_M2])
    if law == 1:
        return _inverse_square_force(i, z, q[Q_M1], q[Q_M2])
    if law == 2:
        return _exponential_force(i, z, q[Q_M2], q[Q_M3])
    return _polynomial_force(i, z, q[Q_M1], q[Q_M2], q[Q_M3], q[Q_M4])


@njit(cache=True, error_model="numpy", inline="always")
def coil_inductance_H(z, q):
    """Coil inductance L(z) (H)."""
    law = int(q[Q_LAW])
    if law == 0:
        return _reluctance_inductance(z, q[Q_M0], q[Q_M1], q[Q_M2])
    if law == 2:
        return _exponential_inductance(z, q[Q_M0], q[Q_M1])
    return q[Q_M0]


@njit(cache=True, error_model="numpy", inline="always")
def coil_dinductance_dz(z, q):
    """dL/dz (H/m): only the reluctance and exponential laws' coils depend on the gap."""
    law = int(q[Q_LAW])
    if law == 0:
        return _reluctance_dinductance(z, q[Q_M1], q[Q_M2])
    if law == 2:
        return -_exponential_inductance(z, q[Q_M0], q[Q_M1]) / q[Q_M1]
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def current_loop_rate_per_s(z, q):
    """1/tau (1/s) of the current driver's loop at gap ``z`` (m): 2 pi f_d, or (P2/P1) exp(z/P2)."""
    if int(q[Q_LAG]) == 1:
        return q[Q_LAG_A]
    return q[Q_LAG_B] / q[Q_LAG_A] * math.exp(z / q[Q_LAG_B])


@njit(cache=True, error_model="numpy")
def is_static_current(q):
    """True for a current driver without lag (the coil current is the command)."""
    return q[Q_CURRENT_MODE] > 0.0 and int(q[Q_LAG]) == 0


@njit(cache=True, error_model="numpy")
def driver_command(u_V, extra, q):
    """Driver output (V, or A for a current driver) for input ``u_V`` (V) plus ``extra`` in output units (e.g. a
    supply ripple), within the output limits. Returns (output, saturated)."""
    raw = q[Q_DGAIN] * u_V + q[Q_DOFF] + extra
    out = min(max(raw, q[Q_DMIN]), q[Q_DMAX])
    return out, raw != out


@njit(cache=True, error_model="numpy", inline="always")
def held_at_stop(z, v, a, z_max_m):
    """The one stop rule: True when the ball rests on a stop and the net force presses it there."""
    return (z <= 0.0 and v <= 0.0 and a <= 0.0) or (z >= z_max_m and v >= 0.0 and a >= 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def plant_rates(z, v, i, out, force_N, mass_kg, q, constrained):
    """(dz/dt, dv/dt, di/dt) at gap ``z`` (m), velocity ``v`` (m/s), current ``i`` (A) for driver output ``out``
    (V or A), an external downward force ``force_N`` (N) on the moving mass ``mass_kg`` (kg); with ``constrained``
    the stops hold the ball."""
    if q[Q_CURRENT_MODE] > 0.0:
        if int(q[Q_LAG]) == 0:
            current, di = out, 0.0
        else:
            current, di = i, (out - i) * current_loop_rate_per_s(z, q)
    else:
        current = i
        emf = i * coil_dinductance_dz(z, q) * v if q[Q_EMF] > 0.0 else 0.0
        di = (out - q[Q_R] * i - emf) / coil_inductance_H(z, q)
    a = q[Q_G] + (force_N - magnet_force_N(current, z, q)) / mass_kg
    if constrained and held_at_stop(z, v, a, q[Q_ZMAX]):
        return 0.0, 0.0, di
    return v, a, di


@njit(cache=True, error_model="numpy")
def plant_derivatives(x, out, force_N, mass_kg, q, constrained, dx):
    """dx/dt of ``x = (z, v, i)`` into ``dx[0:3]`` (:func:`plant_rates`)."""
    dx[0], dx[1], dx[2] = plant_rates(x[0], x[1], x[2], out, force_N, mass_kg, q, constrained)
