"""`maglab identify ...`: the JSON contract, readable text, and the files written with --out."""

import json
import tomllib

import pytest

from maglab.cli.main import main
from maglab.rig import bundled_data_path, merge_fragment, read_rig_dict, rig_from_dict

MUDRY = str(bundled_data_path("mudry_force_field.csv"))


def _run(capsys, *argv):
    status = main(["identify", *argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_force_field_json_contract(capsys):
    status, out, err = _run(capsys, "force-field", MUDRY, "--tau", "0.022", "--resistance", "80", "--json")
    assert status == 0 and err == ""
    d = json.loads(out)
    for key in ("ki_N_per_A", "kz_N_per_m", "a_m", "delta_L_max_H", "L0_H", "gamma", "z0_m", "i0_A", "F0_N"):
        assert isinstance(d[key], float), key
    assert d["ki_N_per_A"] == pytest.approx(0.66, abs=0.01)
    assert d["kz_N_per_m"] == pytest.approx(12.1, abs=0.2)
    assert d["a_m"] == pytest.approx(0.0033, abs=0.0001)
    assert d["delta_L_max_H"] == pytest.approx(0.34, abs=0.01)
    assert d["gamma"] == pytest.approx(5.2, abs=0.1)
    assert d["L0_H"] == pytest.approx(1.76)
    assert (d["z0_m"], d["i0_A"], d["F0_N"]) == pytest.approx((0.017, 0.3, 0.122625))
    assert d["comparison"]["rms_direct_fit_N"] < d["comparison"]["rms_parabola_law_N"]


def test_force_field_operating_point_options(capsys):
    status, out, _ = _run(capsys, "force-field", MUDRY, "--z0", "0.022", "--i0", "0.45", "--json")
    d = json.loads(out)
    assert status == 0 and (d["z0_m"], d["i0_A"]) == (0.022, 0.45)
    assert d["L0_H"] is None and d["gamma"] is None  # no tau and R: L0 and gamma are not identifiable


def test_force_field_text_is_readable(capsys):
    status, out, _ = _run(capsys, "force-field", MUDRY, "--tau", "0.022", "--resistance", "80")
    assert status == 0
    assert "ki = 0.6579" in out and "z0 = 17 mm" in out and "gamma = L0/Delta L_max = 5.158" in out
    assert "NOT physical" in out  # the direct fit's a < 0 on Mudry's data is said, not hidden


EXAMPLES = [
    ("force-field", MUDRY, ["--tau", "0.022", "--resistance", "80"], "heig-vd-2008", ("magnet", "coil")),
    ("equilibrium", str(bundled_data_path("synthetic_mcgill_equilibrium.csv")), [], "mcgill-2015", ()),
    ("coil-step", str(bundled_data_path("synthetic_heig_coil_step.csv")), ["--voltage", "60", "--t-step", "0.005"],
     "heig-vd-2008", ()),
    ("driver", str(bundled_data_path("synthetic_mcgill_driver.csv")), [], "mcgill-2015", ()),
    ("sensor", str(bundled_data_path("synthetic_mcgill_sensor.csv")), ["--bandwidth-hz", "100"], "mcgill-2015",
     ("sensor",)),
]


@pytest.mark.parametrize("method, path, options, rig, replace", EXAMPLES, ids=[e[0] for e in EXAMPLES])
def test_out_writes_fragment_summary_and_plot(tmp_path, capsys, method, path, options, rig, replace):
    out = tmp_path / "out"
    status, stdout, err = _run(capsys, method, path, *options, "--out", str(out), "--json")
    assert status == 0 and err == ""
    summary = json.loads((out / f"{method}.json").read_text())
    assert summary == json.loads(stdout)
    assert (out / f"{method}_residuals.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fragment = tomllib.loads((out / f"{method}.toml").read_text())
    assert all(f"identified by maglab identify {method} from {path}" in text or "given" in text or "tau R" in text
               for text in fragment["sources"].values())
    rig_from_dict(merge_fragment(read_rig_dict(rig), fragment, replace))  # the merged rig validates
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"{method}.toml", f"{method}.json", f"{method}_residuals.png"])


def test_identify_without_method_is_a_usage_error(capsys):
    status, out, err = _run(capsys)
    assert status == 2 and "METHOD" in err


def test_unknown_option_value_exits_2(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["identify", "driver", MUDRY, "--mode", "both"])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_bare_name_of_a_shipped_example(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no such file here: the shipped example is used
    status, out, _ = _run(capsys, "force-field", "mudry_force_field.csv", "--json")
    assert status == 0 and json.loads(out)["file"] == MUDRY
    (tmp_path / "mudry_force_field.csv").write_text("gap_m,current_A\n")  # a local file of that name wins
    status, _, err = _run(capsys, "force-field", "mudry_force_field.csv")
    assert status == 2 and "missing column 'force_N'" in err
