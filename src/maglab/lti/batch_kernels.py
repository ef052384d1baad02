"""The compiled kernels of the batch evaluator (numba, ``cache=True``): modal step responses with refined
crossings and peaks, and frequency responses of J, C, S and T on per-row log grids (see :mod:`maglab.lti.batch`).

The three row kernels spread their rows over threads (``prange``); each row is one call of a serial compiled
function, so a row's numbers do not depend on the threads (nor on the other rows)."""

import numpy as np
from numba import njit, prange

_ENVELOPE_TOL = 1e-3          # the time grid ends where the modal envelope is below this fraction of |y_final|
_PEAK_TAIL_TOL = 2e-6         # ... and, to find small late overshoots, this (maglab.lti.step's tail: 1e-4 of 2 %)
_POINTS_PER_DECADE = 20
_SAMPLES_PER_PERIOD = 20
_OVERSHOOT_FLOOR_PCT = 1e-9  # overshoots at or below this count as 0 (as maglab.lti.step_metrics)


@njit(cache=True)
def _y(p, c, final, t):
    """``final + sum_i Re(c_i exp(p_i t))``, with the roundings of the complex products: terms with ``c_i = 0``
    (padding) add nothing and real modes ``p_i`` need a real exponential only."""
    acc = final
    for i in range(p.size):
        cr, ci, w = c[i].real, c[i].imag, p[i].imag
        if cr == 0.0 and ci == 0.0:
            continue
        r = np.exp(p[i].real * t)
        acc += cr * r if w == 0.0 else cr * (r * np.cos(w * t)) - ci * (r * np.sin(w * t))
    return acc


@njit(cache=True)
def _response(p, c, final, scale, tol):
    """(t, y): the step response on a time grid ending where the envelope sum |c_i| exp(Re p_i t) is below
    ``tol * scale``: a uniform grid with ``_SAMPLES_PER_PERIOD`` samples per period of every long-lived
    significant mode, plus a log grid from 1/20 of the fastest time constant resolving the short-lived ones
    (significant: above 0.2 % of ``scale``)."""
    target, t_end, slowest, fast = tol * scale, 0.0, np.inf, 0.0
    for i in range(p.size):
        slowest, fast = min(slowest, -p[i].real), max(fast, abs(p[i]))
    for _ in range(60):  # Newton on log(envelope/target): convex and decreasing, so it converges monotonically
        total, slope = 0.0, 0.0
        for i in range(p.size):
            e = abs(c[i]) * np.exp(p[i].real * t_end)
            total += e
            slope += e * p[i].real
        if total <= target * (1 + 1e-9):
            break
        t_end = max(t_end - (np.log(total) - np.log(target)) * total / slope, 0.0)
    t_end = max(t_end, 3.0 / slowest)
    n_u, n_d = 48.0, 8.0
    for i in range(p.size):
        amp = abs(c[i])
        if amp <= 2e-3 * scale:
            continue
        life = min(np.log(amp / (2e-3 * scale)) / -p[i].real, t_end)
        cycles = life * abs(p[i].imag) / (2 * np.pi)
        if life >= 0.25 * t_end:
            n_u = max(n_u, _SAMPLES_PER_PERIOD * cycles * t_end / life)
        else:
            n_d = max(n_d, 2.3 * _SAMPLES_PER_PERIOD * cycles)
    n_u, n_d = int(np.ceil(min(n_u, 4096.0))), int(np.ceil(min(n_d, 512.0)))
    decades = int(np.ceil(min(max(np.log10(t_end * fast * 20.0), 1.0), 12.0)))
    n_l, step = decades * n_d, t_end / n_u
    t, y, uniform = np.empty(n_u + 1 + n_l), np.empty(n_u + 1 + n_l), np.empty(n_u + 1, dtype=np.int64)
    i = j = 0
    t_l = t_end * 10.0 ** (j / n_d - decades)
    for k in range(t.size):  # merge the uniform part (its samples after the loop) with the log part
        if j >= n_l or (i <= n_u and i * step <= t_l):
            t[k], y[k], uniform[i] = i * step, final, k
            i += 1
        else:
            t[k], y[k] = t_l, _y(p, c, final, t_l)
            j += 1
            t_l = t_end * 10.0 ** (j / n_d - decades)
    for m in range(p.size):  # the uniform part by the recurrence exp(p (t + dt)) = exp(p t) exp(p dt)
        if c[m].real == 0.0 and c[m].imag == 0.0:
            continue
        if p[m].imag == 0.0:  # the real part of the complex recurrence, by itself (same roundings)
            z_real, w_real = np.exp(p[m].real * step), c[m].real
            for k in range(n_u + 1):
                y[uniform[k]] += w_real
                w_real *= z_real
            continue
        z, w = np.exp(p[m] * step), c[m]
        for k in range(n_u + 1):
            y[uniform[k]] += w.real
            w *= z
    return t, y


