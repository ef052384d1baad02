"""The hardware-in-the-loop emulator: the twin (:class:`maglab.rt.twin.TwinEndpoint`) stepping in real time in
its own process, talking UDP on 127.0.0.1 only, one frame per datagram (:mod:`maglab.rt.protocol`).

The plant's sample instants are a grid on the emulator's monotonic clock. The command answering sample k is
applied over [t_k, t_k+1] as soon as it arrives (the twin's zero-computation-delay convention) and the new sample
goes out at once, through the link-fault layer (which may drop, delay, duplicate, swap or corrupt it); a command
still missing at t_k+1 leaves the held one in force for that period. The host's deadlines fall HOST_PHASE (a
quarter) of a period after the sample instants, so a host may be up to three quarters of a period late before
its command misses its interval. Until the first command the plant is frozen. A host silent for
``silence_timeout_s`` gets the coil off. The process ends on a stop frame, when its parent dies, or
``MAX_SILENCE_S`` after the last command (it waits for the first one as long as it takes).
"""

import bisect
import gc
import multiprocessing
import os
import select
import signal
import socket
import time

from maglab.rt import protocol
from maglab.rt.backends import HOST_PHASE, SampleInbox
from maglab.rt.clock import MonotonicClock, set_timer_slack_ns
from maglab.rt.errors import RealTimeError
from maglab.rt.twin import TwinEndpoint

LOOPBACK = "127.0.0.1"
START_TIMEOUT_S = 60.0     # the spawned process imports numpy, scipy and numba before its first sample
MAX_SILENCE_S = 10.0
MAX_DATAGRAM = 2048


