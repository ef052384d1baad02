"""Run files for ``maglab run RUN.toml``: the controller, backend, period, duration, timing, limits, supervisor
settings, soft start and faults of a run, validated as a whole before anything runs or is written.

Tables and keys (every key optional except ``controller.scenario``; docs/real-time.md has an example):

- ``[controller]`` ``scenario`` (bundled name or TOML path: the rig, sensor, reference and, unless replaced,
  the controller), and at most one of ``design`` (a named design, see :mod:`maglab.sim.designs`) or
  ``discretized`` (a difference-equation JSON, as written by ``maglab discretize --c-out``).
- ``[run]`` ``backend``, ``duration_s`` or ``until_stopped = true``, ``period_s`` (replaces the scenario's),
  ``warmup_cycles``, ``log_dir``, ``log_format``, ``faults`` (a list of "KIND@TIME_S[:VALUE]"), ``twin_clock_ppm``
  (the twin's sample clock error, a board's crystal rehearsed).
- ``[timing]`` ``spin_us``, ``fifo_priority``, ``cpu``, ``lock_memory``, ``halt_poll_us``, ``watchdog_ms``,
  ``overrun_consecutive``, ``overrun_per_second``, ``normal`` (no real-time scheduling by default).
- ``[limits]`` the output and coil limits and ``[supervisor]`` the checks: :class:`SafetyLimits` fields.
- ``[soft_start]`` ``lift_off_s``, ``landing_s``, ``settle_s``.
- ``[serial]`` (backend ``serial``) ``port`` (the device), ``mode`` (``io`` or ``controller``), ``baud``.

Paths are relative to the run file's folder. Every error names the table, the key and the value.
"""

import json
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from maglab.discrete import DifferenceEquation
from maglab.errors import MaglabError
from maglab.rt.errors import RealTimeError
from maglab.rt.faults import parse_fault
from maglab.rt.log import FORMATS
from maglab.rt.serial_backend import MODES
from maglab.rt.session import BACKENDS
from maglab.rt.softstart import SoftStart
from maglab.rt.supervisor import SafetyLimits
from maglab.rt.twin import MAX_CLOCK_PPM
from maglab.sim.designs import DESIGN_NAMES, design_controller
from maglab.sim.scenario import load_scenario
from maglab.sim.setup import MAX_SAMPLES
from maglab.validate import check_choice, check_int, check_real

UNTIL_STOPPED_MAX_S = 3600.0   # "until stopped" runs at most this long (and at most MAX_SAMPLES cycles)
LIMIT_KEYS = ("gap_min_m", "gap_max_m", "command_min_V", "command_max_V", "safe_command_V", "max_slew_V_per_s",
              "continuous_current_A", "i2t_limit_A2s")
SUPERVISOR_KEYS = tuple(f.name for f in fields(SafetyLimits) if f.name not in LIMIT_KEYS)
TIMING_KEYS = {"spin_us": "real", "fifo_priority": "int", "cpu": "int", "lock_memory": "bool",
               "halt_poll_us": "real", "watchdog_ms": "real", "overrun_consecutive": "int", "overrun_per_second": "int", "normal": "bool"}
RUN_KEYS = ("backend", "duration_s", "until_stopped", "period_s", "warmup_cycles", "log_dir", "log_format",
            "faults", "twin_clock_ppm")
TABLES = {"controller": ("scenario", "design", "discretized"), "run": RUN_KEYS, "timing": tuple(TIMING_KEYS),
          "limits": LIMIT_KEYS, "supervisor": SUPERVISOR_KEYS, "soft_start": ("lift_off_s", "landing_s", "settle_s"),
          "serial": ("port", "mode", "baud")}


@dataclass(frozen=True)
class RunFile:
    """A validated run file; None where it says nothing (the CLI's flags and the defaults then apply)."""

    path: Path
    scenario: object          # maglab.sim.scenario.Scenario, its period replaced by run.period_s
    controller: object        # None (the scenario's), a continuous TF (design) or a DifferenceEquation
    backend: str | None
    duration_s: float | None
    until_stopped: bool
    warmup_cycles: int | None
    log_dir: Path | None
    log_format: str | None
    faults: tuple
    twin_clock_ppm: float | None
    loop_options: dict        # RunOptions keywords
    normal: bool              # timing.normal: no real-time scheduling by default (maglab run --normal)
    limits: dict              # SafetyLimits fields
    soft_start: SoftStart | None
    serial: dict              # [serial] port, mode, baud as given (the CLI's flags and defaults fill the rest)


