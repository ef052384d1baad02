"""The real-time loop: absolute deadlines, read -> check -> compute -> clamp -> write -> log, timing statistics,
the overrun policy and the deadline watchdog.

Deadlines are ``start_ns + k * period_ns`` on the clock (integer ns), moved by a phase-locked loop that keeps
them HOST_PHASE of a period after the instants of the samples read (:mod:`maglab.rt.pacing`: a board sampling on
its own crystal drifts from the host's clock); the loop sleeps to each, then spins (see
:class:`maglab.rt.clock.MonotonicClock`). Overrun policy: a cycle that ends after the next deadline is an overrun;
the loop then goes to the next deadline still ahead (no burst of catch-up cycles) and counts the skipped ones as
missed; ``overrun_consecutive`` overruns in a row, or ``overrun_per_second`` within one second, trip the
supervisor (fault ``overrun``). During the loop the garbage collector is frozen and disabled, and the other
Python threads are kept out of the loop's critical window (the spin before a deadline and the cycle's work): a
real-time run's log writer is another process (:class:`maglab.rt.log.RunLog`), a writer thread is kicked right
after a cycle's work, the watchdog wakes inside the loop's sleep, and the interpreter's switch interval is longer
than that window (:func:`loop_switch_interval_s`), so a thread that wakes inside it waits for the loop's sleep
instead of forcing a GIL hand-over (which costs the loop a wake-up, 0.1-1 ms on this VM). The loop thread's timer
slack is 1 ns (precise sleeps).
The deadline watchdog (a thread on real clocks, a hook called on the dry twin's ticks on the fake clock) forces
the safe state if no cycle completes for ``watchdog_timeout_s``; the thread sleeps until that timeout after the
last completed cycle plus a quarter period (inside the loop's sleep), so a live loop wakes it once per timeout.
A stop request (:meth:`Loop.request_stop`, from the SIGINT/SIGTERM handlers of :func:`stop_on_signals`) latches
the safe state (event ``signal``) at the next cycle, which is logged like any other; then the loop ends and the
log is flushed.
"""

import ctypes
import ctypes.util
import gc
import math
import os
import resource
import signal
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from maglab.rt.backends import HOST_PHASE
from maglab.rt.clock import set_timer_slack_ns, timer_slack_ns
from maglab.rt.errors import RealTimeError
from maglab.rt.faults import WINDOW_DEFAULT_S, value_or_default
from maglab.rt.idle_poll import apply_halt_poll, read_halt_poll_ns, write_halt_poll_ns
from maglab.rt.log import COLUMN
from maglab.rt.pacing import PhaseLock
from maglab.rt.supervisor import FRESH, HOLD
from maglab.sim.sensors import curve_gap_m
from maglab.validate import check_int, check_real

MCL_CURRENT, MCL_FUTURE = 1, 2
MAX_HALT_POLL_US = 100_000.0   # an idle vCPU polls at most 0.1 s before it halts
SPIN_MIN_US, SPIN_PERIOD_FRACTION = 300.0, 0.1   # the default spin: max(300 us, a tenth of the period)
WATCHDOG_PHASE = 0.25   # the watchdog checks this fraction of a period after the timeout (in the loop's sleep)


def loop_switch_interval_s(options):
    """The interpreter's switch interval during the loop (s): twice the spin plus a period's tenth, at least 1 ms,
    so another thread waiting for the GIL does not force it away inside the loop's critical window."""
    return max(1e-3, 2.0 * options.spin_us * 1e-6 + 0.1 * options.period_s)


