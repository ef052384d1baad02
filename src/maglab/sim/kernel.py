"""The compiled sampled-data loop of the fast twin (numba, ``cache=True``).

Continuous state ``x = (z_m, v_m_per_s, i_A, u_filtered_V, y_sensor)``: the gap, its rate, the coil current, the
driver input after the optional driver bandwidth, and the analog sensor output after its bandwidth (in the
sensor's unit). Between samples the driver input is held (ZOH) and the state is integrated with RK4: a fixed
number of substeps chosen by the caller from the fastest time constant, or, with a tolerance, step doubling
until two solutions agree (:func:`controlled_interval`). At each sample the digital side
(:func:`digital_step`) measures, runs the controller sections and the DAC.

The plant's physics (force laws, driver and current loop, the stop rule) is not restated here: :func:`rhs` calls
:func:`maglab.plant.physics.plant_derivatives`, the definition :class:`~maglab.plant.MaglevPlant` uses too. The
parameter vector starts with the plant's (``maglab.plant.physics.Q_*``, length ``N_PLANT``), followed by the
scenario's entries below. With a static current driver the current state ``x[2]`` is set to the command at each
sample (the force uses the command itself between samples).

Speed without changing a result: the RK4 stages carry the state in scalars (:func:`rates`), the ripple's sine is
skipped when its amplitude is 0, the physics and sensor blocks are inlined into the loop (``inline="always"``),
and the compiled functions use NumPy's error model (no zero-divisor check before
each division: IEEE results, inputs are validated before a run); no fastmath, so every operation rounds as written.
"""

import numpy as np
from numba import njit

from maglab.plant import physics as ph
from maglab.sim.sensors import coaxial_centre_m, curve_gap_m, curve_output, quantize

# Indices into the parameter vector (see maglab.sim.setup.kernel_parameters; the moving mass is per sample).
P_ZMAX = ph.Q_ZMAX
P_DRV_WB, P_SENS_WB, P_RIPPLE_A, P_RIPPLE_W, P_RIPPLE_PHI = range(ph.N_PLANT, ph.N_PLANT + 5)
N_PARAMS = ph.N_PLANT + 5
# Indices into the digital-side vector.
D_ADC_LO, D_ADC_HI, D_ADC_BITS, D_DAC_LO, D_DAC_HI, D_DAC_BITS, D_COAXIAL = 0, 1, 2, 3, 4, 5, 6
D_COAX_D, D_BALL_D, D_U0, D_ANTI_WINDUP, D_GAIN = 7, 8, 9, 10, 11
# Optional, 0 = absent (maglab.compare sets them to fit a rig): the sensor's relative gain error (its output is
# (1 + e) times the calibration curve the controller inverts) and the delay's shortfall s in [0, 1): with a
# delay buffer of d + 1 entries the measurement is delayed by d - s samples (linear interpolation).
D_SENSOR_GAIN_ERR, D_DELAY_SHORT = 12, 13
N_DIGITAL = 14
# Columns of the per-sample record.
(R_T, R_REF, R_Z, R_V, R_I, R_DRV_OUT, R_U_IN, R_SENSOR, R_ZMEAS, R_ERR, R_UCTRL, R_FDIST, R_MASS,
 R_SAT_DRIVER, R_SAT_DAC, R_SAT_ADC, R_LIMITER, R_CONTACT, R_U_FILT, R_SENSOR_ANALOG, R_SUBSTEPS,
 R_ERR_EST) = range(22)
N_RECORD = 22
MAX_SUBSTEPS = 1 << 16  # step doubling stops here


@njit(cache=True, error_model="numpy", inline="always")
def driver_output_of(u_filtered, u_held, t, p):
    """Driver output at time ``t`` for the filtered input ``u_filtered`` (used with a driver bandwidth) or the
    held input ``u_held``: coil voltage (V) or commanded current (A), with ripple and limits. Returns (output,
    saturated)."""
    u_in = u_filtered if p[P_DRV_WB] > 0.0 else u_held
    ripple = p[P_RIPPLE_A] * np.sin(p[P_RIPPLE_W] * t + p[P_RIPPLE_PHI]) if p[P_RIPPLE_A] != 0.0 else 0.0
    return ph.driver_command(u_in, ripple, p)


