"""Rig files: bundled rigs load, parameterizations convert both ways, bad files get one clear message."""

import json
import math

import pytest
import tomli_w
from hypothesis import given
from hypothesis import strategies as st

from maglab.cli.main import main
from maglab.errors import RigError
from maglab.rig import bundled_rig_names, load_rig, mudry_to_thesis, rig_from_dict, thesis_to_mudry
from tests.conftest import rig_dict_with


def test_bundled_rigs_load_and_record_sources():
    assert {"mcgill-2015", "heig-vd-2008"} <= set(bundled_rig_names())
    for name in bundled_rig_names():
        rig = load_rig(name)
        assert rig.name == name
        assert "magnet.L0_H" in rig.sources and "ball.mass_kg" in rig.sources


def test_heig_vd_rig_keeps_mudry_parameters():
    magnet = load_rig("heig-vd-2008").magnet
    assert magnet.gamma == pytest.approx(5.2)
    assert magnet.a_m == pytest.approx(0.0033)
    assert magnet.delta_L_max_H == pytest.approx(0.34, abs=0.005)     # Mudry (26)


@given(L0=st.floats(0.01, 10.0), gamma=st.floats(1.0, 100.0), a=st.floats(1e-4, 0.1))
def test_parameterizations_round_trip(L0, gamma, a):
    back = thesis_to_mudry(*mudry_to_thesis(L0, gamma, a))
    assert back == pytest.approx((L0, gamma, a), rel=1e-12)


def test_mcgill_k1_k2_from_the_equilibrium_line():
    alpha0, alpha1 = 0.9857, 67.5034           # thesis 3.3
    magnet = load_rig("mcgill-2015").magnet
    assert magnet.k1_H_m == pytest.approx(2 / alpha1**2, rel=1e-4)
    assert magnet.k2_m == pytest.approx(alpha0 / alpha1, rel=1e-3)


BAD_FILES = [
    ("missing", lambda d: d["ball"].pop("mass_kg"), "ball.mass_kg"),
    ("negative", lambda d: d["ball"].__setitem__("mass_kg", -0.01), "ball.mass_kg"),
    ("non-finite", lambda d: d["coil"].__setitem__("resistance_ohm", math.inf), "coil.resistance_ohm"),
    ("nan", lambda d: d["magnet"].__setitem__("k2_m", math.nan), "magnet.k2_m"),
    ("mistyped", lambda d: d["driver"].__setitem__("gain_V_per_V", "24.66"), "driver.gain_V_per_V"),
    ("unknown key", lambda d: d["magnet"].__setitem__("L0_mH", 115.0), "magnet.L0_mH"),
    ("unknown table", lambda d: d.__setitem__("extras", {"x": 1}), "rig.extras"),
    ("bad law", lambda d: d["magnet"].__setitem__("law", "magic"), "magnet.law"),
    ("z0 outside travel", lambda d: d["operating_point"].__setitem__("z0_m", 0.05), "operating_point.z0_m"),
    ("both parameterizations", lambda d: d["magnet"].__setitem__("gamma", 5.0), "[magnet]"),
    ("non-monotonic sensor", lambda d: d["sensor"].__setitem__("slopes_V_per_m", [-44.7, 10.0, -11.7]),
     "sensor.slopes_V_per_m"),
    ("driver limits", lambda d: d["driver"].__setitem__("output_max_V", -1.0), "driver.output_max_V"),
]


@pytest.mark.parametrize("label,mutate,field", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_rig_file_names_the_field(label, mutate, field):
    data = rig_dict_with()
    mutate(data)
    with pytest.raises(RigError) as info:
        rig_from_dict(data)
    assert field in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("label,mutate,field", BAD_FILES[:6], ids=[b[0] for b in BAD_FILES[:6]])
def test_cli_reports_bad_rig_file_with_exit_2(tmp_path, capsys, label, mutate, field):
    data = rig_dict_with()
    mutate(data)
    path = tmp_path / "bad.toml"
    path.write_text(_toml_text(data))
    before = set(tmp_path.iterdir())
    assert main(["linearize", "--rig", str(path), "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert field in err and "Traceback" not in err and err.count("\n") == 1
    assert set(tmp_path.iterdir()) == before


def _toml_text(data):
    """TOML text that also carries nan/inf (tomli_w refuses to write them)."""
    def fix(value):
        if isinstance(value, float) and not math.isfinite(value):
            return f"__{value}__"
        if isinstance(value, dict):
            return {k: fix(v) for k, v in value.items()}
        return value
    text = tomli_w.dumps(fix(data))
    return text.replace('"__inf__"', "inf").replace('"__nan__"', "nan")


@pytest.mark.parametrize("z0", ["0.0", "-0.001", "0.02", "0.5"])
def test_operating_point_outside_travel_is_rejected(capsys, z0):
    assert main(["linearize", "--z0", z0]) == 2
    err = capsys.readouterr().err
    assert "z0_m" in err and z0.rstrip("0").rstrip(".") in err


def test_unknown_rig_name(capsys):
    assert main(["rig", "show", "no-such-rig"]) == 2
    assert "no-such-rig" in capsys.readouterr().err


def test_linearize_json_contract(capsys):
    assert main(["linearize", "--rig", "mcgill-2015", "--z0", "0.006", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) >= {"poles", "zeros", "gain", "operating_point", "state_space"}
    assert set(result["operating_point"]) == {"z0_m", "i0_A", "coil_voltage_V", "driver_input_V"}
    assert set(result["state_space"]) == {"A", "B", "C", "D"}
    assert sorted(result["poles"]) == pytest.approx([-184.378, -31.3407, 30.5122], rel=1e-3)
    assert result["gain"] == pytest.approx(-7817.5, rel=1e-2)


def test_rig_show_json_has_both_parameterizations(capsys):
    assert main(["rig", "show", "mcgill-2015", "--json"]) == 0
    magnet = json.loads(capsys.readouterr().out)["magnet"]
    assert {"L0_H", "k1_H_m", "k2_m", "gamma", "a_m"} <= set(magnet)


def test_merge_fragment_updates_or_replaces_tables():
    from maglab.rig import merge_fragment, read_rig_dict

    base = read_rig_dict("mcgill-2015")
    fragment = {"coil": {"resistance_ohm": 30.0}, "sensor": {"kind": "laser", "breakpoints_m": [],
                                                             "slopes_V_per_m": [100.0], "intercepts_V": [0.0],
                                                             "bandwidth_Hz": 2400.0},
                "sources": {"coil.resistance_ohm": "identified", "sensor.slopes_V_per_m": "identified"}}
    merged = merge_fragment(base, fragment, replace=("sensor",))
    rig = rig_from_dict(merged)
    assert rig.coil_resistance_ohm == 30.0 and rig.magnet.k2_m == pytest.approx(0.0146)
    assert rig.sensor.kind == "laser" and rig.sensor.slopes_V_per_m == (100.0,)
    assert "sensor.breakpoints_m" not in merged["sources"] and merged["sources"]["coil.resistance_ohm"] == "identified"
    assert base["coil"]["resistance_ohm"] == 25.267          # the input is not modified
