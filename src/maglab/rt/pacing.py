"""Pacing the host's deadlines by the samples it reads: a second-order phase-locked loop.

The loop's deadlines are meant to fall ``phase_ns`` after the instant each sample was taken (HOST_PHASE of a
period, :mod:`maglab.rt.backends`). A board that samples on its own timer (a microcontroller's crystal or ceramic
resonator, off by 20-5,000 ppm) drifts away from the host's clock: 50 ppm moves a 10 ms period by a whole period
in 200 s, and a host on a fixed schedule would then read each sample a period late or twice. The lock measures,
at each new sample, how far the deadline sits from its intended phase (wrapped into one period, so the previous
sample read before the next one arrived gives the same answer) and moves the schedule by

    shift_k+1 = shift_k + rate_k+1 - KP e_k,    rate_k+1 = rate_k - KI e_k   (ns, per cycle),

a double pole at POLE: the phase error of a constant clock-rate error goes to zero (type 2) in about
SETTLE_CYCLES cycles. The clock rate it reports is the least-squares slope of the schedule's offset over the
cycles observed from then on (the rate state itself wanders with the stamps' jitter). With samples stamped on the host's own clock on a fixed grid (the dry twin, the emulator) the error is
exactly zero and the schedule never moves.
"""

POLE = 0.95                      # the closed loop's double pole (per cycle)
KP = 1.0 - POLE * POLE           # proportional gain on the phase error (1)
KI = (1.0 - POLE) ** 2           # integral gain: the clock-rate estimate's update (1 per cycle)
MAX_RATE = 0.02                  # the largest clock-rate error followed, a fraction of the period (2 %)
SETTLE_CYCLES = 300              # cycles after which the lock has settled (to the stamps' rounding)


class PhaseLock:
    """The schedule's offset from a fixed grid of ``period_ns`` (ns), locked to deadlines ``phase_ns`` after the
    samples' stamps (ns, host clock)."""

    def __init__(self, period_ns, phase_ns):
        self.period_ns = int(period_ns)
        self.phase_ns = int(phase_ns)
        self._shift_ns = 0.0   # the offset at cycle self._cycle
        self._rate_ns = 0.0    # the offset's change per cycle: the sample clock's rate error times the period
        self._cycle = 0
        self._max_rate_ns = MAX_RATE * self.period_ns
        self._fit = [0.0] * 5  # sums over the observations after SETTLE_CYCLES: n, x, x^2, y, x y (x = cycle - SETTLE)

    def deadline_ns(self, start_ns, cycle):
        """Cycle ``cycle``'s deadline (ns, an int): the grid ``start_ns + cycle period_ns`` moved by the offset."""
        return start_ns + cycle * self.period_ns + round(self._shift_ns + self._rate_ns * (cycle - self._cycle))

    def observe(self, cycle, deadline_ns, stamp_ns):
        """Cycle ``cycle`` (deadline ``deadline_ns``) read a new sample stamped ``stamp_ns``; returns the phase
        error (ns: positive when the deadline falls later after the sample than meant)."""
        half = self.period_ns // 2
        error = (deadline_ns - stamp_ns - self.phase_ns + half) % self.period_ns - half
        shift = self._shift_ns + self._rate_ns * (cycle - self._cycle)
        self._rate_ns = min(self._max_rate_ns, max(-self._max_rate_ns, self._rate_ns - KI * error))
        self._shift_ns = shift - KP * error
        self._cycle = cycle
        if cycle >= SETTLE_CYCLES:
            x, y, fit = cycle - SETTLE_CYCLES, self._shift_ns, self._fit
            fit[0] += 1.0
            fit[1] += x
            fit[2] += x * x
            fit[3] += y
            fit[4] += x * y
        return error

    @property
    def clock_ppm(self):
        """The samples' clock rate error against the host's (ppm; positive: the samples come further apart): the
        slope of the schedule's offset since the lock settled, else (a short run) the lock's rate state."""
        n, x, xx, y, xy = self._fit
        spread = n * xx - x * x
        rate = (n * xy - x * y) / spread if n >= 2 and spread > 0.0 else self._rate_ns
        return rate / self.period_ns * 1e6