@njit(cache=True, error_model="numpy", inline="always")
def driver_output(x, u_held, t, p):
    """:func:`driver_output_of` for the state ``x``."""
    return driver_output_of(x[3], u_held, t, p)


@njit(cache=True, error_model="numpy", inline="always")
def rates(t, z, v, i, u_f, y_s, u_held, force_N, mass_kg, p, bp, slopes, intercepts):
    """The state derivative at ``(z, v, i, u_f, y_s)`` as a 5-tuple; ``force_N`` is an external force along +z
    (down), ``mass_kg`` the moving mass. The plant's three rates come from
    :func:`maglab.plant.physics.plant_rates` with the stops."""
    out, _ = driver_output_of(u_f, u_held, t, p)
    dz, dv, di = ph.plant_rates(z, v, i, out, force_N, mass_kg, p, True)
    du = p[P_DRV_WB] * (u_held - u_f) if p[P_DRV_WB] > 0.0 else 0.0
    dy = p[P_SENS_WB] * (curve_output(z, bp, slopes, intercepts) - y_s) if p[P_SENS_WB] > 0.0 else 0.0
    return dz, dv, di, du, dy


@njit(cache=True, error_model="numpy")
def rhs(t, x, u_held, force_N, mass_kg, p, bp, slopes, intercepts, dx):
    """State derivative into ``dx`` (:func:`rates` of the state array ``x``)."""
    dx[0], dx[1], dx[2], dx[3], dx[4] = rates(t, x[0], x[1], x[2], x[3], x[4], u_held, force_N, mass_kg, p, bp,
                                              slopes, intercepts)


@njit(cache=True, error_model="numpy", inline="always")
def stopped(z, v, z_max_m):
    """The stop rule on ``(z, v)``: the gap clamped to [0, z_max], the velocity into the stop zeroed (inelastic).
    Returns (z, v, contact) with contact -1 at the magnet face, +1 on the support, 0 in flight."""
    if z <= 0.0:
        return 0.0, (0.0 if v < 0.0 else v), -1
    if z >= z_max_m:
        return z_max_m, (0.0 if v > 0.0 else v), 1
    return z, v, 0


@njit(cache=True, error_model="numpy")
def apply_stops(x, z_max_m):
    """:func:`stopped` on the state array ``x`` in place. Returns -1 at the magnet face, +1 on the support, 0 in
    flight."""
    x[0], x[1], contact = stopped(x[0], x[1], z_max_m)
    return contact


@njit(cache=True, error_model="numpy")
def rk4_interval(t0, x, u_held, force_N, mass_kg, h, n_sub, p, bp, slopes, intercepts):
    """Advance ``x`` in place by ``n_sub`` RK4 steps of ``h`` seconds from ``t0`` (the stops applied after each
    step); returns the last stop touched (-1 magnet, +1 support, 0 none). The state is carried in scalars."""
    z, v, i, u, y = x[0], x[1], x[2], x[3], x[4]
    z_max_m = p[P_ZMAX]
    contact = 0
    t = t0
    for _ in range(n_sub):
        a0, a1, a2, a3, a4 = rates(t, z, v, i, u, y, u_held, force_N, mass_kg, p, bp, slopes, intercepts)
        b0, b1, b2, b3, b4 = rates(t + 0.5 * h, z + 0.5 * h * a0, v + 0.5 * h * a1, i + 0.5 * h * a2,
                                   u + 0.5 * h * a3, y + 0.5 * h * a4, u_held, force_N, mass_kg, p, bp, slopes,
                                   intercepts)
        c0, c1, c2, c3, c4 = rates(t + 0.5 * h, z + 0.5 * h * b0, v + 0.5 * h * b1, i + 0.5 * h * b2,
                                   u + 0.5 * h * b3, y + 0.5 * h * b4, u_held, force_N, mass_kg, p, bp, slopes,
                                   intercepts)
        d0, d1, d2, d3, d4 = rates(t + h, z + h * c0, v + h * c1, i + h * c2, u + h * c3, y + h * c4, u_held,
                                   force_N, mass_kg, p, bp, slopes, intercepts)
        z += h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        v += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        i += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        u += h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        y += h / 6.0 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        z, v, touched = stopped(z, v, z_max_m)
        if touched != 0:
            contact = touched
        t += h
    x[0], x[1], x[2], x[3], x[4] = z, v, i, u, y
    return contact


