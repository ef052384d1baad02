"""The ``serial`` backend: a microcontroller running maglab's generated firmware (:mod:`maglab.rt.firmware`) on a
serial line opened with pyserial, behind the backend interface of :mod:`maglab.rt.backends`.

Mode ``io``: the MCU samples the sensor each period and sends it; the host computes the command and sends it; the
MCU writes it to the driver on arrival. Mode ``controller``: the MCU runs the difference equations itself each
period; the host sends the reference, supervises (the same checks on the MCU's samples) and logs the command the
MCU reports. Either way the host's safe state sends a ``safe`` frame (the MCU latches the coil off), and the MCU
latches the coil off by itself when the host is silent for its timeout; the host then trips fault ``mcu_safe``.
Protocol: :mod:`maglab.rt.mcu_protocol`, docs/real-time.md ("Serial protocol").
"""

import math
import os
import time
from dataclasses import dataclass, replace

import serial

from maglab.rt import mcu_protocol as P
from maglab.rt.backends import HOST_PHASE, Reading
from maglab.rt.errors import RealTimeError
from maglab.rt.faults import LinkFaults
from maglab.rt.firmware import DEFAULT_BAUD, FirmwareDesign, signature
from maglab.rt.framing import SEQ_MODULUS, FrameDecoder, encode_frame, sequence_gap, wrapped_difference
from maglab.validate import check_int, check_real

MODES = ("io", "controller")
OPEN_TIMEOUT_S = 5.0
OPEN_SAMPLES = 20         # samples gathered on open, so the clock offset's minimum is a short latency
ECHO_WINDOW = 16          # the host frames (send time known, arrival echoed by the MCU) that set the clock offset
SENT_RING = 256           # host frames whose send time is kept for the MCU's echo
HOST_SEEN = P.STATUS_RUNNING | P.STATUS_HOST_SILENT | P.STATUS_HOST_SAFE   # the MCU has accepted a host frame
MCU_LATCHED = P.STATUS_HOST_SILENT | P.STATUS_HOST_SAFE
OWNER = "maglab run --backend serial"


@dataclass(frozen=True)
class SerialOptions:
    """The serial line (``port``: a device such as /dev/ttyACM0, at ``baud``) and the mode (:data:`MODES`)."""

    port: str
    mode: str = "io"
    baud: int = DEFAULT_BAUD
    open_timeout_s: float = OPEN_TIMEOUT_S

    def __post_init__(self):
        if not isinstance(self.port, str) or not self.port:
            raise RealTimeError(f"The '--port' parameter of {OWNER} must be a serial device path. "
                                f"Got {self.port!r} instead.")
        if self.mode not in MODES:
            raise RealTimeError(f"The '--mcu-mode' parameter of {OWNER} must be one of {', '.join(MODES)}. "
                                f"Got {self.mode!r} instead.")
        check_int(self.baud, "baud", OWNER, RealTimeError, minimum=300)
        check_real(self.open_timeout_s, "open_timeout_s", OWNER, RealTimeError, minimum=0.0, strict_min=True)


class McuReading(Reading):
    """A :class:`Reading` from the MCU; ``command_V`` is the driver input the MCU has in force. The twin's truth
    fields stay NaN/0 (hardware); ``status`` holds the MCU's bits (:data:`maglab.rt.mcu_protocol.STATUS_BITS`)."""

    __slots__ = ("command_V",)

    def __init__(self):
        super().__init__()
        self.command_V = math.nan


