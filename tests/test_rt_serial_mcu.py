"""The serial backend against the generated firmware built for this machine: host loop (pyserial) <-> pseudo-
terminal <-> maglab_fw_host <-> UDP <-> the emulator process (the twin). Each mode holds the ball for 5 s, then a
'link' fault silences the host and the firmware latches the coil off within its timeout, seen in the twin's own
samples. The board's crystal is off by +-2,000 ppm: the firmware's clock runs that much slow or fast and the
emulator's samples come that much further apart or closer (a 10 ms period drifts a whole period in the 5 s);
the host's deadlines follow them, through the MCU's echo of the host frames' arrival times. Wall clock, loose bounds. The whole chain runs under SCHED_FIFO when permitted (the firmware and the
emulator, which stand for hardware of their own, at priority 30; the host loop at 20 with a 50 us spin, restored
after the loop): on this shared 2-core VM with other test suites running (load average 7-9) the io mode's host loop
at normal priority missed enough 10 ms deadlines (lateness p99 9 ms) to lose the thesis' marginal 100 Hz loop; under
SCHED_FIFO its lateness p99 was 0.15 ms. The cross-compile test only builds the same sources for the ATmega328P."""

import contextlib
import dataclasses
import math
import multiprocessing
import os
import select
import shutil
import socket
import subprocess
import threading
import tty

import numpy as np
import pytest

from maglab.discrete import DifferenceEquationRunner
from maglab.rt import mcu_protocol, protocol
from maglab.rt.emulator import LOOPBACK, START_TIMEOUT_S, serve
from maglab.rt.firmware import AVR_PROGRAM, HOST_PROGRAM, FirmwareDesign, compile_command, sources
from maglab.rt.framing import FrameDecoder, encode_frame
from maglab.rt.log import COLUMN, read_log
from maglab.rt.clock import MonotonicClock
from maglab.rt.errors import RealTimeError
from maglab.rt.serial_backend import SerialBackend, SerialOptions
from maglab.rt.session import execute, plan_run
from maglab.rt.supervisor import FRESH, Supervisor
from maglab.sim.scenario import load_scenario
from maglab.sim.sensors import curve_gap_m

LINK_CUT_S = 5.0
DURATION_S = 5.2
# the held ball's band around the 6 mm set point: in controller mode the host's timing is not in the loop; in io
# mode a late host command leaves the previous one in force for a period (seen: 52 um under load)
GAP_BAND_M = {"controller": 1e-4, "io": 5e-4}
MAX_HELD_FRACTION = 0.1      # stale cycles (HOLD: no fresh sample at the deadline) allowed before the link cut
STAND_IN_PRIORITY, HOST_PRIORITY, HOST_SPIN_US = 30, 20, 50.0
SILENCE_MARGIN_S = 0.05      # loose wall-clock margin on top of the timeout and one period
COIL_OFF_V = 0.05            # |coil voltage| below this is "off" (11.5 V in flight)
MODES = ("io", "controller")
BOARD_CLOCK_PPM = {"io": 2000, "controller": -2000}   # the samples' period error; the firmware's clock: minus it
LOCK_CYCLES = 300            # the host's pacing lock has settled (maglab.rt.pacing)
MAX_AGE_SPREAD = 0.1         # of a period: the samples' age at the deadlines, p1 to p99 once locked


def _plan():
    scenario = load_scenario("default").replace(reference={"step_m": 0.0})
    return plan_run(scenario, duration_s=DURATION_S, faults=[f"link@{LINK_CUT_S}"], fifo_priority=HOST_PRIORITY,
                    spin_us=HOST_SPIN_US)


def _real_time(pid):
    """SCHED_FIFO at STAND_IN_PRIORITY for process ``pid`` when permitted (else it keeps the normal policy)."""
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(STAND_IN_PRIORITY))
    except PermissionError:
        pass


def _required_tool(*names):
    """The path of the first of ``names`` on PATH. Missing: a failure under CI (.ci/run installs them), else a skip
    that names the Debian packages."""
    found = next((path for path in map(shutil.which, names) if path), None)
    if found is None:
        message = (f"{' or '.join(names)} is not installed (Debian: apt-get install gcc libc6-dev gcc-avr avr-libc; "
                   ".ci/run installs them)")
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return found