@njit(cache=True, error_model="numpy")
def controlled_interval(t0, x, u_held, force_N, mass_kg, period_s, n_sub, tol_m, p, bp, slopes, intercepts,
                        coarse, fine):
    """Advance ``x`` in place over one sample period. ``tol_m <= 0``: ``n_sub`` fixed RK4 substeps. Otherwise
    step doubling: n and 2n substeps from the same state, doubling n until the two gaps agree within ``tol_m``;
    the 2n solution is kept (``coarse``, ``fine``: scratch state arrays). Returns (stop touched, substeps used,
    gap error estimate of the kept solution (m), Richardson |z_2n - z_n| / 15; -1 when not estimated)."""
    if tol_m <= 0.0:
        return rk4_interval(t0, x, u_held, force_N, mass_kg, period_s / n_sub, n_sub, p, bp, slopes,
                            intercepts), n_sub, -1.0
    n = n_sub
    while True:
        coarse[:] = x
        fine[:] = x
        rk4_interval(t0, coarse, u_held, force_N, mass_kg, period_s / n, n, p, bp, slopes, intercepts)
        contact = rk4_interval(t0, fine, u_held, force_N, mass_kg, period_s / (2 * n), 2 * n, p, bp, slopes,
                               intercepts)
        difference = abs(fine[0] - coarse[0])
        if (difference <= tol_m and np.all(np.isfinite(fine))) or 2 * n >= MAX_SUBSTEPS:
            x[:] = fine
            return contact, 2 * n, difference / 15.0
        n *= 2


@njit(cache=True, error_model="numpy")
def sections_step(e, b, a, low, high, state, anti_windup):
    """One sample of a cascade of DF-II-transposed sections with a limiter on each output.

    ``b``, ``a``: (n, 3) coefficients (a[:, 0] = 1); ``state``: (n, 2), updated in place. With ``anti_windup``
    the states are updated with the limited output, so a saturated section does not wind up.
    Returns (output of the last section, True if any limiter was active)."""
    x = e
    limited = False
    for k in range(b.shape[0]):
        y = b[k, 0] * x + state[k, 0]
        y_lim = min(max(y, low[k]), high[k])
        if y_lim != y:
            limited = True
        y_state = y_lim if anti_windup else y
        state[k, 0] = b[k, 1] * x - a[k, 1] * y_state + state[k, 1]
        state[k, 1] = b[k, 2] * x - a[k, 2] * y_state
        x = y_lim
    return x, limited