class McuInbox:
    """Decodes the MCU's sample frames into an :class:`McuReading`, keeping only newer sequence numbers. The MCU's
    microsecond stamps are unwrapped and mapped to the host clock by ``offset_ns`` (host time - MCU time). Once
    the MCU echoes host frames (the last one accepted and its arrival on the MCU's clock), the offset is the
    largest (send time - arrival) of the last ECHO_WINDOW of them: each is the offset minus that frame's latency,
    and the host knows its send times exactly, so the estimate follows a drifting MCU clock every cycle. Before
    (on open, reading the line every 0.2 ms) it is the smallest (receive time - stamp): the offset plus a latency."""

    def __init__(self):
        self.reading = McuReading()
        self.decoder = FrameDecoder()
        self.received = self.out_of_order = self.sequence_gaps = self.foreign = 0
        self.signature = None
        self.mcu_rejected = 0
        self._mcu_us = self._raw_us = self.offset_ns = None
        self._sent_seq, self._sent_ns = [-1] * SENT_RING, [0] * SENT_RING
        self._echoes, self._echo_seq = [-math.inf] * ECHO_WINDOW, None
        self.echoes = 0

    def sent(self, seq, now_ns):
        """The host sent its frame ``seq`` at ``now_ns``."""
        self._sent_seq[seq % SENT_RING], self._sent_ns[seq % SENT_RING] = seq, now_ns

    def _echo(self, host_seq, host_rx_us, stamp_us, mcu_ns):
        """Take the MCU's echo of host frame ``host_seq`` (arrived at ``host_rx_us`` on its clock) into the offset."""
        slot = host_seq % SENT_RING
        if host_seq == self._echo_seq or self._sent_seq[slot] != host_seq:
            return
        self._echo_seq = host_seq
        rx_ns = mcu_ns + 1000 * wrapped_difference(host_rx_us, stamp_us)
        self._echoes[self.echoes % ECHO_WINDOW] = self._sent_ns[slot] - rx_ns
        self.echoes += 1
        self.offset_ns = max(self._echoes)

    def _unwrap_ns(self, stamp_us):
        if self._raw_us is None:
            self._mcu_us = stamp_us
        else:
            self._mcu_us += wrapped_difference(stamp_us, self._raw_us)
        self._raw_us = stamp_us
        return self._mcu_us * 1000

    def accept(self, data, received_ns):
        for frame in self.decoder.feed(data):
            if frame.kind != P.KIND_SAMPLE or len(frame.payload) != P.SAMPLE.size:
                self.foreign += 1
                continue
            self.received += 1
            stamp_us, sensor, current_A, command_V, status, firmware, rejected, host_seq, host_rx_us = \
                P.SAMPLE.unpack(frame.payload)
            mcu_ns = self._unwrap_ns(stamp_us)
            if status & HOST_SEEN:
                self._echo(host_seq, host_rx_us, stamp_us, mcu_ns)
            if not self.echoes:
                offset = received_ns - mcu_ns
                self.offset_ns = offset if self.offset_ns is None else min(self.offset_ns, offset)
            r = self.reading
            if r.seq >= 0:
                gap = sequence_gap(r.seq, frame.seq)
                if gap < 0:
                    self.out_of_order += 1
                    continue
                self.sequence_gaps += gap
            r.seq, r.stamp_ns, r.sensor, r.current_A = frame.seq, mcu_ns + self.offset_ns, sensor, current_A
            r.command_V, r.status = command_V, status
            self.signature, self.mcu_rejected = firmware, rejected


class McuControllerEcho:
    """In mode ``controller``, the loop's controller: it returns the MCU's own output (the command in force at the
    sample just read, minus u0), so the loop's checks, clamp and log see what the MCU applied. Before the MCU runs
    its controller (its first samples, idle: it writes nothing) the output is 0, the twin's u0 in force."""

    def __init__(self, inbox, u0_V):
        self.inbox, self.u0_V = inbox, u0_V

    def step(self, error_m):
        reading = self.inbox.reading
        if not reading.status & P.STATUS_RUNNING:
            return 0.0
        return reading.command_V - self.u0_V