@njit(cache=True)
def _value(x, args):
    """The functions the kernels search, selected by ``kind`` in ``args = (a0, a1, a2, a3, f0, kind, f1, f2)``.

    Time (x = t; a0, a1 = poles, coefficients; f0 = final value, f1 = sign, f2 = level): kind 0 ``|y - final| -
    level``, 1 ``sign y - level``, 2 ``|y| - level``. Frequency (x = log w; a0..a3 = numerator, denominator of the
    given system, plant numerator, denominator; f0 = 1 when the given system is the loop J): kind 10 ``log |J|``,
    11 ``Im J / |J|``, 12 ``|S|``, 13 ``|T|``, 14 ``|C|``.
    """
    a0, a1, a2, a3, f0, kind, f1, f2 = args
    if kind < 10:
        y = _y(a0, a1, f0, x)
        if kind == 0:
            return abs(y - f0) - f2
        return (f1 * y if kind == 1 else abs(y)) - f2
    j, c = _loop_controller(x, a0, a1, a2, a3, f0 > 0.5)
    if kind == 10:
        return np.log(_abs(j))
    if kind == 11:
        return j.imag / _abs(j)
    if kind == 12:
        return 1.0 / _abs(1.0 + j)
    return _abs(j) / _abs(1.0 + j) if kind == 13 else _abs(c)


@njit(cache=True)
def _root(args, lo, hi):
    """Root of ``_value(x, args)`` in [lo, hi] (values of other signs at the ends) by the Illinois method."""
    return _root_from(args, lo, _value(lo, args), hi, _value(hi, args))