def _write(folder, design):
    for name, text in sources(design).items():
        (folder / name).write_text(text)


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """The plan, the compiled host firmware and one emulator per mode (spawned together: their imports overlap)."""
    compiler = _required_tool("cc", "gcc")
    plan = _plan()
    folder = tmp_path_factory.mktemp("firmware")
    _write(folder, FirmwareDesign.from_plan(plan))
    subprocess.run(compile_command(folder, "host", compiler), check=True, capture_output=True)
    context = multiprocessing.get_context("spawn")
    emulators = {}
    for mode in MODES:   # only the MCU times out
        twin = dataclasses.replace(plan.twin, faults=(), silence_timeout_s=math.inf,
                                   clock_ppm=BOARD_CLOCK_PPM[mode])
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((LOOPBACK, 0))
        queue, stop = context.Queue(), context.Event()
        process = context.Process(target=serve, args=(twin, sock.getsockname(), queue, 0, stop), daemon=True)
        process.start()
        _real_time(process.pid)
        emulators[mode] = (sock, queue, stop, process)
    yield plan, folder / HOST_PROGRAM, emulators
    for sock, _, stop, process in emulators.values():
        stop.set()
        process.join(timeout=5.0)
        if process.is_alive():
            process.terminate()
        sock.close()


def _trace(path):
    """The host HAL's trace: twin samples T (t_s, gap_m, driver output V, sensor), actuator writes A (t_s, V),
    host frames H (t_s)."""
    samples, writes, host = [], [], []
    for line in path.read_text().splitlines():
        f = line.split()
        t = int(f[1]) * 1e-6
        if f[0] == "T":
            samples.append((t, float(f[5]), float(f[6]), float(f[3])))
        elif f[0] == "A":
            writes.append((t, float(f[2])))
        elif f[0] == "H":
            host.append(t)
    return np.array(samples), np.array(writes), np.array(host), path.read_text().splitlines()


def _controller_replay(lines, plan):
    """The MCU's controller-mode commands beside DifferenceEquationRunner's on the same sensor values: each A
    line right after its T line is that sample's command."""
    setup = plan.setup
    runner = DifferenceEquationRunner(setup.difference_equation)
    curve = setup.curve
    reference = float(np.float32(setup.reference_m[0]))   # the reference travels as a float32
    mcu, python, sensor = [], [], None
    for line in lines:
        f = line.split()
        if f[0] == "T":
            sensor = float(f[3])
        elif f[0] == "A" and sensor is not None and mcu is not None:
            gap = curve_gap_m(sensor, curve.breakpoints_m, curve.slopes_V_per_m, curve.intercepts_V)
            mcu.append(float(f[2]))
            python.append(setup.operating_point.driver_input_V + runner.step(reference - gap))
            sensor = None
    return np.array(mcu), np.array(python)