@dataclass(frozen=True)
class RunOptions:
    """How the loop runs. ``watchdog_timeout_s`` None: max(5 periods, 10 ms). ``spin_us``: the real clock spins
    this long before each deadline (after sleeping); None: max(300 us, a tenth of the period), since the wake-up
    after a long sleep is later on a VM (at 100 Hz a 300 us spin left p99 lateness at 80 us, 1 ms at 14 us).
    ``fifo_priority`` None: normal scheduling; ``cpu`` None: no affinity; ``lock_memory``:
    mlockall(MCL_CURRENT | MCL_FUTURE); ``halt_poll_us``: the guest's idle polling during the run
    (:mod:`maglab.rt.idle_poll`; None: the machine's setting)."""

    period_s: float
    n_cycles: int
    warmup_cycles: int = 100
    overrun_consecutive: int = 5
    overrun_per_second: int = 20
    watchdog_timeout_s: float | None = None
    spin_us: float | None = None
    fifo_priority: int | None = None
    cpu: int | None = None
    lock_memory: bool = False
    halt_poll_us: float | None = None
    host_faults: tuple = ()

    def __post_init__(self):
        check_real(self.period_s, "period_s", "RunOptions", RealTimeError, minimum=1e-5)
        check_int(self.n_cycles, "n_cycles", "RunOptions", RealTimeError, minimum=1)
        check_int(self.warmup_cycles, "warmup_cycles", "RunOptions", RealTimeError, minimum=0)
        check_int(self.overrun_consecutive, "overrun_consecutive", "RunOptions", RealTimeError, minimum=1)
        check_int(self.overrun_per_second, "overrun_per_second", "RunOptions", RealTimeError, minimum=1)
        if self.spin_us is None:
            object.__setattr__(self, "spin_us", max(SPIN_MIN_US, SPIN_PERIOD_FRACTION * self.period_s * 1e6))
        check_real(self.spin_us, "spin_us", "RunOptions", RealTimeError, minimum=0.0)
        if self.halt_poll_us is not None:
            check_real(self.halt_poll_us, "halt_poll_us", "RunOptions", RealTimeError, minimum=0.0,
                       maximum=MAX_HALT_POLL_US)
        if self.watchdog_timeout_s is not None:
            check_real(self.watchdog_timeout_s, "watchdog_timeout_s", "RunOptions", RealTimeError,
                       minimum=self.period_s, strict_min=True)

    @property
    def watchdog_s(self):
        return self.watchdog_timeout_s if self.watchdog_timeout_s is not None else max(5 * self.period_s, 0.01)


@dataclass
class ControlLaw:
    """What the loop computes: u = u0 + C(z)[r_k - z_measured], z_measured from the sensor's calibration."""

    runner: object            # maglab.discrete.DifferenceEquationRunner
    reference_m: np.ndarray   # per cycle; the last value holds after the end
    u0_V: float
    curve: tuple              # (breakpoints_m, slopes, intercepts); identity for a sensor reading metres

    def measured_gap_m(self, sensor):
        return curve_gap_m(sensor, self.curve[0], self.curve[1], self.curve[2])


@dataclass
class LoopResult:
    """Per-cycle timing of the executed cycles and the loop's counters."""

    period_s: float
    deadline_ns: np.ndarray   # deadline of each executed cycle, relative to the start
    wake_ns: np.ndarray
    done_ns: np.ndarray
    executed: int
    overruns: int
    missed_cycles: int
    warmup_cycles: int
    scheduling: str
    cycles_held: int
    safe_state: bool
    faults: list = field(default_factory=list)
    stopped_by: str | None = None
    overruns_after_warmup: int = 0
    missed_after_warmup: int = 0
    voluntary_switches: int = 0     # the loop thread's context switches during the loop: it blocked (sleep, GIL)
    involuntary_switches: int = 0   # ... it was preempted (other processes' load)
    sample_clock_ppm: float = 0.0   # the samples' clock rate against the host's, as the pacing lock followed it


def _libc():
    return ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)


def saved_scheduling():
    """(policy, priority, CPU set, timer slack ns) of the calling thread and the guest's halt polling (ns, None if
    not a haltpoll guest), for :func:`restore_scheduling`."""
    return (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0),
            timer_slack_ns(), read_halt_poll_ns())