def serve(config, host_address, report=None, port=0, stop=None, cpus=None, fifo_priority=None):
    """Run the emulator until stopped. ``host_address``: (ip, port) the samples go to; ``report``: a queue that
    receives ("port", n) once bound and ("stats", dict) at the end; ``port``: the UDP port to bind (0: any);
    ``stop``: an event that ends it out of band (the link-loss fault drops the stop frame too); ``cpus``: the CPUs
    to run on (None: any); ``fifo_priority``: SCHED_FIFO at that priority when permitted (None: normal)."""
    if host_address[0] != LOOPBACK:
        raise RealTimeError(f"The emulator talks on {LOOPBACK} only. Got host address {host_address[0]!r}.")
    if stop is not None:   # spawned by a runner: a Ctrl-C on the terminal is the runner's to handle, not ours
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if cpus:
        os.sched_setaffinity(0, cpus)
    set_timer_slack_ns(1)   # its select() timeouts end on time
    scheduling = "SCHED_OTHER"
    if fifo_priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo_priority))
            scheduling = f"SCHED_FIFO priority {fifo_priority}"
        except OSError as error:
            scheduling = f"SCHED_OTHER (SCHED_FIFO {fifo_priority} refused: {error})"
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOOPBACK, port))
    sock.setblocking(False)
    endpoint = TwinEndpoint(config)
    if report is not None:
        report.put(("port", sock.getsockname()[1]))
    clock = MonotonicClock()
    period_ns = endpoint.period_ns
    parent = os.getppid()
    pending, order = [], 0
    late_periods = 0
    next_frozen = clock.now_ns()
    last_heard = next_frozen

    def queue(deliveries):
        nonlocal order
        for due, packet in deliveries:
            order += 1
            bisect.insort(pending, (due, order, packet))

    gc.collect()
    gc.freeze()   # the imports' objects leave the collector's scans: a full collection then takes microseconds
    try:
        while not endpoint.stopped and not (stop is not None and stop.is_set()):
            now = clock.now_ns()
            event = endpoint.next_deadline_ns if endpoint.armed else next_frozen
            if pending:
                event = min(event, pending[0][0])
            if event > now:
                select.select([sock], [], [], (event - now) * 1e-9)
                now = clock.now_ns()
            while True:
                try:
                    data = sock.recv(MAX_DATAGRAM)
                except BlockingIOError:
                    break
                endpoint.receive(data, now)
                last_heard = now
            if not endpoint.armed:
                if now >= next_frozen:
                    queue(endpoint.frozen_sample(next_frozen))
                    next_frozen += ((now - next_frozen) // period_ns + 1) * period_ns
            else:
                while True:   # the answered period, and any whose deadline passed without a command
                    deliveries = endpoint.produce(now)
                    if not deliveries and endpoint.next_deadline_ns > now:
                        break
                    if now - endpoint.origin_ns - endpoint.k * period_ns > period_ns // 2:
                        late_periods += 1
                    queue(deliveries)
            while pending and pending[0][0] <= now:
                sock.sendto(pending.pop(0)[2], host_address)
            if (endpoint.armed and (now - last_heard) * 1e-9 > MAX_SILENCE_S) or os.getppid() != parent:
                break
    finally:
        sock.close()
        if report is not None:
            report.put(("stats", {"emulator_scheduling": scheduling, "emulator_samples": endpoint.k,
                                  "emulator_late_periods": late_periods,
                                  "emulator_commands_received": endpoint.commands_received,
                                  "emulator_commands_late": endpoint.commands_late,
                                  "emulator_frames_rejected": endpoint.frames_rejected,
                                  "emulator_host_silent": endpoint.silent}))


class EmulatorBackend:
    """The host's side of the emulator: starts it in a spawned process on open, stops it on close. ``host_cpu``:
    the CPU the host loop is pinned to; the emulator then runs on the other CPUs. ``fifo_priority``: the host's
    SCHED_FIFO priority; the emulator then asks for one less (a twin starved by other processes goes stale)."""

    name = "emulator"

    def __init__(self, config, host_cpu=None, fifo_priority=None):
        self.config = config
        self.fifo_priority = None if fifo_priority is None else max(1, fifo_priority - 1)
        self.cpus = None if host_cpu is None else (set(os.sched_getaffinity(0)) - {host_cpu}) or None
        self.inbox = SampleInbox()
        self.period_ns = int(round(config.period_s * 1e9))
        self._process = None
        self._queue = None
        self._stop = None
        self._sock = None
        self._emulator = None
        self.stats = {}

    def open(self, clock):
        """Start the emulator, wait for its first sample; returns the host's first deadline (ns), HOST_PHASE
        periods after one of the emulator's sample instants."""
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((LOOPBACK, 0))
        context = multiprocessing.get_context("spawn")
        self._queue = context.Queue()
        self._stop = context.Event()
        self._process = context.Process(target=serve, name="maglab-emulator", daemon=True,
                                        args=(self.config, self._sock.getsockname(), self._queue, 0, self._stop,
                                              self.cpus, self.fifo_priority))
        self._process.start()
        kind, port = self._queue.get(timeout=START_TIMEOUT_S)
        self._emulator = (LOOPBACK, port)
        self._sock.settimeout(START_TIMEOUT_S)
        try:
            self.inbox.accept(self._sock.recv(MAX_DATAGRAM))
        except socket.timeout:
            raise RealTimeError("The emulator sent no sample within "
                                f"{START_TIMEOUT_S:g} s of starting.") from None
        self._sock.setblocking(False)
        stamp = self.inbox.reading.stamp_ns
        now = clock.now_ns()
        ahead = max(0, (now - stamp) // self.period_ns + 2)
        return stamp + ahead * self.period_ns + int(HOST_PHASE * self.period_ns)

    def poll(self, now_ns):
        """Nothing to do: the emulator runs on its own."""

    def read(self, now_ns):
        """Drain the socket; the newest sample."""
        while True:
            try:
                data = self._sock.recv(MAX_DATAGRAM)
            except BlockingIOError:
                break
            self.inbox.accept(data)
        return self.inbox.reading

    def write(self, command_V, cycle, now_ns):
        self._sock.sendto(protocol.command_frame(cycle, max(self.inbox.reading.seq, 0), command_V),
                          self._emulator)

    def health(self):
        return {**self.inbox.health(), **self.stats}

    def close(self):
        """Stop the emulator (stop frame, then terminate if it lingers) and collect its statistics."""
        if self._process is None:
            return
        self._stop.set()
        if self._emulator is not None:
            self._sock.sendto(protocol.stop_frame(), self._emulator)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            try:
                kind, value = self._queue.get(timeout=0.2)
            except Exception:  # noqa: BLE001 - queue.Empty, or the process died without reporting
                if not self._process.is_alive():
                    break
                continue
            if kind == "stats":
                self.stats = value
                break
        self._process.join(timeout=2.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self._sock.close()
        self._process = None
