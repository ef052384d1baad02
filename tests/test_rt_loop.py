"""The cycle loop on a fake clock (overrun policy, escalation, timing statistics), the watchdog thread on the
real clock, the run log's loss accounting and formats, and the ``maglab run --json`` contract."""

import json
import threading
import time

import numpy as np
import pytest

from maglab.cli.main import main
from maglab.discrete import DifferenceEquationRunner
from maglab.rt.backends import DryBackend
from maglab.rt.clock import FakeClock, MonotonicClock
from maglab.rt.errors import RealTimeError
from maglab.rt.log import COLUMN, RunLog, read_log
from maglab.rt.runner import ControlLaw, Loop, Watchdog, timing_statistics
from maglab.rt.session import execute, plan_run
from maglab.rt.supervisor import Supervisor
from maglab.sim.scenario import load_scenario


class SlowDry(DryBackend):
    """The dry twin whose writes take ``cost_ns`` of fake time at the given cycles (a slow controller)."""

    def __init__(self, config, clock, slow_cycles, cost_ns):
        super().__init__(config)
        self.clock, self.slow, self.cost = clock, set(slow_cycles), cost_ns

    def write(self, command_V, cycle, now_ns):
        super().write(command_V, cycle, now_ns)
        if cycle in self.slow:
            self.clock.advance(self.cost)


def loop_run(tmp_path, slow_cycles, cost_ns, scenario="default-1khz", duration_s=0.5, log=None, **options):
    plan = plan_run(load_scenario(scenario), duration_s=duration_s, **options)
    setup = plan.setup
    clock = FakeClock()
    law = ControlLaw(DifferenceEquationRunner(setup.difference_equation), setup.reference_m,
                     setup.operating_point.driver_input_V,
                     (setup.curve.breakpoints_m, setup.curve.slopes_V_per_m, setup.curve.intercepts_V))
    log = log or RunLog(tmp_path / "log")
    loop = Loop(SlowDry(plan.twin, clock, slow_cycles, cost_ns), law, Supervisor(plan.limits, setup.period_s),
                clock, plan.options, log)
    result = loop.run()
    log.close(result.faults)
    return plan, result, read_log(log.folder)


def test_overrun_skips_to_the_next_aligned_deadline(tmp_path):
    """Cycle 100 takes 2.5 ms of a 1 ms period: cycles 101 and 102 are skipped (no burst), 103 runs on time."""
    _, result, rows = loop_run(tmp_path, {100}, 2_500_000)
    assert result.overruns == 1 and result.missed_cycles == 2 and not result.faults
    cycles = rows[:, COLUMN["cycle"]].astype(int)
    assert 101 not in cycles and 102 not in cycles
    k = int(np.flatnonzero(cycles == 103)[0])
    assert rows[k, COLUMN["lateness_s"]] == 0.0 and rows[k, COLUMN["sample_seq"]] == 103
    timing = timing_statistics(result)
    assert timing["overruns"] == 1 and timing["missed_cycles"] == 2
    assert timing["overruns_after_warmup"] == 1 and timing["missed_cycles_after_warmup"] == 2   # cycle 100 >= 100
    assert timing["period_max_s"] == pytest.approx(0.003)   # the skipped deadlines show in the period
    assert timing["jitter_max_s"] == 0.0


def test_consecutive_overruns_escalate_to_a_fault(tmp_path):
    """Five overruns in a row (overrun_consecutive = 5) latch fault 'overrun'."""
    slow = {200, 202, 204, 206, 208, 210}
    _, result, _ = loop_run(tmp_path, slow, 1_200_000)
    assert [f.kind for f in result.faults] == ["overrun"] and result.faults[0].cycle == 208
    assert result.safe_state


def test_overruns_per_second_escalate_to_a_fault(tmp_path):
    """Isolated overruns, one every 40 cycles (never two in a row): the 20th within one second trips."""
    slow = set(range(50, 2000, 40))
    _, result, _ = loop_run(tmp_path, slow, 1_200_000, duration_s=1.5, overrun_consecutive=5)
    assert [f.kind for f in result.faults] == ["overrun"]
    assert result.faults[0].cycle == 50 + 19 * 40


def test_ring_overflow_is_counted_not_silent(tmp_path):
    log = RunLog(tmp_path / "small", capacity=8, flush_interval_s=60.0)
    _, result, rows = loop_run(tmp_path, set(), 0, log=log, duration_s=0.1)
    assert log.lost == result.executed - 8 and rows.shape[0] == 8
    assert np.array_equal(rows[:, COLUMN["cycle"]], np.arange(8))


def test_csv_log_and_refusal_to_overwrite(tmp_path):
    plan = plan_run(load_scenario("default"), duration_s=0.2)
    result = execute(plan, "dry", log_dir=tmp_path / "csv", log_format="csv")
    rows = read_log(tmp_path / "csv")
    assert result["log_path"].endswith("samples.csv") and rows.shape[0] == result["samples_logged"] == 21
    with pytest.raises(RealTimeError, match="already holds"):
        execute(plan, "dry", log_dir=tmp_path / "csv", log_format="csv")


