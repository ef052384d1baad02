"""The safety supervisor: per-cycle checks between the I/O and the controller, and the latched safe state.

Each cycle the runner calls :meth:`Supervisor.check_reading` (before the controller) and
:meth:`Supervisor.limit_command` (after it). A fault latches the safe state: the command becomes
``safe_command_V``, the driver input that gives zero coil voltage (or current), never the last output; it stays
so until :meth:`Supervisor.reset`. The fault is recorded as a :class:`FaultEvent`; the cycle that detects it
already writes the safe command (``safe_state_cycle == cycle``). The watchdog thread and the runner trip the
supervisor through :meth:`Supervisor.trip` (thread-safe).

Checks (kinds of fault): ``nan`` (non-finite reading), ``range`` (gap outside [gap_min_m, gap_max_m]), ``rate``
(|dz/dt| between fresh readings above max_rate_m_per_s), ``stuck`` (see :func:`expected_motion_matrix`: the
reading stays within stuck_tolerance_m of where it was for stuck_cycles cycles although the command over those
cycles should have moved the ball by at least stuck_expected_m; a dither or a quantization limit cycle around a
settled reading is too fast or too small to move the ball, a controller pushing against a sensor that does not
answer is not; a reading within stop_band_m of one of stops_m, the ball resting on the support or held at the
magnet face, is not checked), ``stale`` (more than
stale_max_cycles consecutive cycles without a fresh reading: a new sequence number no older than max_age_s),
``tracking`` (|r - z| above max_tracking_error_m for tracking_cycles cycles), ``i2t`` (the coil's I^2 t above
continuous_current_A^2 exceeds i2t_limit_A2s). A stale cycle inside the allowance is a HOLD: the controller is not
stepped and the previous command is kept (a missing sample), so nothing is computed from stale data.
"""

import math
import threading
from dataclasses import asdict, dataclass

import numpy as np

from maglab.rt.errors import RealTimeError
from maglab.rt.framing import sequence_gap
from maglab.validate import check_int, check_real

OWNER = "SafetyLimits"
FRESH, HOLD, SAFE = 0, 1, 2  # check_reading's verdicts