def restore_scheduling(saved, options):
    """Undo :func:`apply_scheduling` after the loop (the run's analysis must not run under SCHED_FIFO)."""
    policy, priority, cpus, slack, halt_poll_ns = saved
    if options.halt_poll_us is not None and halt_poll_ns is not None:
        write_halt_poll_ns(halt_poll_ns)   # a refused setting is refused again: nothing changes
    if slack > 0:
        set_timer_slack_ns(slack)
    try:
        os.sched_setscheduler(0, policy, os.sched_param(priority))
        os.sched_setaffinity(0, cpus)
    except OSError:
        pass  # nothing was changed, or the old setting is no longer permitted: keep the current one
    if options.lock_memory:
        _libc().munlockall()


def apply_scheduling(options):
    """Apply the requested SCHED_FIFO / affinity / mlockall / guest halt polling; a sentence saying what holds and
    what was refused."""
    parts = []
    if options.fifo_priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(options.fifo_priority))
            parts.append(f"SCHED_FIFO priority {options.fifo_priority}")
        except (OSError, AttributeError) as error:
            parts.append(f"SCHED_OTHER (SCHED_FIFO {options.fifo_priority} refused: {error})")
    else:
        parts.append("SCHED_OTHER (SCHED_FIFO not requested)")
    if options.cpu is not None:
        try:
            os.sched_setaffinity(0, {options.cpu})
            parts.append(f"pinned to CPU {options.cpu}")
        except (OSError, AttributeError, ValueError) as error:
            parts.append(f"no CPU affinity (CPU {options.cpu} refused: {error})")
    else:
        parts.append("no CPU affinity")
    libc = _libc()
    if options.lock_memory:
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            parts.append("memory locked (mlockall)")
        else:
            parts.append(f"memory not locked (mlockall refused: {os.strerror(ctypes.get_errno())})")
    else:
        parts.append("memory not locked")
    parts.append("timer slack 1 ns" if set_timer_slack_ns(1) else "default timer slack (1 ns refused)")
    _, halt_poll = apply_halt_poll(options.halt_poll_us)
    if halt_poll:
        parts.append(halt_poll)
    parts.append(f"spin {options.spin_us:g} us, switch interval {loop_switch_interval_s(options) * 1e3:g} ms, "
                 "watchdog woken in the loop's sleep, gc frozen and disabled in the loop")
    return ", ".join(parts)


