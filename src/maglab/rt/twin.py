"""The twin side of a real-time run: the nonlinear plant stepped one sample period at a time, its sensor and
DAC, the injected faults, and the link that carries its samples (shared by the dry backend and the emulator).

Conventions are the offline twin's (:mod:`maglab.sim.setup`): the sample ``k`` is taken at t_k = k T from the
state at t_k; the command answering it is held (ZOH) over [t_k, t_k+1]. The plant is integrated with a
fixed-step RK4 of ``n_substeps`` steps per period on :meth:`maglab.plant.MaglevPlant.constrained_derivatives`,
with inelastic stops at the magnet face and the support. State: gap z (m), velocity v (m/s), current i (A),
analog sensor output y (after the sensor's bandwidth, V or m).
"""

import dataclasses
import math
import struct
from dataclasses import dataclass

import numpy as np

from maglab.plant import MaglevPlant
from maglab.rt import protocol
from maglab.rt.errors import RealTimeError
from maglab.rt.faults import LinkFaults, SensorFaults, plant_factors
from maglab.rt.framing import FrameError
from maglab.sim import kernel as K
from maglab.sim.sensors import curve_output, quantize
from maglab.validate import check_real

MAX_CLOCK_PPM = 20_000.0   # a board's sample clock may be off by at most 2 % (a ceramic resonator: 0.5 %)


@dataclass(frozen=True)
class TwinConfig:
    """Everything the twin side needs, picklable (the emulator runs it in another process)."""

    rig: object
    period_s: float
    n_substeps: int
    x0: tuple                 # (z m, v m/s, i A, y sensor)
    u_initial_V: float        # the driver input held before the first command (the equilibrium's)
    safe_command_V: float
    curve: tuple              # (breakpoints_m, slopes, intercepts) arrays of the sensor calibration
    sensor_bandwidth_rad_s: float
    adc: tuple                # (low, high, bits)
    dac: tuple                # (low, high, bits)
    sensor_volts: bool
    force_N: np.ndarray       # per plant sample (the scenario's disturbances); the last value holds after the end
    mass_kg: np.ndarray
    noise: np.ndarray         # (n, 2) sensor noise per sample (channel 0 used)
    faults: tuple = ()
    silence_timeout_s: float = math.inf
    seed: int = 0
    clock_ppm: float = 0.0    # the board's sample clock error: samples period_s (1 + clock_ppm 1e-6) apart

    @property
    def sample_period_s(self):
        """The time between two samples on the host's clock (s), the plant advancing that long each time."""
        return self.period_s * (1.0 + self.clock_ppm * 1e-6)

    @classmethod
    def from_setup(cls, setup, safe_command_V, faults=(), silence_timeout_s=math.inf, clock_ppm=0.0):
        """The config of a prepared offline run (:class:`maglab.sim.setup.TwinSetup`); ``clock_ppm``: the board's
        sample clock error (ppm, |value| <= MAX_CLOCK_PPM), as a microcontroller's crystal or resonator."""
        clock = check_real(clock_ppm, "--twin-clock-ppm", "maglab run", RealTimeError, minimum=-MAX_CLOCK_PPM,
                           maximum=MAX_CLOCK_PPM)
        p, d = setup.params, setup.digital
        if p[K.P_DRV_WB] > 0.0 or p[K.P_RIPPLE_A] != 0.0 or d[K.D_COAXIAL] > 0.5 or setup.delay_samples:
            raise RealTimeError("The real-time twin does not model a driver bandwidth, supply ripple, coaxial "
                                "lasers or a sensor delay yet; remove them from the scenario for 'maglab run'.")
        if setup.tolerance_m > 0.0:
            raise RealTimeError("The real-time twin integrates with fixed substeps; remove "
                                "'integration.tolerance_m' from the scenario for 'maglab run'.")
        x = setup.x0
        return cls(rig=setup.rig, period_s=setup.period_s, n_substeps=setup.n_substeps,
                   x0=(float(x[0]), float(x[1]), float(x[2]), float(x[4])), u_initial_V=float(x[3]),
                   safe_command_V=float(safe_command_V),
                   curve=(setup.curve.breakpoints_m, setup.curve.slopes_V_per_m, setup.curve.intercepts_V),
                   sensor_bandwidth_rad_s=float(p[K.P_SENS_WB]), adc=(d[K.D_ADC_LO], d[K.D_ADC_HI],
                                                                      int(d[K.D_ADC_BITS])),
                   dac=(d[K.D_DAC_LO], d[K.D_DAC_HI], int(d[K.D_DAC_BITS])), sensor_volts=setup.sensor_unit == "V",
                   force_N=setup.force_N, mass_kg=setup.mass_kg, noise=setup.noise, faults=tuple(faults),
                   silence_timeout_s=silence_timeout_s, seed=setup.scenario.seed, clock_ppm=clock)