class _Reader:
    """Checks of one run file's values, with messages naming 'table.key' and the file."""

    def __init__(self, path, data):
        self.path, self.data = path, data
        self.owner = f"run file '{path}'"

    def fail(self, name, requirement, value):
        raise RealTimeError(f"The '{name}' parameter of {self.owner} must be {requirement}. Got {value!r} instead.")

    def table(self, name):
        table = self.data.get(name, {})
        if not isinstance(table, dict):
            self.fail(name, "a table", table)
        for key in table:
            if key not in TABLES[name]:
                raise RealTimeError(f"Unknown key '{name}.{key}' in {self.owner}; the [{name}] keys are "
                                    f"{', '.join(TABLES[name])}.")
        return table

    def check(self, name, value, kind, minimum=None, strict_min=False):
        if kind == "bool":
            if not isinstance(value, bool):
                self.fail(name, "true or false", value)
            return value
        if kind == "int":
            return check_int(value, name, self.owner, RealTimeError, minimum=minimum)
        if kind == "str":
            if not isinstance(value, str) or not value.strip():
                self.fail(name, "a non-empty string", value)
            return value
        return check_real(value, name, self.owner, RealTimeError, minimum=minimum, strict_min=strict_min)

    def file(self, name, value):
        path = self.path.parent / self.check(name, value, "str")
        if not path.is_file():
            raise RealTimeError(f"The '{name}' file of {self.owner} was not found: '{path}'.")
        return path


def _controller(reader, table, scenario):
    """(scenario, controller) from [controller]: the scenario's own controller, a named design or a JSON."""
    if "design" in table and "discretized" in table:
        raise RealTimeError(f"The [controller] table of {reader.owner} may name 'design' or 'discretized', "
                            "not both.")
    if "design" in table:
        name = check_choice(table["design"], "controller.design", reader.owner, DESIGN_NAMES, RealTimeError)
        z0 = scenario.operating_point.get("z0_m", scenario.rig.z0_m)
        return scenario, design_controller(name, scenario.rig, z0)
    if "discretized" in table:
        path = reader.file("controller.discretized", table["discretized"])
        try:
            deq = DifferenceEquation.from_dict(json.loads(path.read_text()))
        except (ValueError, UnicodeDecodeError) as error:
            raise RealTimeError(f"The 'controller.discretized' file '{path}' of {reader.owner} is not valid "
                                f"JSON: {error}") from None
        except MaglabError as error:
            raise RealTimeError(f"The 'controller.discretized' file '{path}' of {reader.owner}: {error}") from None
        period = scenario.sampling.get("period_s", scenario.rig.sample_period_s)
        if "period_s" not in reader.data.get("run", {}):
            scenario = scenario.replace(sampling={"period_s": deq.period_s})
        elif not math.isclose(period, deq.period_s, rel_tol=1e-9):
            reader.fail("run.period_s", f"the discretized controller's period ({deq.period_s:g} s)", period)
        return scenario, deq
    return scenario, None


def _serial(reader, table):
    """The [serial] table's values, checked."""
    out = {}
    if "port" in table:
        out["port"] = reader.check("serial.port", table["port"], "str")
    if "mode" in table:
        out["mode"] = check_choice(table["mode"], "serial.mode", reader.owner, MODES, RealTimeError)
    if "baud" in table:
        out["baud"] = reader.check("serial.baud", table["baud"], "int", minimum=300)
    return out