@njit(cache=True, error_model="numpy")
def digital_step(k, x, reference_m, noise, dig, bp, slopes, intercepts, b, a, low, high, cstate, delay_buf, rec):
    """Sample ``k``: measure (noise, ADC, delay, inverse calibration), control, DAC. Returns the held driver
    input (V) and fills the measurement and control columns of ``rec``.

    ``x[4]`` is the analog sensor output (the caller keeps it equal to the curve when there is no sensor lag);
    ``noise[k]`` holds the two channels' noise (the second is used by the coaxial laser pair only)."""
    y_analog = x[4]
    bits = int(dig[D_ADC_BITS])
    if dig[D_COAXIAL] > 0.5:
        x1, c1 = quantize(y_analog + noise[k, 0], dig[D_ADC_LO], dig[D_ADC_HI], bits)
        x2, c2 = quantize(dig[D_COAX_D] - y_analog - dig[D_BALL_D] + noise[k, 1], dig[D_ADC_LO], dig[D_ADC_HI],
                          bits)
        sensor_out = x1
        z_now = coaxial_centre_m(dig[D_COAX_D], x1, x2) - 0.5 * dig[D_BALL_D]
        clipped = c1 or c2
    else:
        if dig[D_SENSOR_GAIN_ERR] != 0.0:
            y_analog = (1.0 + dig[D_SENSOR_GAIN_ERR]) * y_analog
        sensor_out, clipped = quantize(y_analog + noise[k, 0], dig[D_ADC_LO], dig[D_ADC_HI], bits)
        z_now = curve_gap_m(sensor_out, bp, slopes, intercepts)
    # Delay line of d samples: a buffer of d + 1 entries, filled with the first measurement at k = 0; a shortfall
    # s moves the reading s of the way from the oldest entry to the next one.
    n_buf = delay_buf.size
    if k == 0:
        delay_buf[:] = z_now
    delay_buf[k % n_buf] = z_now
    z_meas = delay_buf[(k + 1) % n_buf]
    if dig[D_DELAY_SHORT] != 0.0:
        z_meas += dig[D_DELAY_SHORT] * (delay_buf[(k + 2) % n_buf] - z_meas)
    err = reference_m[k] - z_meas
    y, limited = sections_step(err, b, a, low, high, cstate, dig[D_ANTI_WINDUP] > 0.5)
    u_ctrl = dig[D_GAIN] * y
    u_held, dac_clipped = quantize(dig[D_U0] + u_ctrl, dig[D_DAC_LO], dig[D_DAC_HI], int(dig[D_DAC_BITS]))
    rec[R_SENSOR] = sensor_out
    rec[R_ZMEAS] = z_meas
    rec[R_ERR] = err
    rec[R_UCTRL] = u_ctrl
    rec[R_U_IN] = u_held
    rec[R_SAT_DAC] = 1.0 if dac_clipped else 0.0
    rec[R_SAT_ADC] = 1.0 if clipped else 0.0
    rec[R_LIMITER] = 1.0 if limited else 0.0
    return u_held


@njit(cache=True, error_model="numpy")
def run_loop(x, reference_m, force_N, mass_kg, noise, p, dig, bp, slopes, intercepts, b, a, low, high,
             period_s, n_sub, tol_m, delay_samples, record):
    """The whole sampled-data simulation: for each sample k, record the state, run :func:`digital_step`, hold its
    output and integrate to the next sample (:func:`controlled_interval`). ``force_N``/``mass_kg`` are per-sample
    (disturbances on the sample clock); ``record`` is (n, N_RECORD), filled in place; ``x`` ends as the final
    state."""
    n = reference_m.size
    cstate = np.zeros((b.shape[0], 2))
    delay_buf = np.zeros(delay_samples + 1)
    coarse = np.zeros(x.size)
    fine = np.zeros(x.size)
    for k in range(n):
        t = k * period_s
        rec = record[k]
        if p[P_SENS_WB] <= 0.0:
            x[4] = curve_output(x[0], bp, slopes, intercepts)
        u_held = digital_step(k, x, reference_m, noise, dig, bp, slopes, intercepts, b, a, low, high, cstate,
                              delay_buf, rec)
        out, saturated = driver_output(x, u_held, t, p)
        if ph.is_static_current(p):
            x[2] = out
        rec[R_T] = t
        rec[R_REF] = reference_m[k]
        rec[R_Z] = x[0]
        rec[R_V] = x[1]
        rec[R_I] = x[2]
        rec[R_U_FILT] = x[3]
        rec[R_SENSOR_ANALOG] = x[4]
        rec[R_DRV_OUT] = out
        rec[R_FDIST] = force_N[k]
        rec[R_MASS] = mass_kg[k]
        rec[R_SAT_DRIVER] = 1.0 if saturated else 0.0
        at_stop = -1 if x[0] <= 0.0 else (1 if x[0] >= p[P_ZMAX] else 0)
        touched, used, estimate = controlled_interval(t, x, u_held, force_N[k], mass_kg[k], period_s, n_sub, tol_m,
                                                      p, bp, slopes, intercepts, coarse, fine)
        rec[R_CONTACT] = touched if touched != 0 else at_stop
        rec[R_SUBSTEPS] = used
        rec[R_ERR_EST] = estimate
