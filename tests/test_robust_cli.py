"""``maglab robust``: the JSON record, and bad input as one line with exit status 2."""

import json
from importlib.resources import files

import pyarrow.parquet as pq
import pytest

from maglab.cli.main import main


def test_robust_json_record(capsys):
    status = main(["robust", "--scenario", "default-1khz", "--samples", "30", "--duration", "0.6", "--seed", "2",
                   "--linear-samples", "3", "--json"])
    assert status == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("runs", "hold_fraction", "settling_time_s", "overshoot_pct", "worst", "sensitivity", "elapsed_s",
                "linear"):
        assert key in data
    assert data["runs"] == 30 and set(data["settling_time_s"]) == {"p50", "p90", "p99"}
    assert data["linear"]["runs"] == 3 and len(data["worst"]) == 5


def test_robust_text_two_designs(capsys, tmp_path):
    status = main(["robust", "--scenario", "default-1khz", "--design", "pd", "--design", "method-b-j21",
                   "--samples", "10", "--duration", "0.3", "--linear-samples", "0", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert status == 0 and "pd on default-1khz" in out and "method-b-j21 on default-1khz" in out
    assert len(json.loads((tmp_path / "robust.json").read_text())["results"]) == 2
    runs = pq.read_table(tmp_path / "runs-pd.parquet")
    assert runs.num_rows == 10 and "ball.mass_kg" in runs.column_names and "settling_time_2pct_s" in runs.column_names
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robust-method-b-j21.png", "robust-pd.png", "robust.json",
                                                         "runs-method-b-j21.parquet", "runs-pd.parquet"]
    assert (tmp_path / "robust-pd.png").read_bytes()[:4] == b"\x89PNG"


def test_non_physical_uncertainty_is_refused(capsys, tmp_path):
    path = tmp_path / "u.toml"
    path.write_text('[uncertainty]\n"ball.mass_kg" = { normal_sigma = 0.01 }\n')
    status = main(["robust", "--scenario", "default-1khz", "--samples", "5", "--uncertainty", str(path)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert "ball.mass_kg must stay > 0" in err


def test_bad_samples_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["robust", "--scenario", "default", "--samples", "0"])
    assert stop.value.code == 2
    assert "must be an integer >= 1" in capsys.readouterr().err


def test_lab_file_runs_its_designs(capsys, tmp_path):
    lab = tmp_path / "lab.toml"
    lab.write_text('rig = "mcgill-2015"\ndesigns = ["pd"]\n')
    status = main(["robust", str(lab), "--samples", "8", "--duration", "0.3", "--linear-samples", "0",
                   "--out", str(tmp_path / "out"), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and [r["design"] for r in data["results"]] == [
        "PD, step", "PD, disturbance", "Method B (thesis J21, reference), step",
        "Method B (thesis J21, reference), disturbance"]
    assert [r["scenario"] for r in data["results"]] == ["step", "disturbance"] * 2
    assert data["results"][1]["settling_time_s"] is None   # a force step has no reference step to settle from
    assert (tmp_path / "out" / "runs-method-b-thesis-j21-reference-disturbance.parquet").is_file()


def test_lab_file_and_scenario_together_is_one_message(capsys, tmp_path):
    lab = tmp_path / "lab.toml"
    lab.write_text('rig = "mcgill-2015"\n')
    assert main(["robust", str(lab), "--scenario", "default"]) == 2
    assert "a lab file or --scenario" in capsys.readouterr().err


def test_rig_file_with_a_non_physical_uncertainty_is_one_message(capsys, tmp_path):
    """The rig file's own table is checked when the rig loads: a mass that can reach zero is never simulated."""
    rig = tmp_path / "rig.toml"
    text = (files("maglab.rig") / "data" / "mcgill-2015.toml").read_text()
    rig.write_text(text.replace('"ball.mass_kg" = { percent = 5 }', '"ball.mass_kg" = { percent = [-100, 5] }'))
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(f'[scenario]\nname = "s"\nrig = "{rig}"\nduration_s = 0.1\n[controller]\ndesign = "pd"\n')
    status = main(["robust", "--scenario", str(scenario), "--samples", "5", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and not (tmp_path / "out").exists()
    assert "The 'uncertainty.ball.mass_kg' distribution of Rig reaches 0 (nominal 0.01085 -100 % .. +5 %)" in err