def load_run_file(path):
    """Read and validate the run file at ``path``; a :class:`RunFile`, or a RealTimeError naming the field."""
    path = Path(path)
    if not path.is_file():
        raise RealTimeError(f"Run file not found: '{path}'.")
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise RealTimeError(f"Run file '{path}' is not valid TOML: {error}") from None
    reader = _Reader(path, data)
    for name in data:
        if name not in TABLES:
            raise RealTimeError(f"Unknown table [{name}] in {reader.owner}; the tables are "
                                f"{', '.join(TABLES)}.")
    control, run, timing = reader.table("controller"), reader.table("run"), reader.table("timing")
    if "scenario" not in control:
        raise RealTimeError(f"The 'controller.scenario' parameter of {reader.owner} is required (a bundled "
                            "scenario name or a scenario TOML path).")
    name = reader.check("controller.scenario", control["scenario"], "str")
    local = path.parent / name
    try:
        scenario = load_scenario(local if name.endswith(".toml") or local.exists() else name)
        if "period_s" in run:
            period = reader.check("run.period_s", run["period_s"], "real", minimum=0.0, strict_min=True)
            scenario = scenario.replace(sampling={"period_s": period})
    except MaglabError as error:
        raise RealTimeError(f"The 'controller.scenario' of {reader.owner}: {error}") from None
    scenario, controller = _controller(reader, control, scenario)
    if "duration_s" in run and run.get("until_stopped", False):
        raise RealTimeError(f"The [run] table of {reader.owner} may give 'duration_s' or 'until_stopped = true', "
                            "not both.")
    until_stopped = reader.check("run.until_stopped", run.get("until_stopped", False), "bool")
    duration = reader.check("run.duration_s", run["duration_s"], "real", minimum=0.0, strict_min=True) \
        if "duration_s" in run else None
    if until_stopped:
        period = scenario.sampling.get("period_s", scenario.rig.sample_period_s)
        duration = min(UNTIL_STOPPED_MAX_S, (MAX_SAMPLES - 1) * period)
    backend = check_choice(run["backend"], "run.backend", reader.owner, BACKENDS, RealTimeError) \
        if "backend" in run else None
    faults = run.get("faults", [])
    if not isinstance(faults, list):
        reader.fail("run.faults", "a list of 'KIND@TIME_S[:VALUE]' strings", faults)
    try:
        faults = tuple(parse_fault(reader.check(f"run.faults[{j}]", f, "str")) for j, f in enumerate(faults))
    except RealTimeError as error:
        raise RealTimeError(f"The 'run.faults' of {reader.owner}: {error}") from None
    log_format = check_choice(run["log_format"], "run.log_format", reader.owner, FORMATS, RealTimeError) \
        if "log_format" in run else None
    options = {}
    for key, kind in TIMING_KEYS.items():
        if key == "normal":
            continue
        if key in timing:
            value = reader.check(f"timing.{key}", timing[key], kind, minimum=0 if kind != "bool" else None)
            options["watchdog_timeout_s" if key == "watchdog_ms" else key] = \
                value * 1e-3 if key == "watchdog_ms" else value
    limits = {}
    for table_name in ("limits", "supervisor"):
        for key, value in reader.table(table_name).items():
            if key == "stops_m":
                if not isinstance(value, list):
                    reader.fail(f"{table_name}.{key}", "a list of gaps (m)", value)
                value = tuple(reader.check(f"{table_name}.{key}[{j}]", v, "real") for j, v in enumerate(value))
            elif key.endswith("_cycles"):
                value = reader.check(f"{table_name}.{key}", value, "int", minimum=1)
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
                reader.fail(f"{table_name}.{key}", "a number (inf allowed where a check may be off)", value)
            limits[key] = value
    serial = _serial(reader, reader.table("serial"))
    soft = reader.table("soft_start")
    soft_start = SoftStart(**{k: reader.check(f"soft_start.{k}", v, "real", minimum=0.0) for k, v in soft.items()}) \
        if soft else None
    return RunFile(path=path, scenario=scenario, controller=controller, backend=backend, duration_s=duration,
                   until_stopped=until_stopped,
                   warmup_cycles=reader.check("run.warmup_cycles", run["warmup_cycles"], "int", minimum=0)
                   if "warmup_cycles" in run else None,
                   log_dir=path.parent / reader.check("run.log_dir", run["log_dir"], "str") if "log_dir" in run
                   else None, log_format=log_format, faults=faults, loop_options=options,
                   twin_clock_ppm=check_real(run["twin_clock_ppm"], "run.twin_clock_ppm", reader.owner, RealTimeError,
                                             minimum=-MAX_CLOCK_PPM, maximum=MAX_CLOCK_PPM)
                   if "twin_clock_ppm" in run else None,
                   normal=reader.check("timing.normal", timing.get("normal", False), "bool"), limits=limits,
                   soft_start=soft_start, serial=serial)