class Watchdog:
    """Forces the safe state when no cycle has completed for ``timeout_ns``. :meth:`check` is called by a thread
    (real clock) or by the dry twin before each of its ticks (fake clock)."""

    def __init__(self, loop, timeout_ns, phase_ns=0):
        self.loop = loop
        self.timeout_ns = timeout_ns
        self.phase_ns = phase_ns
        self._stop = threading.Event()
        self._thread = None

    def check(self, now_ns):
        loop = self.loop
        silent_ns = now_ns - loop.heartbeat_ns   # read once: the loop may complete a cycle while the lock is awaited
        if loop.running and not loop.supervisor.latched and silent_ns > self.timeout_ns:
            with loop.write_lock:
                loop.supervisor.trip("watchdog", loop.cycle, now_ns, f"no cycle completed for {silent_ns * 1e-6:.3g} ms")
                loop.backend.write(loop.supervisor.limits.safe_command_V, loop.cycle, now_ns)

    def start(self, clock, cpus=None):
        """Start the thread (on ``cpus`` when given: off the loop's CPU). It sleeps until ``timeout + phase``
        after the last completed cycle, checks, and sleeps again."""
        def watch():
            if cpus:
                os.sched_setaffinity(0, cpus)
            wait_ns = self.timeout_ns + self.phase_ns
            while not self._stop.wait(wait_ns * 1e-9):
                now = clock.now_ns()
                self.check(now)
                wait_ns = max(self.timeout_ns // 4, self.loop.heartbeat_ns + self.timeout_ns + self.phase_ns - now)
        self._thread = threading.Thread(target=watch, name="maglab-rt-watchdog", daemon=True)
        self._thread.start()

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


class Loop:
    """One run of the cycle loop on ``backend`` with ``law``, ``supervisor``, ``clock`` and ``log``."""

    def __init__(self, backend, law, supervisor, clock, options, log):
        self.backend, self.law, self.supervisor, self.clock = backend, law, supervisor, clock
        self.options, self.log = options, log
        self.write_lock = threading.Lock()
        self.running = False
        self.heartbeat_ns = 0
        self.cycle = 0
        self.stop_reason = None
        self.watchdog = Watchdog(self, int(options.watchdog_s * 1e9), int(WATCHDOG_PHASE * options.period_s * 1e9))
        period = options.period_s
        # injected host faults: (first cycle, stall ns); they fire on the first executed cycle at or after it
        self._stalls = sorted((int(math.ceil(s.time_s / period - 1e-9)),
                               int(value_or_default(s, WINDOW_DEFAULT_S["stall"]) * 1e9))
                              for s in options.host_faults if s.kind == "stall")
        self._exceptions = sorted(int(math.ceil(s.time_s / period - 1e-9))
                                  for s in options.host_faults if s.kind == "exception")

    def request_stop(self, reason):
        """Ask the loop to latch the safe state at its next cycle and end (safe to call from a signal handler:
        it only sets a flag)."""
        if self.stop_reason is None:
            self.stop_reason = str(reason)

    def _stall_for(self, duration_ns):
        """The injected stall: a real sleep, or on the fake clock time passing in steps while the twin runs."""
        if self.clock.simulated:
            end = self.clock.now_ns() + duration_ns
            step = max(1, int(self.options.period_s * 1e9) // 4)
            while self.clock.now_ns() < end:
                self.clock.advance(min(step, end - self.clock.now_ns()))
                self.backend.poll(self.clock.now_ns())
        else:
            self.clock.sleep_until(self.clock.now_ns() + duration_ns)

    def _compute(self, k, error_m):
        if self._exceptions and k >= self._exceptions[0]:
            self._exceptions.pop(0)
            raise RuntimeError(f"injected controller exception at cycle {k}")
        return self.law.u0_V + self.law.runner.step(error_m)

    def run(self):
        """Run ``options.n_cycles`` deadlines; returns a :class:`LoopResult`."""
        opts, sup, backend, clock, log, law = (self.options, self.supervisor, self.backend, self.clock, self.log,
                                               self.law)
        n = opts.n_cycles
        period_ns = int(round(opts.period_s * 1e9))
        deadline_arr, wake_arr, done_arr = (np.zeros(n, dtype=np.int64) for _ in range(3))
        ring, col = log.ring, COLUMN
        reference, n_ref = law.reference_m, law.reference_m.size
        overrun_times = np.full(opts.overrun_per_second, -(1 << 62), dtype=np.int64)
        if clock.simulated:   # no thread runs in simulated time: the twin calls the watchdog at its instants
            backend.tick_hook = self.watchdog.check
        law.measured_gap_m(float(law.curve[2][0]))  # load the compiled calibration before the first deadline
        executed = overruns = missed = consecutive = held = 0
        pace, paced_seq = PhaseLock(period_ns, int(HOST_PHASE * period_ns)), None
        missed_warm = overruns_warm = 0   # ... counted only once the warm-up cycles have executed
        k = 0
        switch = sys.getswitchinterval()
        saved = saved_scheduling()
        log.start()
        gc.collect()
        gc.freeze()
        gc.disable()
        sys.setswitchinterval(loop_switch_interval_s(opts))
        flush_ns, last_flush = int(log.flush_interval_s * 1e9), 0
        usage = resource.getrusage(resource.RUSAGE_THREAD)
        try:
            start = backend.open(clock)   # before the scheduling: a spawned emulator must not inherit it
            scheduling = "simulated time (fake clock): no scheduling applied" if clock.simulated else \
                apply_scheduling(opts) + (", log writer in its own process" if log.process else "")
            now = clock.now_ns()
            if now > start - period_ns // 2:   # the scheduling took its time (mlockall: 0.3 s): the next aligned one
                start += ((now - start) // period_ns + 1) * period_ns
            sup.reset(start_ns=start, command_V=law.u0_V)
            self.heartbeat_ns = clock.now_ns()
            self.running = True
            if not clock.simulated:
                others = set(saved[2]) - os.sched_getaffinity(0) if opts.cpu is not None else None
                self.watchdog.start(clock, others or None)
            while k < n:
                deadline = target = pace.deadline_ns(start, k)   # lateness is measured against the target
                clock.sleep_until(target)
                wake = clock.now_ns()
                late_slots = (wake - deadline) // period_ns
                if late_slots > 0:          # woke after the following deadline(s): run the latest, count the rest
                    k += late_slots
                    missed += late_slots
                    if executed >= opts.warmup_cycles:
                        missed_warm += late_slots
                    if k >= n:
                        break
                    deadline = pace.deadline_ns(start, k)
                self.cycle = k
                stopping = self.stop_reason is not None   # this cycle writes the safe command, is logged, ends
                if stopping:
                    sup.trip("signal", k, wake, f"stop requested ({self.stop_reason})")
                reading = backend.read(wake)
                if reading.seq != paced_seq and reading.seq >= 0 and not sup.latched:   # latched: pacing is moot
                    pace.observe(k, deadline, reading.stamp_ns)
                    paced_seq = reading.seq
                r = reference[k] if k < n_ref else reference[n_ref - 1]
                gap = law.measured_gap_m(reading.sensor) if reading.sensor == reading.sensor else reading.sensor
                verdict = sup.check_reading(k, wake, gap, reading.seq, reading.stamp_ns, r)
                control = math.nan
                if verdict == FRESH:
                    if self._stalls and k >= self._stalls[0][0]:
                        self._stall_for(self._stalls.pop(0)[1])
                    try:
                        u = self._compute(k, r - gap)
                    except Exception as error:  # noqa: BLE001 - any controller failure latches the safe state
                        sup.trip("controller_exception", k, clock.now_ns(), f"{type(error).__name__}: {error}")
                        u = math.nan
                    control = u - law.u0_V
                    command = sup.limit_command(k, clock.now_ns(), u, reading.current_A)
                elif verdict == HOLD:
                    held += 1
                    command = sup.hold_command()
                else:
                    command = sup.limits.safe_command_V
                with self.write_lock:
                    if sup.latched:
                        command = sup.limits.safe_command_V
                    backend.write(command, k, clock.now_ns())
                done = clock.now_ns()
                self.heartbeat_ns = done
                deadline_arr[executed], wake_arr[executed], done_arr[executed] = target - start, wake - start, \
                    done - start
                executed += 1
                i = log.slot()
                if i >= 0:
                    ring[i, col["cycle"]] = k
                    ring[i, col["time_s"]] = (wake - start) * 1e-9
                    ring[i, col["lateness_s"]] = (wake - target) * 1e-9
                    ring[i, col["execution_s"]] = (done - wake) * 1e-9
                    ring[i, col["sample_seq"]] = reading.seq
                    ring[i, col["sample_age_s"]] = (wake - reading.stamp_ns) * 1e-9
                    ring[i, col["sensor_output"]] = reading.sensor
                    ring[i, col["measured_gap_m"]] = gap
                    ring[i, col["reference_m"]] = r
                    ring[i, col["error_m"]] = r - gap
                    ring[i, col["control_V"]] = control
                    ring[i, col["command_V"]] = command
                    ring[i, col["current_A"]] = reading.current_A
                    ring[i, col["true_gap_m"]] = reading.true_gap_m
                    ring[i, col["driver_output"]] = reading.driver_output
                    ring[i, col["contact"]] = reading.contact
                    ring[i, col["verdict"]] = verdict
                    ring[i, col["twin_status"]] = reading.status
                    log.commit()
                if wake - last_flush >= flush_ns:   # the writer works while the loop sleeps
                    log.kick()
                    last_flush = wake
                if stopping:
                    break
                next_deadline = pace.deadline_ns(start, k + 1)
                if done > next_deadline:    # overrun: skip to the next deadline still ahead, no burst
                    overruns += 1
                    if executed > opts.warmup_cycles:
                        overruns_warm += 1
                    consecutive += 1
                    skipped = (done - next_deadline) // period_ns + 1
                    missed += skipped
                    if executed > opts.warmup_cycles:
                        missed_warm += skipped
                    k += 1 + skipped
                    overrun_times[overruns % opts.overrun_per_second] = done
                    within = done - overrun_times[(overruns + 1) % opts.overrun_per_second] <= 1_000_000_000
                    if not sup.latched and (consecutive >= opts.overrun_consecutive or within):
                        with self.write_lock:
                            sup.trip("overrun", self.cycle, done, f"{consecutive} consecutive overruns, "
                                     f"{overruns} in all")
                            backend.write(sup.limits.safe_command_V, self.cycle, done)
                else:
                    consecutive = 0
                    k += 1
        finally:
            self.running = False
            if not clock.simulated:
                restore_scheduling(saved, opts)
            sys.setswitchinterval(switch)
            gc.enable()
            gc.unfreeze()
            with self.write_lock:   # the coil off first, whatever ended the loop
                backend.write(sup.limits.safe_command_V, self.cycle, clock.now_ns())
            self.watchdog.stop()
        used = resource.getrusage(resource.RUSAGE_THREAD)
        warm = min(opts.warmup_cycles, max(0, executed - 2))
        return LoopResult(period_s=opts.period_s, deadline_ns=deadline_arr[:executed], wake_ns=wake_arr[:executed],
                          done_ns=done_arr[:executed], executed=executed, overruns=overruns, missed_cycles=missed,
                          overruns_after_warmup=overruns_warm, missed_after_warmup=missed_warm,
                          warmup_cycles=warm, scheduling=scheduling, cycles_held=held, safe_state=sup.latched,
                          faults=list(sup.events), stopped_by=self.stop_reason,
                          voluntary_switches=used.ru_nvcsw - usage.ru_nvcsw,
                          involuntary_switches=used.ru_nivcsw - usage.ru_nivcsw, sample_clock_ppm=pace.clock_ppm)


@contextmanager
def stop_on_signals(loop, signums=(signal.SIGINT, signal.SIGTERM)):
    """Within the block, SIGINT and SIGTERM ask ``loop`` to stop (safe state at its next cycle, then the log is
    flushed) instead of raising; the previous handlers come back after it. Off the main thread: no change."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        loop.request_stop(signal.Signals(signum).name)

    previous = {signum: signal.signal(signum, handler) for signum in signums}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def timing_statistics(result):
    """The ``timing`` object of a run (s): period mean/std/p50/p99/p99.9/max, lateness ('jitter') p50/p99/p99.9/
    max, execution p99/max after the first ``warmup_cycles`` executed cycles; overruns and missed cycles over the
    whole run and after the warm-up."""
    w = result.warmup_cycles
    wake = result.wake_ns[w:].astype(float) * 1e-9
    late = (result.wake_ns[w:] - result.deadline_ns[w:]).astype(float) * 1e-9
    execution = (result.done_ns[w:] - result.wake_ns[w:]).astype(float) * 1e-9
    period = np.diff(wake)

    def pct(values, q):
        return float(np.percentile(values, q)) if values.size else None

    return {
        "period_s": result.period_s, "period_mean_s": float(np.mean(period)) if period.size else None,
        "period_std_s": float(np.std(period)) if period.size else None, "period_p50_s": pct(period, 50),
        "period_p99_s": pct(period, 99), "period_p999_s": pct(period, 99.9),
        "period_max_s": float(np.max(period)) if period.size else None,
        "jitter_p50_s": pct(late, 50), "jitter_p99_s": pct(late, 99), "jitter_p999_s": pct(late, 99.9),
        "jitter_max_s": float(np.max(late)) if late.size else None,
        "execution_p99_s": pct(execution, 99), "execution_max_s": float(np.max(execution)) if late.size else None,
        "overruns": result.overruns, "missed_cycles": result.missed_cycles, "executed_cycles": result.executed,
        "overruns_after_warmup": result.overruns_after_warmup, "missed_cycles_after_warmup": result.missed_after_warmup,
        "warmup_cycles": w, "scheduling": result.scheduling,
        "voluntary_switches": result.voluntary_switches, "involuntary_switches": result.involuntary_switches,
        "sample_clock_ppm": result.sample_clock_ppm,
    }