@pytest.mark.parametrize("mode", MODES)
def test_pty_mcu_holds_the_ball_then_goes_coil_off_when_the_host_is_silent(rig, mode, tmp_path):
    plan, program, emulators = rig
    sock, queue, _, _ = emulators[mode]
    kind, twin_port = queue.get(timeout=START_TIMEOUT_S)
    assert kind == "port"
    master, slave = os.openpty()
    tty.setraw(slave)
    trace = tmp_path / "trace.txt"
    firmware = subprocess.Popen([str(program), "--serial-fd", str(master), "--udp-fd", str(sock.fileno()),
                                 "--twin-port", str(twin_port), "--trace", str(trace),
                                 "--clock-ppm", str(-BOARD_CLOCK_PPM[mode])],
                                pass_fds=(master, sock.fileno()))
    _real_time(firmware.pid)
    try:
        result = execute(plan, "serial", log_dir=tmp_path / "log",
                         serial=SerialOptions(port=os.ttyname(slave), mode=mode))
    finally:
        firmware.terminate()
        firmware.wait(timeout=5.0)
        os.close(master)
        os.close(slave)
    period = plan.setup.period_s
    timeout = plan.options.watchdog_s / (1.0 - BOARD_CLOCK_PPM[mode] * 1e-6)   # on the firmware's clock, off
    z0 = plan.setup.reference_m[0]

    # the host: 5 s of fresh cycles with the ball in the band, then the MCU's own latch is its first fault
    rows = read_log(tmp_path / "log")
    held = rows[rows[:, COLUMN["cycle"]] < round(LINK_CUT_S / period)]
    assert result["samples_lost"] == 0 and held.shape[0] >= 0.95 * LINK_CUT_S / period
    fresh = held[:, COLUMN["verdict"]] == FRESH
    assert np.mean(~fresh) <= MAX_HELD_FRACTION
    assert np.max(np.abs(held[fresh, COLUMN["measured_gap_m"]] - z0)) < GAP_BAND_M[mode]
    assert result["timing"]["sample_clock_ppm"] == pytest.approx(BOARD_CLOCK_PPM[mode], abs=100.0)
    age = held[LOCK_CYCLES:, COLUMN["sample_age_s"]]   # without the lock it would sweep a whole period
    assert np.ptp(np.percentile(age, [1, 99])) < MAX_AGE_SPREAD * period
    first = result["faults"][0]
    assert first["kind"] == "mcu_safe" and LINK_CUT_S <= first["time_s"] <= LINK_CUT_S + timeout + 2 * period + \
        SILENCE_MARGIN_S, result["faults"]
    assert result["safe_state"] and result["backend_health"]["mcu_mode"] == mode
    assert "HOST_SILENT" in result["backend_health"]["mcu_status_bits"]

    # the twin: its true gap in the band for 5 s from the first actuator write, coil on meanwhile
    samples, writes, host, lines = _trace(trace)
    armed = writes[0, 0]
    flight = samples[(samples[:, 0] > armed) & (samples[:, 0] <= armed + LINK_CUT_S)]
    assert flight.shape[0] >= 0.95 * LINK_CUT_S / period
    assert np.max(np.abs(flight[:, 1] - z0)) < GAP_BAND_M[mode] and np.min(flight[:, 2]) > 1.0

    # silence: the last host frame, the coil-off write after the timeout, the twin's coil voltage at 0 and staying
    last_host = host[-1]
    is_safe = writes[:, 1] == plan.limits.safe_command_V     # the trace prints 17 digits: exact
    safe = writes[(writes[:, 0] > last_host) & is_safe]
    assert timeout <= safe[0, 0] - last_host <= timeout + period + SILENCE_MARGIN_S
    assert np.all(is_safe[writes[:, 0] >= safe[0, 0]])
    after = samples[samples[:, 0] > safe[0, 0]]
    off = after[np.abs(after[:, 2]) < COIL_OFF_V]
    assert off.shape[0] > 0 and off[0, 0] - safe[0, 0] <= 2 * period + SILENCE_MARGIN_S
    assert np.all(np.abs(after[after[:, 0] >= off[0, 0], 2]) < COIL_OFF_V)
    before = samples[(samples[:, 0] > armed) & (samples[:, 0] < last_host + timeout - period)]
    assert np.min(np.abs(before[:, 2])) > 1.0      # the coil was on until the timeout, not cut early

    if mode == "controller":   # the MCU ran the scenario's difference equations (compiled C against the runner)
        running = writes[(writes[:, 0] < safe[0, 0])]
        mcu, python = _controller_replay([ln for ln in lines if int(ln.split()[1]) * 1e-6 < safe[0, 0]], plan)
        assert mcu.size == running.shape[0] >= 0.95 * LINK_CUT_S / period
        assert np.max(np.abs(mcu - python)) < 1e-12