class TwinPlant:
    """The plant, sensor front end and DAC, advanced one sample period per :meth:`advance`."""

    def __init__(self, config):
        self.config = config
        self.state = np.array(config.x0, dtype=float)
        self._plants = {}
        self.u_V, self.dac_clipped = self._dac(config.u_initial_V)
        driver = config.rig.driver
        self._zero_input_V = driver.input_for(0.0)
        self._h = config.sample_period_s / config.n_substeps
        self._z_max = config.rig.z_max_m
        self.contact = 0
        self.driver_output = float(driver.output(self.u_V))
        self._derivative(self._plant(float(config.mass_kg[0])), self.state.copy(), self.u_V, 0.0, np.empty(4))
        self.sensor_output(0)  # the first calls of the compiled sensor blocks load them: not inside a tick

    def _dac(self, u_V):
        low, high, bits = self.config.dac
        value, clipped = quantize(float(u_V), low, high, bits)
        return float(value), bool(clipped)

    def set_command(self, u_V):
        """Latch ``u_V`` (V) into the DAC (clipped and quantized); held until the next command."""
        self.u_V, self.dac_clipped = self._dac(u_V)

    def _plant(self, mass_kg):
        plant = self._plants.get(mass_kg)
        if plant is None:
            plant = self._plants[mass_kg] = MaglevPlant(dataclasses.replace(self.config.rig, mass_kg=mass_kg))
        return plant

    def _derivative(self, plant, x, u_V, force_N, out):
        curve = self.config.curve
        out[:3] = plant.constrained_derivatives(x[:3], u_V, force_N)
        wb = self.config.sensor_bandwidth_rad_s
        out[3] = wb * (curve_output(x[0], curve[0], curve[1], curve[2]) - x[3]) if wb > 0.0 else 0.0

    def _stops(self, x):
        if x[0] <= 0.0:
            x[0] = 0.0
            x[1] = max(x[1], 0.0)
            return -1
        if x[0] >= self._z_max:
            x[0] = self._z_max
            x[1] = min(x[1], 0.0)
            return 1
        return 0

    def advance(self, k, gain_factor=1.0, added_mass_kg=0.0):
        """Integrate over [t_k, t_k+1] with the held command (driver output scaled by ``gain_factor``)."""
        cfg = self.config
        n = cfg.force_N.size
        force, mass = float(cfg.force_N[min(k, n - 1)]), float(cfg.mass_kg[min(k, n - 1)]) + added_mass_kg
        plant = self._plant(mass)
        u = self.u_V
        if gain_factor != 1.0:
            raw = (u - self._zero_input_V) * cfg.rig.driver.gain
            u = cfg.rig.driver.input_for(gain_factor * raw)
        self.driver_output = float(cfg.rig.driver.output(u))
        x, h = self.state, self._h
        k1, k2, k3, k4 = (np.empty(4) for _ in range(4))
        contact = self._stops(x.copy())
        for _ in range(cfg.n_substeps):
            self._derivative(plant, x, u, force, k1)
            self._derivative(plant, x + 0.5 * h * k1, u, force, k2)
            self._derivative(plant, x + 0.5 * h * k2, u, force, k3)
            self._derivative(plant, x + h * k3, u, force, k4)
            x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            touched = self._stops(x)
            contact = touched or contact
        self.contact = contact

    def sensor_output(self, k):
        """The ADC value of sample ``k`` (noise added, clipped, quantized) and whether it clipped."""
        cfg = self.config
        curve = cfg.curve
        analog = self.state[3] if cfg.sensor_bandwidth_rad_s > 0.0 else curve_output(self.state[0], *curve)
        noise = cfg.noise[min(k, cfg.noise.shape[0] - 1), 0]
        low, high, bits = cfg.adc
        value, clipped = quantize(float(analog + noise), low, high, bits)
        return float(value), bool(clipped)


