"""``maglab analyze``: text states the band, --json follows the contract, --rig/--z0, plots, one-line errors."""

import json
import xml.dom.minidom

import pytest

from maglab.cli.main import main
from tests.conftest import run_cli as run

LOOP = "80*(490/(s+490))^3/(s-30.51)"
PLANT = "zpk([], [30.5122, -31.3407, -184.378], -7817.5)"




def test_text_output_states_the_band_and_both_gain_margins(capsys):
    status, out, err = run(capsys, "analyze", "--plant", PLANT, "--loop", LOOP)
    assert status == 0 and err == ""
    assert "settling band 2 % of |y_final|" in out and "settling time (2 %) 34.56 ms" in out
    assert "-8.373 dB at 0 rad/s (lower)" in out and "+13.41 dB at 257.8 rad/s (upper)" in out
    assert "Cmax = ||C||inf = 981.5" in out
    status, out, _ = run(capsys, "analyze", "--plant", PLANT, "--loop", LOOP, "--band", "0.05")
    assert "settling band 5 % of |y_final|" in out


def test_json_contract(capsys):
    status, out, _ = run(capsys, "analyze", "--plant", PLANT, "--loop", LOOP, "--json")
    data = json.loads(out)
    assert status == 0 and data["closed_loop_stable"] is True
    assert data["nyquist"]["open_loop_rhp_poles"] == 1 and data["nyquist"]["encirclements_ccw"] == 1
    assert data["step"]["settling_band"] == 0.02
    assert abs(data["step"]["settling_time_s"] - 0.0346) < 0.02 * 0.0346
    assert [round(g["db"], 2) for g in data["margins"]["gain_margins"]] == [-8.37, 13.41]
    assert abs(data["controller"]["hinf"] - 981.5) < 0.5 and data["controller"]["h2"] > 0


def test_rig_plant_and_controller(capsys):
    """P from the bundled McGill rig at 6 mm; the controller C = J/P given as the controller this time."""
    status, out, _ = run(capsys, "analyze", "--rig", "mcgill-2015", "--z0", "0.006", "--loop", LOOP, "--json")
    data = json.loads(out)
    assert status == 0 and abs(data["controller"]["hinf"] - 981.5) < 0.02 * 981.5
    status, out, _ = run(capsys, "analyze", "--plant", "1/((s+1)*(s+10))", "--controller", "50*(s+2)/(s+40)",
                         "--json")
    data = json.loads(out)
    assert status == 0 and data["closed_loop_stable"] and data["control_effort"]["stable"]


def test_unstable_loop_is_reported_not_measured(capsys):
    status, out, _ = run(capsys, "analyze", "--loop", "0.5*(490/(s+490))^3/(s-30.51)")
    assert status == 0 and "closed loop: UNSTABLE (1 right-half-plane pole(s)" in out
    assert "not measured: unstable" in out


def test_plots_png_and_svg(capsys, tmp_path):
    status, out, _ = run(capsys, "analyze", "--plant", PLANT, "--loop", LOOP, "--plots", str(tmp_path / "figs"),
                         "--json")
    data = json.loads(out)
    labels = {"bode": ["angular frequency w (rad/s)", "magnitude (dB)", "phase (deg)"],
              "nyquist": ["Re J(jw) (-)", "Im J(jw) (-)", "zoom near -1", "1/Ms circle"],
              "nichols": ["phase (deg)", "magnitude (dB)"], "inverse_nichols": ["phase (deg)", "|S| contours"],
              "step": ["time (s)", "controller output u", "settling band"]}
    assert status == 0 and len(data["plots"]) == 2 * len(labels)
    for name, expected in labels.items():
        png = (tmp_path / "figs" / f"{name}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
        svg = (tmp_path / "figs" / f"{name}.svg").read_text()
        xml.dom.minidom.parseString(svg)  # well-formed
        for label in expected:  # axes carry units
            assert label in svg, (name, label)
    assert not list((tmp_path / "figs").glob(".*tmp"))


@pytest.mark.parametrize("argv,fragment", [
    (["--plant", "1/(s+", "--loop", LOOP], "Expected"),
    (["--plant", PLANT, "--loop", "foo(s)"], "Unknown name"),
    (["--controller", "1"], "--controller needs a plant"),
    (["--plant", PLANT, "--loop", "s^2/(s+1)"], "proper"),
    (["--plant", PLANT, "--loop", LOOP, "--band", "1.5"], "--band"),
    (["--rig", "no-such-rig", "--loop", LOOP], "no-such-rig"),
])
def test_errors_are_one_line_exit_2(capsys, argv, fragment):
    status, out, err = run(capsys, "analyze", *argv)
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and fragment in err and "Traceback" not in err


def test_unwritable_plots_directory_is_one_error(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    status, out, err = run(capsys, "analyze", "--loop", LOOP, "--plots", str(blocker))
    assert status == 2 and "Cannot write the plots" in err and err.count("\n") == 1


def test_usage_errors(capsys):
    with pytest.raises(SystemExit) as info:
        main(["analyze", "--plant", PLANT])
    assert info.value.code == 2
    capsys.readouterr()
    assert main(["analyze", "--plant", PLANT, "--rig", "mcgill-2015", "--loop", LOOP]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--plant EXPR or --rig RIG, not both" in err
