"""Clocks for the real-time loop: integer nanoseconds on a monotonic time base, and absolute-deadline sleeps.

:class:`MonotonicClock` is the real one (``time.monotonic_ns``; sleep until shortly before the deadline, then spin).
:class:`FakeClock` is driven by the caller: ``sleep_until`` jumps to the deadline, ``advance`` injects a stall,
so the loop and the supervisor are tested cycle by cycle without wall-clock time.
"""

import ctypes
import ctypes.util
import time

DEFAULT_SPIN_NS = 300_000  # the last 300 us before a deadline are spent spinning, not sleeping
PR_SET_TIMERSLACK, PR_GET_TIMERSLACK = 29, 30


def timer_slack_ns():
    """The calling thread's timer slack (ns): how late the kernel may end its sleeps (default 50 us)."""
    return ctypes.CDLL(ctypes.util.find_library("c")).prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)


def set_timer_slack_ns(slack_ns):
    """Set the calling thread's timer slack (ns); True when the kernel accepted it."""
    return ctypes.CDLL(ctypes.util.find_library("c")).prctl(PR_SET_TIMERSLACK, int(slack_ns), 0, 0, 0) == 0


class MonotonicClock:
    """The system's monotonic clock (CLOCK_MONOTONIC), integer ns.

    Parameters
    ----------
    spin_ns : int
        Sleep until ``deadline - spin_ns``, then spin on the clock until the deadline.
    """

    simulated = False

    def __init__(self, spin_ns=DEFAULT_SPIN_NS):
        self.spin_ns = int(spin_ns)

    def now_ns(self):
        """The current time (ns)."""
        return time.monotonic_ns()

    def sleep_until(self, deadline_ns):
        """Return at or just after ``deadline_ns`` (ns, this clock's time base); at once if it has passed."""
        remaining = deadline_ns - time.monotonic_ns() - self.spin_ns
        if remaining > 0:
            time.sleep(remaining * 1e-9)
        while time.monotonic_ns() < deadline_ns:
            pass


class FakeClock:
    """A step-driven clock for tests: time moves only through ``sleep_until`` and ``advance``.

    Parameters
    ----------
    start_ns : int
        The initial time (ns).
    """

    simulated = True

    def __init__(self, start_ns=0):
        self._t = int(start_ns)

    def now_ns(self):
        """The current fake time (ns)."""
        return self._t

    def sleep_until(self, deadline_ns):
        """Jump to ``deadline_ns`` if it lies ahead."""
        if deadline_ns > self._t:
            self._t = int(deadline_ns)

    def advance(self, duration_ns):
        """Move the time forward by ``duration_ns`` (an execution time or an injected stall)."""
        self._t += int(duration_ns)
