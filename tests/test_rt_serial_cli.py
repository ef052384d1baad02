"""``maglab firmware`` and ``maglab run --backend serial``: what they write, and bad input as one line, exit 2,
nothing written."""

import json

import pytest

from maglab.rt.firmware import FirmwareDesign, signature
from maglab.rt.session import plan_run
from maglab.sim.scenario import load_scenario
from tests.conftest import run_cli


def test_firmware_writes_the_sources_with_this_plans_signature(capsys, tmp_path):
    status, out, err = run_cli(capsys, "firmware", "--scenario", "default", "--out", str(tmp_path / "fw"),
                               "--timeout-ms", "80", "--json")
    assert status in (0, None) and not err
    result = json.loads(out)
    expected = signature(FirmwareDesign.from_plan(plan_run(load_scenario("default")), timeout_s=0.08))
    assert result["signature"] == f"0x{expected:04X}" and result["timeout_s"] == 0.08
    config = (tmp_path / "fw" / "maglab_fw_config.h").read_text()
    assert f"#define FW_SIGNATURE 0x{expected:04X}u" in config and "#define FW_TIMEOUT_US 80000UL" in config
    assert sorted(p.name for p in (tmp_path / "fw").iterdir()) == sorted(p.split("/")[-1]
                                                                        for p in result["written"])


@pytest.mark.parametrize("argv, message", [
    (["firmware", "--scenario", "default", "--out", "FILE"], "The '--out' option must be a directory"),
    (["firmware", "--scenario", "default", "--out", "OUT", "--timeout-ms", "5"], "'--timeout-ms' parameter"),
    (["firmware", "--scenario", "default", "--out", "OUT", "--baud", "0"], "'--baud' parameter"),
    (["firmware", "--scenario", "no-such-scenario", "--out", "OUT"], "no-such-scenario"),
    (["run", "--scenario", "default", "--backend", "serial", "--log-dir", "OUT"], "'--port' option is required"),
    (["run", "--scenario", "default", "--port", "/dev/null", "--log-dir", "OUT"], "'--port' option needs"),
    (["run", "--scenario", "default", "--backend", "serial", "--port", "/dev/ttyNOPE", "--fault", "nan@0.1",
      "--log-dir", "OUT"], "injects only 'link'"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(capsys, tmp_path, argv, message):
    (tmp_path / "FILE").write_text("x")
    argv = [str(tmp_path / a) if a in ("OUT", "FILE") else a for a in argv]
    status, _, err = run_cli(capsys, *argv)
    assert status == 2 and message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "OUT").exists() and (tmp_path / "FILE").read_text() == "x"


def test_a_port_that_cannot_be_opened_is_named(capsys, tmp_path):
    status, _, err = run_cli(capsys, "run", "--scenario", "default", "--backend", "serial", "--port",
                               str(tmp_path / "ttyNOPE"), "--log-dir", str(tmp_path / "log"))
    assert status == 2 and "'--port' parameter" in err and "ttyNOPE" in err and "Traceback" not in err
    assert not any((tmp_path / "log").glob("samples*"))