class SerialBackend:
    """The host's side of the MCU link for a run plan (:class:`maglab.rt.session.RunPlan`), with the run's
    ``supervisor`` (its latch decides the safe frame; an MCU latched by itself trips it)."""

    name = "serial"

    def __init__(self, plan, options, supervisor):
        check_serial(plan, options)
        self.options = options
        self.supervisor = supervisor
        self.period_s = plan.setup.period_s
        self.period_ns = round(self.period_s * 1e9)
        self.reference_m = plan.setup.reference_m
        self.expected_signature = signature(FirmwareDesign.from_plan(plan))
        self.link = LinkFaults(plan.twin.faults)
        self.inbox = McuInbox()
        self._port = None
        self._cycle = 0
        self._tx_seq = 0
        self.frames_sent = self.frames_not_sent = self.frames_dropped = self.short_writes = 0

    def _drain(self, now_ns):
        waiting = self._port.in_waiting
        if waiting:
            self.inbox.accept(self._port.read(waiting), now_ns)

    def open(self, clock):
        """Open the line, gather OPEN_SAMPLES samples (the clock offset), check the firmware's signature and state;
        returns the host's first deadline (ns), HOST_PHASE periods after one of the MCU's sample instants."""
        opts = self.options
        try:
            self._port = serial.Serial(opts.port, baudrate=opts.baud, timeout=0, write_timeout=0)
        except (serial.SerialException, ValueError, OSError) as error:
            raise RealTimeError(f"The '--port' parameter of {OWNER} could not be opened: {opts.port!r} "
                                f"({error}).") from None
        self._port.reset_input_buffer()
        give_up = time.monotonic() + opts.open_timeout_s
        while self.inbox.received < OPEN_SAMPLES:
            if time.monotonic() > give_up:
                raise RealTimeError(f"{self.inbox.received} sample frames from the microcontroller on {opts.port!r} "
                                    f"within {opts.open_timeout_s:g} s, {OPEN_SAMPLES} needed (is maglab's firmware "
                                    f"running at {opts.baud} baud?).")
            time.sleep(0.0002)
            self._drain(clock.now_ns())
        if self.inbox.signature != self.expected_signature:
            raise RealTimeError(f"The firmware on {opts.port!r} was generated for another plan (signature "
                                f"0x{self.inbox.signature:04X}, this run's 0x{self.expected_signature:04X}): "
                                f"regenerate it with 'maglab firmware' for this scenario.")
        status = self.inbox.reading.status
        if status & (MCU_LATCHED | P.STATUS_RUNNING):
            state = "latched in its safe state" if status & MCU_LATCHED else "running for another host"
            raise RealTimeError(f"The microcontroller on {opts.port!r} is {state} (status 0x{status:02X}): "
                                f"reset it before a run.")
        stamp, now = self.inbox.reading.stamp_ns, clock.now_ns()
        ahead = max(0, (now - stamp) // self.period_ns + 1)
        return stamp + ahead * self.period_ns + int(HOST_PHASE * self.period_ns)

    def poll(self, now_ns):
        """Nothing to do: the MCU runs on its own."""

    def read(self, now_ns):
        """The newest sample; an MCU that latched its own safe state trips the supervisor (fault ``mcu_safe``)."""
        self._drain(now_ns)
        r = self.inbox.reading
        if r.status & MCU_LATCHED and not self.supervisor.latched:
            why = "host-silence timeout" if r.status & P.STATUS_HOST_SILENT else "a safe frame or a bad command"
            self.supervisor.trip("mcu_safe", self._cycle, now_ns, f"the MCU latched the coil off ({why})")
        return r

    def _send(self, kind, payload, now_ns=None):
        """Write one frame without blocking (pyserial's non-blocking write retries a full line forever, which would
        hang the loop under its write lock): a full line drops it (``frames_dropped``), a partial write counts as
        ``short_writes`` (the MCU rejects the remnant by its CRC). ``now_ns``: the send time, kept for the MCU's
        echo (None: not kept)."""
        data = encode_frame(kind, self._tx_seq, payload)
        if now_ns is not None:
            self.inbox.sent(self._tx_seq, now_ns)
        self._tx_seq = (self._tx_seq + 1) % SEQ_MODULUS
        try:
            if os.write(self._port.fd, data) != len(data):
                self.short_writes += 1
            self.frames_sent += 1
        except BlockingIOError:
            self.frames_dropped += 1

    def write(self, command_V, cycle, now_ns):
        """Cycle ``cycle``'s frame: ``safe`` once the supervisor has latched, else the command (io) or the
        reference of cycle + 1 (controller), answering the newest sample. A ``link`` fault stops every frame from its time;
        nothing is sent when the line is not open (the loop's final write after a failed open)."""
        self._cycle = cycle + 1
        if self._port is None:
            return
        if self.link.link_down(cycle * self.period_s):
            self.frames_not_sent += 1
            return
        answered = max(self.inbox.reading.seq, 0)
        if self.supervisor.latched:
            self._send(P.KIND_SAFE, b"", now_ns)
        elif self.options.mode == "io":
            self._send(P.KIND_COMMAND, P.HOST.pack(answered, command_V), now_ns)
        else:   # the MCU uses it from its next sample on, the host's cycle + 1
            r = self.reference_m
            self._send(P.KIND_REFERENCE, P.HOST.pack(answered, r[min(cycle + 1, r.size - 1)]), now_ns)

    def health(self):
        status = self.inbox.reading.status
        return {"samples_received": self.inbox.received, "frames_rejected": self.inbox.decoder.rejected,
                "frames_foreign": self.inbox.foreign, "samples_out_of_order": self.inbox.out_of_order,
                "samples_skipped": self.inbox.sequence_gaps, "frames_sent": self.frames_sent,
                "frames_not_sent": self.frames_not_sent, "frames_dropped": self.frames_dropped,
                "short_writes": self.short_writes,
                "mcu_mode": self.options.mode, "mcu_status": status,
                "mcu_status_bits": [name for name, bit in P.STATUS_BITS.items() if status & bit],
                "mcu_frames_rejected": self.inbox.mcu_rejected, "mcu_echoes": self.inbox.echoes,
                "mcu_signature": None if self.inbox.signature is None else f"0x{self.inbox.signature:04X}"}

    def close(self):
        """Send the safe frame (the coil off, latched on the MCU) unless the link is cut, and close the line."""
        if self._port is None:
            return
        if not self.link.link_down(self._cycle * self.period_s):
            self._send(P.KIND_SAFE, b"")   # the driver drains it on close (closing_wait), never blocking here
        self._port.close()
        self._port = None


def serial_parts(plan, options, law, supervisor):
    """The serial backend of ``plan`` and the law the loop runs with it: ``law`` (mode io), or the echo of the
    MCU's output (mode controller)."""
    backend = SerialBackend(plan, options, supervisor)
    if options.mode == "controller":
        law = replace(law, runner=McuControllerEcho(backend.inbox, law.u0_V))
    return backend, law


def check_serial(plan, options):
    """Refuse what the serial backend cannot do with ``plan``: faults other than ``link``, no options."""
    if options is None:
        raise RealTimeError(f"The '--port' option is required with {OWNER} (the MCU's serial device).")
    others = sorted({f.kind for f in plan.twin.faults} - {"link"})
    if others:
        raise RealTimeError(f"The '--fault' option of {OWNER} injects only 'link' (host -> MCU frames stop). "
                            f"Got {', '.join(others)}: those are injected by the twin (backend dry or emulator).")


def serial_options(backend, port, mode, baud):
    """The SerialOptions of ``maglab run``'s options (None for another backend, which takes no --port)."""
    if backend != "serial":
        if port is not None:
            raise RealTimeError(f"The '--port' option needs --backend serial. Got --backend {backend}.")
        return None
    if port is None:
        raise RealTimeError(f"The '--port' option is required with {OWNER} (the MCU's serial device).")
    return SerialOptions(port=port, mode=mode, baud=baud)
