"""Bad measurement files: one DataError naming the row/column and value; the CLI exits 2 with one stderr line
and writes nothing."""

import re

import pytest

from maglab.cli.main import main
from maglab.errors import DataError
from maglab.identify import (
    identify_coil_step,
    identify_driver,
    identify_equilibrium,
    identify_force_field,
    identify_sensor,
    synthetic,
)
from maglab.rig import bundled_data_path, load_rig

MUDRY = bundled_data_path("mudry_force_field.csv").read_text()
SENSOR = synthetic.sensor_csv(load_rig("mcgill-2015").sensor)


def _write(tmp_path, text):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


def _replace_line(text, line_number, new):
    lines = text.splitlines()
    lines[line_number - 1] = new
    return "\n".join(lines) + "\n"


# (identify function kwargs, CLI argv tail, file text, message pattern)
CASES = {
    "missing column": (identify_force_field, {}, ["force-field"], MUDRY.replace("force_N", "force"),
                       r"missing column 'force_N' \(columns found: gap_m, n_masses, current_A, force\)"),
    "NaN cell": (identify_force_field, {}, ["force-field"], _replace_line(MUDRY, 12, "0.017,0,nan,0.122625"),
                 r"line 12, column 'current_A': 'nan' is not a finite number"),
    "not a number": (identify_force_field, {}, ["force-field"], _replace_line(MUDRY, 10, "0.012,4,0.32O,0.287433"),
                     r"line 10, column 'current_A': '0.32O' is not a number"),
    "empty cell": (identify_force_field, {}, ["force-field"], _replace_line(MUDRY, 10, "0.012,4,,0.287433"),
                   r"line 10, column 'current_A': empty cell"),
    "negative force": (identify_force_field, {}, ["force-field"], _replace_line(MUDRY, 10, "0.012,4,0.32,-0.2"),
                       r"line 10, column 'force_N': must be >= 0, got -0.2"),
    "too few gaps": (identify_force_field, {}, ["force-field"],
                     "\n".join(l for l in MUDRY.splitlines() if not l.startswith("0.022")) + "\n",
                     r"too few gaps.*need at least 3 distinct values of 'gap_m', got 2"),
    "too few points at a gap": (identify_force_field, {}, ["force-field"],
                                "\n".join(l for l in MUDRY.splitlines() if not l.startswith("0.022,1")) + "\n",
                                r"too few points at gap_m = 0.022.*got 2"),
    "wrong cell count": (identify_force_field, {}, ["force-field"], _replace_line(MUDRY, 10, "0.012,4,0.32"),
                         r"line 10: 3 cells, the header has 4"),
    "equilibrium too few points": (identify_equilibrium, {"mass_kg": 0.01}, ["equilibrium", "--mass-kg", "0.01"],
                                   "gap_m,current_A\n0.005,0.6\n0.006,0.65\n",
                                   r"too few points for the equilibrium line.*need at least 3 rows, got 2"),
    "equilibrium zero current": (identify_equilibrium, {"mass_kg": 0.01}, ["equilibrium", "--mass-kg", "0.01"],
                                 "gap_m,current_A\n0.005,0.6\n0.006,0\n0.007,0.7\n",
                                 r"line 3, column 'current_A': must be > 0, got 0.0"),
    "coil step missing column": (identify_coil_step, {"step_voltage_V": 60.0}, ["coil-step", "--voltage", "60"],
                                 "t_s,current_A\n0,0\n", r"missing column 'time_s'"),
    "coil step too few points": (identify_coil_step, {"step_voltage_V": 60.0}, ["coil-step", "--voltage", "60"],
                                 "time_s,current_A\n0,0\n0.01,0.3\n0.02,0.5\n",
                                 r"too few points for the coil step.*got 3"),
    "driver inf": (identify_driver, {}, ["driver"],
                   "driver_input_V,coil_voltage_V\n0,0\n0.5,inf\n1,24\n",
                   r"line 3, column 'coil_voltage_V': 'inf' is not a finite number"),
    "sensor non-monotonic": (identify_sensor, {}, ["sensor"], _replace_line(SENSOR, 12, "0.0065,1.2"),
                             r"line 12, column 'sensor_V': 1.2 at gap 0.0065 m breaks the decreasing trend "
                             r"\(line 11 reads 1.18"),
    "sensor repeated gap": (identify_sensor, {}, ["sensor"], _replace_line(SENSOR, 12, "0.006,1.15"),
                            r"line 12, column 'gap_m': 0.006 repeats line 11"),
    "sensor too few points": (identify_sensor, {}, ["sensor"], "gap_m,sensor_V\n0.002,1.3\n0.004,1.2\n0.006,1.1\n",
                              r"too few points for a 3-zone calibration: need at least 7 rows, got 3"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_library_raises_one_clear_data_error(tmp_path, case):
    function, kwargs, _, text, pattern = CASES[case]
    with pytest.raises(DataError, match=pattern):
        function(_write(tmp_path, text), **kwargs)


@pytest.mark.parametrize("case", sorted(CASES))
def test_cli_exit_2_one_line_nothing_written(tmp_path, capsys, case):
    _, _, argv, text, pattern = CASES[case]
    path = _write(tmp_path, text)
    out = tmp_path / "out"
    status = main(["identify", argv[0], str(path), *argv[1:], "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert status == 2
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and captured.err.startswith("maglab: error: ")
    assert "Traceback" not in captured.err

    assert re.search(pattern, captured.err)
    assert not out.exists()


def test_sensor_message_names_the_file(tmp_path):
    path = _write(tmp_path, _replace_line(SENSOR, 12, "0.0065,1.2"))
    with pytest.raises(DataError, match=r"^bad\.csv, line 12"):
        identify_sensor(path)


def test_missing_file(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        identify_force_field(tmp_path / "nope.csv")


def test_fragment_refusal_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    status = main(["identify", "force-field", str(bundled_data_path("mudry_force_field.csv")), "--fragment-from",
                   "direct", "--out", str(out)])
    assert status == 2
    assert "direct fit gives" in capsys.readouterr().err
    assert not out.exists()


def test_spreadsheet_export_with_bom_and_crlf_reads(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_bytes(b"\xef\xbb\xbf" + MUDRY.replace("\n", "\r\n").encode())
    assert identify_force_field(path).ki_N_per_A == pytest.approx(identify_force_field(
        bundled_data_path("mudry_force_field.csv")).ki_N_per_A, rel=1e-15)


def test_semicolon_separated_file_is_a_clear_error(tmp_path):
    path = _write(tmp_path, MUDRY.replace(",", ";"))
    with pytest.raises(DataError, match=r"missing column 'gap_m' \(columns found: gap_m;n_masses"):
        identify_force_field(path)