def test_the_same_firmware_cross_compiles_for_the_atmega328p(tmp_path):
    _required_tool("avr-gcc")
    _write(tmp_path, FirmwareDesign.from_plan(_plan()))
    built = subprocess.run(compile_command(tmp_path, "avr"), check=False, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    header = (tmp_path / AVR_PROGRAM).read_bytes()[:20]
    assert header[:4] == b"\x7fELF" and int.from_bytes(header[18:20], "little") == 83   # EM_AVR


def _mcu_sample(decoder, master_fd, timeout_s=5.0):
    """The next sample frame the firmware writes on the line: (seq, status, frames rejected)."""
    while True:
        ready, _, _ = select.select([master_fd], [], [], timeout_s)
        assert ready, "no sample from the firmware"
        for frame in decoder.feed(os.read(master_fd, 4096)):
            fields = mcu_protocol.SAMPLE.unpack(frame.payload)
            return frame.seq, fields[4], fields[6]


def test_the_firmware_rejects_every_damaged_old_or_stale_frame(tmp_path):
    """The C side of the framing and the sequence rules, no real time: the test plays the twin over UDP."""
    compiler = _required_tool("cc", "gcc")
    plan = _plan()
    _write(tmp_path, FirmwareDesign.from_plan(plan, timeout_s=30.0))   # no host-silence latch during the test
    subprocess.run(compile_command(tmp_path, "host", compiler), check=True, capture_output=True)
    twin, board = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for s in (twin, board):
        s.bind((LOOPBACK, 0))
    twin.settimeout(0.1)   # the firmware answers within microseconds; loose for a loaded machine
    master, line = os.openpty()     # the firmware on the master end, the test (then the host) on the other
    tty.setraw(line)
    firmware = subprocess.Popen([str(tmp_path / HOST_PROGRAM), "--serial-fd", str(master), "--udp-fd",
                                 str(board.fileno()), "--twin-port", str(twin.getsockname()[1])],
                                pass_fds=(master, board.fileno()))
    decoder, twin_seq = FrameDecoder(), iter(range(1, 100_000))

    def sample_instant():   # a twin sample: the firmware's sampling tick
        twin.sendto(protocol.sample_frame(next(twin_seq), 0, 1.18, 0.45, 0.006, 11.4, 0, 0), board.getsockname())

    def tick():   # a sampling instant, then the firmware's sample on the line
        sample_instant()
        return _mcu_sample(decoder, line)

    def keep_ticking():   # while a SerialBackend reads the line
        while not ticking.wait(0.005):
            sample_instant()

    def actuator_writes():
        writes = []
        with contextlib.suppress(TimeoutError):
            while True:
                writes.append(protocol.parse(twin.recv(256)))
        return writes

    try:
        seq, status, rejected = tick()
        assert status == 0 and rejected == 0
        good = encode_frame(mcu_protocol.KIND_COMMAND, 1, mcu_protocol.HOST.pack(seq, 0.5))
        body = good[:-1]
        damaged = [bytes(b ^ (1 << bit) if i == at else b for i, b in enumerate(body)) + b"\x00"
                   for at in range(len(body)) for bit in range(8)]
        damaged += [body[:n] + b"\x00" for n in range(1, len(body))]
        damaged += [bytes(np.random.default_rng(0).integers(1, 256, 40, dtype=np.uint8)) + b"\x00"]
        os.write(line, b"".join(damaged))
        seq, status, rejected = tick()
        assert not status & mcu_protocol.STATUS_RUNNING and rejected >= len(damaged)
        assert actuator_writes() == []                                        # nothing reached the driver
        os.write(line, encode_frame(mcu_protocol.KIND_COMMAND, 1, mcu_protocol.HOST.pack(seq, 0.5)))
        (kind, _, (answered, command_V)), = actuator_writes()
        assert kind == protocol.KIND_COMMAND and command_V == 0.5 and answered == 2   # the twin's 2nd sample
        seq, status, before = tick()
        assert status & mcu_protocol.STATUS_RUNNING
        os.write(line, encode_frame(mcu_protocol.KIND_COMMAND, 1, mcu_protocol.HOST.pack(seq, 0.25)))  # old
        os.write(line, encode_frame(mcu_protocol.KIND_COMMAND, 2, mcu_protocol.HOST.pack((seq - 5) % 2**32, 0.25)))  # stale
        os.write(line, encode_frame(mcu_protocol.KIND_REFERENCE, 3, mcu_protocol.HOST.pack(seq, 0.006)))  # mode
        assert actuator_writes() == []
        seq, status, after = tick()
        assert status & mcu_protocol.STATUS_RUNNING and after == before + 3
        os.write(line, encode_frame(mcu_protocol.KIND_SAFE, 4, b""))
        (_, _, (_, command_V)), = actuator_writes()
        assert command_V == plan.limits.safe_command_V
        seq, status, _ = tick()
        assert status & mcu_protocol.STATUS_HOST_SAFE and not status & mcu_protocol.STATUS_RUNNING
        # the host refuses a firmware built for another plan, then this latched one
        other = plan_run(load_scenario("default").replace(sampling={"period_s": 0.005}), duration_s=1.0)
        ticking = threading.Event()
        ticker = threading.Thread(target=keep_ticking)
        ticker.start()
        try:
            for run, message in ((other, "generated for another plan"), (plan, "latched in its safe state")):
                backend = SerialBackend(run, SerialOptions(port=os.ttyname(line)), Supervisor(run.limits, 0.01))
                with pytest.raises(RealTimeError, match=message):
                    backend.open(MonotonicClock())
                backend.close()
        finally:
            ticking.set()
            ticker.join()
    finally:
        firmware.terminate()
        firmware.wait(timeout=5.0)
        for fd in (master, line):
            os.close(fd)
        twin.close()
        board.close()