def test_watchdog_thread_catches_a_real_stall(tmp_path):
    """Real clock, the in-process twin at 1 kHz, a 20 ms sleep in the first cycle from 0.1 s on: the watchdog
    thread (10 ms) latches the safe state during the stall and writes the coil-off command itself. (On a loaded
    machine an earlier timing fault may latch first; the safe-state checks then hold from that fault.)"""
    plan = plan_run(load_scenario("default-1khz"), duration_s=0.3, faults=["stall@0.1"])
    result = execute(plan, "dry", log_dir=tmp_path / "wd", clock=MonotonicClock())
    faults = result["faults"]
    assert faults and result["safe_state"]
    first = faults[0]
    rows = read_log(tmp_path / "wd")
    command = rows[:, COLUMN["command_V"]]
    assert np.all(command[rows[:, COLUMN["cycle"]] >= first["cycle"]] == plan.limits.safe_command_V)
    if first["cycle"] < 100:   # a machine stall latched a timing fault before the injected one
        assert first["kind"] in ("stale", "watchdog", "overrun")
        return
    assert first["kind"] == "watchdog" and 100 <= first["cycle"] <= 120


def test_run_json_contract(tmp_path, capsys):
    status = main(["run", "--scenario", "default", "--backend", "dry", "--duration", "0.5", "--fault", "nan@0.2",
                   "--log-dir", str(tmp_path / "cli"), "--json"])
    assert status is None or status == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["timing"]) >= {"period_s", "period_mean_s", "jitter_p50_s", "jitter_p99_s", "jitter_p999_s",
                                   "jitter_max_s", "execution_p99_s", "overruns", "missed_cycles",
                                   "warmup_cycles", "scheduling"}
    assert data["faults"][0] == {"kind": "nan", "cycle": 20, "time_s": pytest.approx(0.2), "safe_state_cycle": 20,
                                 "detail": "reading nan"}
    assert data["safe_state"] is True and data["samples_logged"] == 51 and data["samples_lost"] == 0
    assert {"settling_time_2pct_s", "levitated", "peak_current_A"} <= set(data["metrics"])


def test_run_bad_input_is_one_line(tmp_path, capsys):
    assert main(["run", "--scenario", "default", "--duration", "-1", "--log-dir", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'--duration'" in err
    assert not (tmp_path / "x").exists()


class _Recorder:
    def __init__(self):
        self.writes = []

    def write(self, command_V, cycle, now_ns):
        self.writes.append((command_V, cycle))


class _StoppedLoop:
    """What the watchdog sees of a loop that stopped at cycle 42."""

    def __init__(self, supervisor, clock):
        self.supervisor, self.backend = supervisor, _Recorder()
        self.running, self.cycle, self.heartbeat_ns = True, 42, clock.now_ns()
        self.write_lock = threading.Lock()


def test_watchdog_thread_forces_the_safe_state_when_the_loop_stops():
    """The thread alone, on the real clock, against a loop that never completes another cycle."""
    plan = plan_run(load_scenario("default-1khz"), duration_s=0.1)
    clock = MonotonicClock()
    supervisor = Supervisor(plan.limits, plan.setup.period_s)
    supervisor.reset(start_ns=clock.now_ns(), command_V=0.46)
    loop = _StoppedLoop(supervisor, clock)
    watchdog = Watchdog(loop, timeout_ns=10_000_000)
    watchdog.start(clock)
    deadline = time.monotonic() + 5.0
    while not supervisor.latched and time.monotonic() < deadline:
        time.sleep(0.001)
    watchdog.stop()
    assert supervisor.latched and supervisor.events[0].kind == "watchdog" and supervisor.events[0].cycle == 42
    assert supervisor.events[0].time_s >= 0.010
    assert loop.backend.writes == [(plan.limits.safe_command_V, 42)]


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_writer_process_writes_every_row_from_shared_memory(tmp_path, fmt):
    """The real-time runs' writer: a process reading the ring from shared memory writes every committed row, in
    order, and reports nothing lost."""
    log = RunLog(tmp_path / fmt, fmt, capacity=64, chunk_rows=16, flush_interval_s=0.01, process=True)
    log.start()
    for k in range(200):              # more rows than the ring holds: the writer has to keep up
        while (i := log.slot()) < 0:
            log.lost -= 1             # the ring is full: wait for the writer (a test, not the loop)
            time.sleep(0.001)
        log.ring[i, :] = k
        log.commit()
    log.close()
    rows = read_log(tmp_path / fmt)
    assert log.error is None and log.lost == 0 and log.written == 200
    assert np.array_equal(rows[:, COLUMN["cycle"]], np.arange(200))