@dataclass(frozen=True)
class SafetyLimits:
    """The supervisor's thresholds (SI units). See the module docstring for each check."""

    gap_min_m: float
    gap_max_m: float
    command_min_V: float
    command_max_V: float
    safe_command_V: float
    max_slew_V_per_s: float = math.inf
    max_rate_m_per_s: float = 0.5
    stuck_cycles: int = 50
    stuck_tolerance_m: float = 1e-9
    stuck_accel_m_per_s2_per_V: float = 40.0
    stuck_lag_s: float = 0.005
    stuck_expected_m: float = 1e-4
    stops_m: tuple = ()
    stop_band_m: float = 2e-4
    stale_max_cycles: int = 3
    max_age_s: float = math.inf
    max_tracking_error_m: float = math.inf
    tracking_cycles: int = 5
    continuous_current_A: float = math.inf
    i2t_limit_A2s: float = math.inf

    def __post_init__(self):
        for name in ("gap_min_m", "gap_max_m", "command_min_V", "command_max_V", "safe_command_V"):
            check_real(getattr(self, name), name, OWNER, RealTimeError)
        for name in ("max_slew_V_per_s", "max_rate_m_per_s", "max_age_s", "max_tracking_error_m",
                     "continuous_current_A", "i2t_limit_A2s", "stuck_accel_m_per_s2_per_V", "stuck_expected_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0):
                raise RealTimeError(f"The '{name}' parameter of {OWNER} must be a float > 0 (inf allowed). "
                                    f"Got {value!r} instead.")
        check_real(self.stuck_tolerance_m, "stuck_tolerance_m", OWNER, RealTimeError, minimum=0.0)
        check_real(self.stuck_lag_s, "stuck_lag_s", OWNER, RealTimeError, minimum=0.0)
        check_real(self.stop_band_m, "stop_band_m", OWNER, RealTimeError, minimum=0.0)
        if not isinstance(self.stops_m, tuple):
            raise RealTimeError(f"The 'stops_m' parameter of {OWNER} must be a tuple of gaps (m). "
                                f"Got {self.stops_m!r} instead.")
        for j, stop in enumerate(self.stops_m):
            check_real(stop, f"stops_m[{j}]", OWNER, RealTimeError)
        for name in ("stuck_cycles", "stale_max_cycles", "tracking_cycles"):
            check_int(getattr(self, name), name, OWNER, RealTimeError, minimum=1)
        if self.gap_min_m >= self.gap_max_m:
            raise RealTimeError(f"The 'gap_min_m' parameter of {OWNER} must be below gap_max_m = "
                                f"{self.gap_max_m!r}. Got {self.gap_min_m!r} instead.")
        if self.command_min_V >= self.command_max_V:
            raise RealTimeError(f"The 'command_max_V' parameter of {OWNER} must be above command_min_V = "
                                f"{self.command_min_V!r}. Got {self.command_max_V!r} instead.")
        if not self.command_min_V <= self.safe_command_V <= self.command_max_V:
            raise RealTimeError(f"The 'safe_command_V' parameter of {OWNER} must lie in [command_min_V, "
                                f"command_max_V] = [{self.command_min_V!r}, {self.command_max_V!r}]. "
                                f"Got {self.safe_command_V!r} instead.")

    def to_dict(self):
        return {k: (v if not (isinstance(v, float) and math.isinf(v)) else None) for k, v in asdict(self).items()}


def expected_motion_matrix(n, period_s, accel_m_per_s2_per_V, lag_s):
    """The (n, n) matrix M such that ``M @ u`` is the gap motion (m) that the n commands ``u`` (V, oldest first)
    should produce, as far as a constant reading can tell: the commands minus their mean (the equilibrium input
    is not known), through a first-order lag of ``lag_s`` (the coil), times ``accel_m_per_s2_per_V`` (the ball's
    acceleration per volt at the operating point), integrated twice from rest, minus the straight line that
    fits it best (the ball's unknown position and velocity). The plant's own instability is left out, so the
    motion is a lower bound of what an open loop would do."""
    alpha = math.exp(-period_s / lag_s) if lag_s > 0.0 else 0.0
    response = np.zeros(n)      # the position k samples after a unit command held for one sample
    current = velocity = position = 0.0
    for k in range(n):
        response[k] = position
        position += velocity * period_s
        velocity += accel_m_per_s2_per_V * current * period_s
        current = alpha * current + (1.0 - alpha) * (1.0 if k == 0 else 0.0)
    lags = np.arange(n)[:, None] - np.arange(n)[None, :]
    motion = np.where(lags >= 0, response[np.clip(lags, 0, None)], 0.0) @ (np.eye(n) - 1.0 / n)
    trend = np.column_stack([np.ones(n), np.arange(n)])
    return (np.eye(n) - trend @ np.linalg.pinv(trend)) @ motion


@dataclass(frozen=True)
class FaultEvent:
    """A latched fault: its kind, the cycle and time (s since the run started) it was detected, and the cycle
    whose write was the safe command."""

    kind: str
    cycle: int
    time_s: float
    safe_state_cycle: int
    detail: str = ""

    def to_dict(self):
        return asdict(self)


class Supervisor:
    """Per-cycle safety checks and the latched safe state for a loop of period ``period_s``.

    Parameters
    ----------
    limits : SafetyLimits
    period_s : float
        The loop's period (s); the slew limit allows ``max_slew_V_per_s * period_s`` per cycle.
    """

    def __init__(self, limits, period_s):
        if not isinstance(limits, SafetyLimits):
            raise RealTimeError(f"The 'limits' of Supervisor must be SafetyLimits. Got {type(limits).__name__}.")
        self.limits = limits
        self.period_s = check_real(period_s, "period_s", "Supervisor", RealTimeError, minimum=0.0, strict_min=True)
        self._slew_per_cycle = limits.max_slew_V_per_s * self.period_s
        self._motion = expected_motion_matrix(limits.stuck_cycles, self.period_s, limits.stuck_accel_m_per_s2_per_V,
                                              limits.stuck_lag_s)
        self._stuck_every = max(1, limits.stuck_cycles // 4)   # cycles between two evaluations of a stuck run
        self._i2t_floor = limits.continuous_current_A ** 2
        self._lock = threading.Lock()
        self.events = []
        self.start_ns = 0
        self.reset()

    # -- state ---------------------------------------------------------------------------------------------------
    def reset(self, start_ns=None, command_V=None):
        """Clear the latch and the checks' history (an explicit operator action). The slew limit starts from
        ``command_V`` (default: the safe command; a run that starts in flight passes its equilibrium input).
        ``start_ns`` sets the time origin of the event times."""
        if start_ns is not None:
            self.start_ns = int(start_ns)
        self.latched = False
        self.command_V = self.limits.safe_command_V if command_V is None else float(command_V)
        self._last_seq = None
        self._last_gap = math.nan
        self._last_fresh_ns = 0
        self._stale_run = 0
        self._tracking_run = 0
        self._stuck_ref = math.nan
        self._stuck_run = 0
        self._cmd_ring = np.zeros(self.limits.stuck_cycles)   # the last stuck_cycles written commands
        self._cmd_count = self._run_cmd_start = 0
        self.i2t_A2s = 0.0

    def trip(self, kind, cycle, now_ns, detail=""):
        """Latch the safe state for fault ``kind`` at ``cycle`` (thread-safe); the first fault of a latch is
        recorded, later ones while latched too (so nothing is silent). Returns the safe command."""
        with self._lock:
            self.events.append(FaultEvent(kind, int(cycle), (now_ns - self.start_ns) * 1e-9, int(cycle), detail))
            self.latched = True
            self.command_V = self.limits.safe_command_V
        return self.command_V

    # -- per cycle -----------------------------------------------------------------------------------------------
    def check_reading(self, cycle, now_ns, gap_m, seq, stamp_ns, reference_m):
        """Check the reading of ``cycle``: FRESH (use it), HOLD (stale, within the allowance: keep the previous
        command, do not step the controller) or SAFE (latched: write the safe command)."""
        if self.latched:
            return SAFE
        lim = self.limits
        newer = self._last_seq is None or sequence_gap(self._last_seq, seq) >= 0
        fresh = newer and (now_ns - stamp_ns) * 1e-9 <= lim.max_age_s
        if not fresh:
            self._stale_run += 1
            if self._stale_run > lim.stale_max_cycles:
                self.trip("stale", cycle, now_ns, f"{self._stale_run} cycles without a fresh reading")
                return SAFE
            return HOLD
        self._stale_run = 0
        if not math.isfinite(gap_m):
            self.trip("nan", cycle, now_ns, f"reading {gap_m!r}")
            return SAFE
        if not lim.gap_min_m <= gap_m <= lim.gap_max_m:
            self.trip("range", cycle, now_ns, f"gap {gap_m:.6g} m")
            return SAFE
        if self._last_seq is not None:
            dt = (now_ns - self._last_fresh_ns) * 1e-9
            if abs(gap_m - self._last_gap) > lim.max_rate_m_per_s * max(dt, self.period_s):
                self.trip("rate", cycle, now_ns, f"{self._last_gap:.6g} -> {gap_m:.6g} m in {dt:.3g} s")
                return SAFE
        if abs(gap_m - self._stuck_ref) > lim.stuck_tolerance_m or self._stuck_ref != self._stuck_ref or \
                self._on_stop(gap_m):
            self._stuck_ref, self._stuck_run, self._run_cmd_start = gap_m, 0, self._cmd_count
        else:
            self._stuck_run += 1
            window = self._cmd_count - self._run_cmd_start - lim.stuck_cycles
            if self._stuck_run >= lim.stuck_cycles and window >= 0 and window % self._stuck_every == 0:
                expected_m = self._expected_motion_m()
                if expected_m >= lim.stuck_expected_m:
                    self.trip("stuck", cycle, now_ns, f"gap {gap_m:.6g} m for {self._stuck_run} cycles; the "
                              f"command should have moved it {expected_m:.3g} m")
                    return SAFE
        if abs(reference_m - gap_m) > lim.max_tracking_error_m:
            self._tracking_run += 1
            if self._tracking_run >= lim.tracking_cycles:
                self.trip("tracking", cycle, now_ns, f"error {reference_m - gap_m:.6g} m")
                return SAFE
        else:
            self._tracking_run = 0
        self._last_seq, self._last_gap, self._last_fresh_ns = seq, gap_m, now_ns
        return FRESH

    def limit_command(self, cycle, now_ns, requested_V, current_A):
        """The command to write for ``requested_V`` (V): clamped, slew-limited, checked; the safe command when
        latched or when ``requested_V`` is not finite (fault ``command``) or the coil's I^2 t trips (``i2t``).
        ``current_A`` is the coil current measured (or estimated) this cycle."""
        lim = self.limits
        if not self.latched and current_A == current_A:
            self.i2t_A2s = max(0.0, self.i2t_A2s + (current_A * current_A - self._i2t_floor) * self.period_s)
            if self.i2t_A2s > lim.i2t_limit_A2s:
                self.trip("i2t", cycle, now_ns, f"I2t above continuous: {self.i2t_A2s:.4g} A2s")
        if not self.latched and not math.isfinite(requested_V):
            self.trip("command", cycle, now_ns, f"controller output {requested_V!r}")
        if self.latched:
            return self.limits.safe_command_V
        u = lim.command_min_V if requested_V < lim.command_min_V else (
            lim.command_max_V if requested_V > lim.command_max_V else requested_V)
        previous = self.command_V
        if u > previous + self._slew_per_cycle:
            u = previous + self._slew_per_cycle
        elif u < previous - self._slew_per_cycle:
            u = previous - self._slew_per_cycle
        self.command_V = u
        self._cmd_ring[self._cmd_count % self._cmd_ring.size] = u
        self._cmd_count += 1
        return u

    def _on_stop(self, gap_m):
        for stop in self.limits.stops_m:
            if abs(gap_m - stop) <= self.limits.stop_band_m:
                return True
        return False

    def _expected_motion_m(self):
        """The peak-to-peak motion (m) the last stuck_cycles commands should have produced."""
        ring, motion = self._cmd_ring, self._motion
        i = self._cmd_count % ring.size   # the oldest command's slot
        path = motion[:, :ring.size - i] @ ring[i:] + motion[:, ring.size - i:] @ ring[:i]
        return float(path.max() - path.min())

    def hold_command(self):
        """The command to write on a HOLD cycle: the previous one (or the safe command when latched)."""
        return self.limits.safe_command_V if self.latched else self.command_V
