"""``maglab run RUN.toml``: a run file names the controller (scenario, design or discretized JSON), backend,
duration, timing, limits, supervisor settings, soft start and faults; flags override it; bad input is one line
naming the field, exit status 2, nothing written."""

import json
import os
import signal

import numpy as np
import pytest

from maglab.cli.main import main
from maglab.rt import session
from maglab.rt.backends import DryBackend
from maglab.rt.log import COLUMN, read_log
from maglab.rt.session import plan_run
from maglab.sim.scenario import load_scenario

GOOD = """
[controller]
scenario = "default"

[run]
backend = "dry"
duration_s = 0.5
faults = ["nan@0.2"]
log_dir = "log"

[limits]
command_max_V = 5.0

[supervisor]
stuck_cycles = 30
max_rate_m_per_s = inf
"""


def write(tmp_path, text, name="run.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def run_json(capsys, *argv):
    status = main(["run", *argv, "--json"])
    return status, json.loads(capsys.readouterr().out)


def test_run_file_sets_every_part_of_the_run(tmp_path, capsys):
    status, data = run_json(capsys, write(tmp_path, GOOD))
    assert status is None or status == 0
    assert data["backend"] == "dry" and data["duration_s"] == 0.5 and data["samples_logged"] == 51
    assert data["limits"]["command_max_V"] == 5.0 and data["limits"]["stuck_cycles"] == 30
    assert data["limits"]["max_rate_m_per_s"] is None     # inf: the rate check off
    assert data["faults"][0]["kind"] == "nan" and data["faults"][0]["cycle"] == 20
    assert data["log_path"] == str(tmp_path / "log")     # relative to the run file
    assert read_log(tmp_path / "log").shape[0] == 51


def test_flags_override_the_run_file(tmp_path, capsys):
    _, data = run_json(capsys, write(tmp_path, GOOD), "--duration", "0.3", "--log-dir",
                            str(tmp_path / "other"), "--fault", "exception@0.1", "--warmup", "5")
    assert data["samples_logged"] == 31 and data["log_path"] == str(tmp_path / "other")
    assert [f["kind"] for f in data["faults"]] == ["controller_exception"] and data["faults"][0]["cycle"] == 10
    assert data["timing"]["warmup_cycles"] == 5 and data["limits"]["command_max_V"] == 5.0
    assert not (tmp_path / "log").exists()


def test_the_twin_clock_error_comes_from_the_run_file_or_the_flag(tmp_path, capsys):
    path = write(tmp_path, "[controller]\nscenario = 'default'\n[run]\nduration_s = 5.0\ntwin_clock_ppm = 2500\n"
                           "log_dir = 'log'\n")
    _, data = run_json(capsys, path)
    assert data["timing"]["sample_clock_ppm"] == pytest.approx(2500.0, abs=0.01)
    _, data = run_json(capsys, path, "--twin-clock-ppm", "-1000", "--log-dir", str(tmp_path / "flag"))
    assert data["timing"]["sample_clock_ppm"] == pytest.approx(-1000.0, abs=0.01)


def test_discretized_controller_json_runs_as_the_scenario_controller(tmp_path, capsys):
    """The scenario's own difference equation saved as JSON and named in [controller] gives the same run;
    its period becomes the run's."""
    deq = plan_run(load_scenario("default"), duration_s=0.4).setup.difference_equation
    (tmp_path / "c.json").write_text(json.dumps(deq.to_dict()))
    write(tmp_path, '[controller]\nscenario = "default"\n[run]\nduration_s = 0.4\nlog_dir = "a"\n', "a.toml")
    write(tmp_path, '[controller]\nscenario = "default-1khz"\ndiscretized = "c.json"\n'
                    '[run]\nduration_s = 0.4\nlog_dir = "b"\n', "b.toml")
    run_json(capsys, str(tmp_path / "a.toml"))
    _, data = run_json(capsys, str(tmp_path / "b.toml"))
    assert data["timing"]["period_s"] == 0.01           # from the JSON, not default-1khz's 1 ms
    a, b = read_log(tmp_path / "a"), read_log(tmp_path / "b")
    assert np.array_equal(a[:, COLUMN["command_V"]], b[:, COLUMN["command_V"]])


def test_named_design_replaces_the_scenario_controller(tmp_path, capsys):
    write(tmp_path, '[controller]\nscenario = "default-1khz"\ndesign = "pid"\n[run]\nduration_s = 0.3\n'
                    'log_dir = "pid"\n')
    _, pid = run_json(capsys, str(tmp_path / "run.toml"))
    run_json(capsys, "--scenario", "default-1khz", "--duration", "0.3", "--log-dir",
                         str(tmp_path / "thesis"))
    commands = [read_log(tmp_path / d)[:, COLUMN["command_V"]] for d in ("pid", "thesis")]
    assert pid["faults"] == [] and not np.allclose(commands[0], commands[1])


class _SignalAt30(DryBackend):
    def write(self, command_V, cycle, now_ns):
        super().write(command_V, cycle, now_ns)
        if cycle == 30:
            os.kill(os.getpid(), signal.SIGINT)


def test_until_stopped_runs_until_a_signal(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(session, "DryBackend", _SignalAt30)
    path = write(tmp_path, '[controller]\nscenario = "default"\n[run]\nuntil_stopped = true\nlog_dir = "u"\n')
    status, data = run_json(capsys, path)
    assert status == 130 and data["stopped_by"] == "SIGINT" and data["safe_state"]
    assert data["samples_logged"] == 32 and data["faults"][0]["kind"] == "signal"


BAD = {
    "unknown table": ("[controller]\nscenario = 'default'\n[foo]\nx = 1\n", "[foo]"),
    "unknown key": ("[controller]\nscenario = 'default'\n[run]\ndurration_s = 1.0\n", "run.durration_s"),
    "negative duration": ("[controller]\nscenario = 'default'\n[run]\nduration_s = -1.0\n", "'run.duration_s'"),
    "backend": ("[controller]\nscenario = 'default'\n[run]\nbackend = 'serialx'\n", "'run.backend'"),
    "no scenario": ("[run]\nduration_s = 1.0\n", "'controller.scenario'"),
    "unknown scenario": ("[controller]\nscenario = 'nope'\n", "'controller.scenario'"),
    "design": ("[controller]\nscenario = 'default'\ndesign = 'nope'\n", "'controller.design'"),
    "missing json": ("[controller]\nscenario = 'default'\ndiscretized = 'missing.json'\n",
                     "'controller.discretized'"),
    "both durations": ("[controller]\nscenario = 'default'\n[run]\nduration_s = 1.0\nuntil_stopped = true\n",
                       "'until_stopped"),
    "fault": ("[controller]\nscenario = 'default'\n[run]\nfaults = ['bogus@1']\n", "'run.faults'"),
    "cycles": ("[controller]\nscenario = 'default'\n[supervisor]\nstuck_cycles = 0\n", "'supervisor.stuck_cycles'"),
    "limit type": ("[controller]\nscenario = 'default'\n[limits]\ncommand_max_V = 'high'\n",
                   "'limits.command_max_V'"),
    "limit value": ("[controller]\nscenario = 'default'\n[limits]\ncommand_max_V = -20.0\n", "'command_max_V'"),
    "cpu": ("[controller]\nscenario = 'default'\n[timing]\ncpu = -1\n", "'timing.cpu'"),
    "toml": ("[controller\nscenario = 'default'\n", "not valid TOML"),
    "soft start": ("[controller]\nscenario = 'default'\n[soft_start]\nlift_off_s = -2\n", "'soft_start.lift_off_s'"),
    "twin clock": ("[controller]\nscenario = 'default'\n[run]\ntwin_clock_ppm = 1e6\n", "'run.twin_clock_ppm'"),
    "serial mode": ("[controller]\nscenario = 'default'\n[serial]\nmode = 'both'\n", "'serial.mode'"),
    "serial baud": ("[controller]\nscenario = 'default'\n[serial]\nbaud = 9.6\n", "'serial.baud'"),
    "serial key": ("[controller]\nscenario = 'default'\n[serial]\ndevice = '/dev/ttyACM0'\n", "serial.device"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_run_file_is_one_line_naming_the_field(tmp_path, capsys, case):
    text, field = BAD[case]
    path = write(tmp_path, text + "[run]\nlog_dir = 'log'\n" if "[run]" not in text else text)
    assert main(["run", path, "--log-dir", str(tmp_path / "log")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err, err
    assert not (tmp_path / "log").exists()


def test_the_serial_table_names_the_line_and_flags_override_it(tmp_path, capsys):
    """The run file's [serial] port is the one opened (here a device that does not exist: named, exit 2, no
    samples written); --port replaces it."""
    path = write(tmp_path, "[controller]\nscenario = 'default'\n[run]\nbackend = 'serial'\nlog_dir = 'log'\n"
                           f"[serial]\nport = '{tmp_path / 'ttyFILE'}'\nmode = 'controller'\nbaud = 115200\n")
    for extra, named in (([], "ttyFILE"), (["--port", str(tmp_path / "ttyFLAG")], "ttyFLAG")):
        assert main(["run", path, *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "could not be opened" in err and named in err, err
        assert not any((tmp_path / "log").glob("samples*"))


def test_no_run_file_and_no_scenario_is_an_error(capsys):
    assert main(["run"]) == 2
    assert "run file" in capsys.readouterr().err