class TwinEndpoint:
    """The twin behind a link. Its plant time runs on a grid ``origin + k T`` fixed by the first command: the
    command answering sample k (it carries k) is applied over [t_k, t_k+1] as soon as it arrives, which yields
    sample k + 1 (stamped with its plant time t_k+1). A command still missing at t_k+1 (host late or silent)
    leaves the held one in force for that period, as a DAC would. Before the first command the plant is frozen
    and sample 0 is repeated every period. A host silent for ``silence_timeout_s`` gets the coil off (the safe
    command), as a microcontroller's own timeout would. Produced samples go through the link-fault layer, which
    returns their deliveries as (due ns, bytes), never earlier than the sample's plant time plus any delay.
    """

    def __init__(self, config):
        self.config = config
        self.period_ns = round(config.sample_period_s * 1e9)
        self.plant = TwinPlant(config)
        self.sensor_faults = SensorFaults(config.faults, config.sensor_volts, config.adc[1], config.seed)
        self.link = LinkFaults(config.faults)
        self.k = 0
        self.origin_ns = None
        self.stopped = False
        self.last_command_ns = None
        self.silent = False
        self.commands_received = 0
        self.commands_late = 0
        self.frames_rejected = 0
        self._answered = False   # the command answering sample k has arrived
        self._first_stamp_ns = None

    @property
    def armed(self):
        return self.origin_ns is not None

    @property
    def time_s(self):
        """The plant's time: sample index times the period (s)."""
        return self.k * self.config.sample_period_s

    @property
    def next_deadline_ns(self):
        """When sample k + 1 is due even without a command (None before the first command)."""
        return None if self.origin_ns is None else self.origin_ns + (self.k + 1) * self.period_ns

    def receive(self, data, now_ns):
        """Handle one frame from the host (command or stop) received at ``now_ns``."""
        if self.link.link_down(self.time_s):
            return
        try:
            kind, _, fields = protocol.parse(data)
        except (FrameError, struct.error):
            self.frames_rejected += 1
            return
        if kind == protocol.KIND_STOP:
            self.stopped = True
            return
        if kind != protocol.KIND_COMMAND:
            return
        answered, command = fields
        if self.origin_ns is None and self._first_stamp_ns is not None:
            # the first command fixes the grid: sample 0 was the last one repeated
            self.origin_ns = now_ns - (now_ns - self._first_stamp_ns) % self.period_ns
        self.plant.set_command(command)
        self.silent = False
        self.last_command_ns = now_ns
        self.commands_received += 1
        if answered == self.k:
            self._answered = True
        else:
            self.commands_late += 1

    def frozen_sample(self, now_ns):
        """Before the first command: sample 0 again, stamped ``now_ns`` (the deliveries)."""
        if self._first_stamp_ns is None:
            self._first_stamp_ns = now_ns
        return self._emit(now_ns, now_ns)

    def produce(self, now_ns):
        """Advance the plant over [t_k, t_k+1] if its command arrived or t_k+1 has passed; the deliveries of the
        new sample (an empty list when there is nothing to produce yet)."""
        if self.origin_ns is None or not (self._answered or now_ns >= self.next_deadline_ns):
            return []
        cfg = self.config
        if not self._answered and not self.silent and \
                (now_ns - self.last_command_ns) * 1e-9 > cfg.silence_timeout_s:
            self.silent = True
            self.plant.set_command(cfg.safe_command_V)
        added, gain = plant_factors(cfg.faults, self.time_s, cfg.rig.mass_kg)
        self.plant.advance(self.k, gain, added)
        self.k += 1
        self._answered = False
        return self._emit(self.origin_ns + self.k * self.period_ns, now_ns)

    def _emit(self, stamp_ns, now_ns):
        sensor, adc_clipped = self.plant.sensor_output(self.k)
        sensor = self.sensor_faults.apply(self.time_s, sensor)
        status = (protocol.STATUS_HOST_SILENT if self.silent else 0) | \
            (protocol.STATUS_DAC_CLIPPED if self.plant.dac_clipped else 0) | \
            (protocol.STATUS_ADC_CLIPPED if adc_clipped else 0)
        x = self.plant.state
        frame = protocol.sample_frame(self.k, stamp_ns, sensor, float(x[2]), float(x[0]), self.plant.driver_output,
                                      self.plant.contact, status)
        return [(max(due, now_ns), packet) for due, packet in self.link.transmit(frame, stamp_ns, self.time_s)]