@njit(cache=True)
def _root_from(args, lo, f_lo, hi, f_hi):
    """:func:`_root` given the values ``f_lo``, ``f_hi`` at the ends (no point is evaluated twice: the last
    interpolate, inside a bracket already down to 1e-15 relative, is returned without its value)."""
    x, side = 0.5 * (lo + hi), 0
    for _ in range(100):
        x = 0.5 * (lo + hi) if f_hi == f_lo else (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if not min(lo, hi) <= x <= max(lo, hi):
            x = 0.5 * (lo + hi)
        if abs(hi - lo) <= 1e-15 * max(abs(hi), abs(lo)):
            break
        f_x = _value(x, args)
        if f_x == 0.0:
            break
        if (f_x > 0) == (f_lo > 0):
            lo, f_lo = x, f_x
            if side == 1:
                f_hi *= 0.5
            side = 1
        else:
            hi, f_hi = x, f_x
            if side == -1:
                f_lo *= 0.5
            side = -1
    return x


@njit(cache=True)
def _brent(args, a, b, x, fx, tol):
    """(x, value) of the maximum of ``_value(., args)`` on [a, b] to ``|b - a| <= tol``, from the point x inside
    (value fx there): Brent's bounded search (parabolic steps, golden-section ones when those do not shrink the
    bracket fast enough; Brent 1973, as scipy.optimize.fminbound). The value is the largest one evaluated."""
    golden = 0.5 * (3.0 - np.sqrt(5.0))
    fx = -fx  # minimise the negated function
    w, v, fw, fv, d, e = x, x, fx, fx, 0.0, 0.0
    for _ in range(200):
        middle, tol1 = 0.5 * (a + b), 0.25 * tol + 2.2e-16 * abs(x)
        if max(x - a, b - x) <= 2.0 * tol1:
            break
        parabolic = False
        if abs(e) > tol1:  # try the parabola through x, w, v
            r, q = (x - w) * (fx - fv), (x - v) * (fx - fw)
            p, q = (x - v) * q - (x - w) * r, 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q, r, e = abs(q), e, d
            if abs(p) < abs(0.5 * q * r) and q * (a - x) < p < q * (b - x):
                d, parabolic = p / q, True
                if x + d - a < 2.0 * tol1 or b - x - d < 2.0 * tol1:
                    d = tol1 if x < middle else -tol1
        if not parabolic:
            e = b - x if x < middle else a - x
            d = golden * e
        u = x + (d if abs(d) >= tol1 else (tol1 if d > 0 else -tol1))
        fu = -_value(u, args)
        if fu <= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    return x, -fx


@njit(cache=True)
def _peak(args, grid, values, tol):
    """(x, value) of the largest sample of ``values`` on ``grid``, refined between the sample's neighbours."""
    at = np.argmax(values)
    if at == 0 or at == grid.size - 1:
        return grid[at], values[at]
    x, v = _brent(args, grid[at - 1], grid[at + 1], grid[at], values[at], tol)
    return (x, v) if v > values[at] else (grid[at], values[at])


@njit(cache=True, parallel=True)
def step_kernel(poles, coef, finals, out):
    """Per row: settling 2 %, settling 5 %, rise time, overshoot %, peak time, peak value (see docs/architecture)."""
    for r in prange(poles.shape[0]):
        _step_row(poles[r], coef[r], finals[r], out[r])


@njit(cache=True)
def _step_row(p, c, final, out):
    """:func:`step_kernel`'s row: modes ``p``, coefficients ``c``, final value ``final``, into ``out`` (6,)."""
    none = np.zeros(0, dtype=np.complex128)
    mag, sign = abs(final), 1.0 if final > 0 else -1.0
    t, y = _response(p, c, final, mag, _ENVELOPE_TOL)
    for b, band in enumerate((0.02, 0.05)):
        level = band * mag
        args = (p, c, none, none, final, 0, sign, level)
        last = -1
        for k in range(t.size - 1, -1, -1):
            if abs(y[k] - final) > level:
                last = k
                break
        if last == t.size - 1:
            out[b] = np.nan
            continue
        lo, hi = (t[last], t[last + 1]) if last >= 0 else (0.0, 0.0)
        f_lo, f_hi = (abs(y[last] - final) - level, abs(y[last + 1] - final) - level) if last >= 0 else (0.0, 0.0)
        for k in range(max(last + 1, 1), t.size - 1):  # excursions out of the band between two samples
            e0, e1, e2 = abs(y[k - 1] - final), abs(y[k] - final), abs(y[k + 1] - final)
            if e1 >= e0 and e1 >= e2 and e1 > 0.9 * band * mag:  # samples see >= 98.8 % of a peak
                x, v = _brent(args, t[k - 1], t[k + 1], t[k], e1 - level, 1e-10 * t[k + 1])
                if v > 0:
                    lo, hi, f_lo, f_hi = x, t[k + 1], v, e2 - level
        out[b] = _root_from(args, lo, f_lo, hi, f_hi) if hi > 0 else 0.0
    crossing = np.empty(2)
    for j, fraction in enumerate((0.1, 0.9)):
        crossing[j] = np.nan
        level = fraction * mag
        for k in range(t.size):
            if sign * y[k] >= level:
                crossing[j] = 0.0 if k == 0 else _root_from((p, c, none, none, final, 1, sign, level), t[k - 1],
                                                            sign * y[k - 1] - level, t[k], sign * y[k] - level)
                break
    out[2] = crossing[1] - crossing[0]
    args = (p, c, none, none, final, 1, sign, 0.0)
    y *= sign  # y is no longer needed as is
    t_peak, y_peak = _peak(args, t, y, 1e-10 * t[-1])
    if y_peak - mag < _ENVELOPE_TOL * mag:  # a small overshoot may come after the grid's end
        t_long, y_long = _response(p, c, final, mag, _PEAK_TAIL_TOL)
        y_long *= sign
        t_late, y_late = _peak(args, t_long, y_long, 1e-10 * t_long[-1])
        if y_late > y_peak:
            t_peak, y_peak = t_late, y_late
    overshoot = 100.0 * (y_peak - mag) / mag
    if overshoot > _OVERSHOOT_FLOOR_PCT:
        out[3], out[4], out[5] = overshoot, t_peak, sign * y_peak
    else:
        out[3], out[4], out[5] = 0.0, np.nan, final


@njit(cache=True, parallel=True)
def abs_peak_kernel(poles, coef, finals, directs, out):
    """Per row: max |y(t)| over t >= 0 (including y(0+) and y(inf))."""
    for r in prange(poles.shape[0]):
        out[r] = _abs_peak_row(poles[r], coef[r], finals[r], directs[r])


@njit(cache=True)
def _abs_peak_row(p, c, final, direct):
    """:func:`abs_peak_kernel`'s row."""
    none = np.zeros(0, dtype=np.complex128)
    limit = max(abs(final), abs(direct))
    t, y = _response(p, c, final, max(limit, np.sum(np.abs(c))), _ENVELOPE_TOL)
    for k in range(y.size):
        y[k] = abs(y[k])
    return max(_peak((p, c, none, none, final, 2, 1.0, 0.0), t, y, 1e-10 * t[-1])[1], limit)


@njit(cache=True)
def _horner_jw(coef, w):
    """The polynomial ``coef`` (real values, stored complex) at s = jw by Horner's rule in real arithmetic: the
    same roundings as the complex ``acc * s + a`` (whose products with the zero parts are exact), fewer operations."""
    re, im = 0.0, 0.0
    for a in coef:
        re, im = a.real - im * w, re * w
    return complex(re, im)


@njit(cache=True)
def _loop_controller_jw(w, num, den, pn, pd, loop_given):
    """(J, C) at s = jw: num/den is J when ``loop_given`` (then C = J/P), else C (then J = C P)."""
    n, d, plant_n, plant_d = _horner_jw(num, w), _horner_jw(den, w), _horner_jw(pn, w), _horner_jw(pd, w)
    if loop_given:
        return _div(n, d), _div(n * plant_d, d * plant_n)
    return _div(n * plant_n, d * plant_d), _div(n, d)


@njit(cache=True)
def _div(a, b):
    """a / b by the textbook formula (numba's division guards against overflow with branches and three
    divisions), falling back to it where a product could overflow or underflow."""
    b2 = b.real * b.real + b.imag * b.imag
    if not (1e-280 < b2 < 1e280 and abs(a.real) < 1e140 and abs(a.imag) < 1e140):
        return a / b
    q = 1.0 / b2
    return complex((a.real * b.real + a.imag * b.imag) * q, (a.imag * b.real - a.real * b.imag) * q)


@njit(cache=True)
def _abs(z):
    """|z| as sqrt(re^2 + im^2) (faster than hypot), hypot where the squares could overflow or underflow."""
    z2 = z.real * z.real + z.imag * z.imag
    return np.sqrt(z2) if 1e-280 < z2 < 1e280 else abs(z)


@njit(cache=True)
def _loop_controller(x, num, den, pn, pd, loop_given):
    """(J, C) at w = exp(x)."""
    return _loop_controller_jw(np.exp(x), num, den, pn, pd, loop_given)


@njit(cache=True, parallel=True)
def frequency_kernel(num, den, pn, pd, loop_given, log_lo, log_hi, out):
    """Per row: PM (smallest in magnitude), its w_c, nearest lower/upper gain margins of the interior phase
    crossings, and the sampled-then-refined peaks of |S|, |T|, |C| (the w = 0 and w -> inf limits are added later)."""
    for r in prange(num.shape[0]):
        _frequency_row(r, num, den, pn, pd, loop_given, log_lo, log_hi, out)


@njit(cache=True)
def _frequency_row(r, num, den, pn, pd, loop_given, log_lo, log_hi, out):
    """:func:`frequency_kernel`'s row ``r``."""
    given_flag = 1.0 if loop_given else 0.0
    n = int(np.ceil(_POINTS_PER_DECADE * (log_hi[r] - log_lo[r]) / np.log(10.0))) + 1
    x = np.linspace(log_lo[r], log_hi[r], n)
    vals, real = np.empty((5, n)), np.empty(n)
    w, ratio = np.exp(log_lo[r]), np.exp(x[1] - x[0])
    for k in range(n):  # vals: |J| - 1, Im J, |S|, |T|, |C|
        j, c = _loop_controller_jw(w, num[r], den[r], pn, pd, loop_given)
        w *= ratio
        mag = _abs(j)
        vals[0, k], vals[1, k], vals[2, k] = mag - 1.0, j.imag, 1.0 / _abs(1.0 + j)
        vals[3, k], vals[4, k], real[k] = mag * vals[2, k], _abs(c), j.real
    pm, wc, lower, upper = np.nan, np.nan, -np.inf, np.inf
    for k in range(n - 1):
        a, b = vals[0, k], vals[0, k + 1]
        if np.isfinite(a) and np.isfinite(b) and (a > 0) != (b > 0):
            xc = _root((num[r], den[r], pn, pd, given_flag, 10, 0.0, 0.0), x[k], x[k + 1])
            j = _loop_controller(xc, num[r], den[r], pn, pd, loop_given)[0]
            margin = np.degrees(np.angle(-j))
            if np.isnan(pm) or abs(margin) < abs(pm):
                pm, wc = margin, np.exp(xc)
        if (vals[1, k] > 0) != (vals[1, k + 1] > 0) and (real[k] < 0 or real[k + 1] < 0):
            xp = _root((num[r], den[r], pn, pd, given_flag, 11, 0.0, 0.0), x[k], x[k + 1])
            j = _loop_controller(xp, num[r], den[r], pn, pd, loop_given)[0]
            if j.real < 0:
                g = -20.0 * np.log10(abs(j))
                if g < 0:
                    lower = max(lower, g)
                else:
                    upper = min(upper, g)
    out[r, 0], out[r, 1], out[r, 2], out[r, 3] = pm, wc, lower, upper
    for kind in range(2, 5):
        out[r, 2 + kind] = _peak((num[r], den[r], pn, pd, given_flag, 10 + kind, 0.0, 0.0), x, vals[kind], 1e-7)[1]
