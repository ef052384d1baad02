"""maglab compare: synthetic logs with known rig offsets, a dry real-time runner log, bad input."""

import csv
import json
import tomllib

import numpy as np
import pytest
import tomli_w

from maglab.compare import RigOffsets, compare_log, run_with_offsets, twin_setup
from maglab.rt.session import execute, plan_run
from maglab.sim import kernel as K
from maglab.sim.scenario import load_scenario
from tests.conftest import run_cli

NOISE_RMS_V = 2e-4          # sensor noise of the synthetic logs (about 4.5 um of gap, 1.3 ADC steps)
TRUE = RigOffsets(delay_samples=1.0, mass_ratio=1.1)   # the "rig": one sample more delay, a 10 % heavier ball
# Bounds on the reported 1-sigma uncertainties: not absurdly large for a 1-sample, 10 % offset.
MAX_SIGMA_DELAY_SAMPLES = 0.4
MAX_SIGMA_MASS_ALL = 0.10    # relative, fitting all four parameters (mass and coil resistance trade off)
MAX_SIGMA_MASS_TWO = 0.01    # relative, fitting the delay and the mass only


@pytest.fixture(scope="module")
def scenario_path(tmp_path_factory):
    """The default scenario sampled every 4 ms (a delay of one sample matters, the loop stays stable with it)."""
    scenario = load_scenario("default").replace(scenario={"name": "compare-4ms"}, sampling={"period_s": 0.004})
    path = tmp_path_factory.mktemp("scenario") / "compare-4ms.toml"
    path.write_text(tomli_w.dumps(scenario.to_dict()))
    return path


def write_log(path, columns, rows):
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows(rows)
    return path


@pytest.fixture(scope="module")
def synthetic_log(scenario_path, tmp_path_factory):
    """A log made by the twin on the offset rig, with sensor noise (seed 5), as a CSV file."""
    scenario = load_scenario(scenario_path)
    record = run_with_offsets(twin_setup(scenario, scenario.duration_s, noise_rms=NOISE_RMS_V, seed=5), TRUE)
    path = tmp_path_factory.mktemp("log") / "log.csv"
    return write_log(path, ["time_s", "measured_gap_m", "control_V"],
                     record[:, [K.R_T, K.R_ZMEAS, K.R_UCTRL]].tolist())


def _fitted(comparison):
    return {p.name: p for p in comparison.fit.parameters}


def test_recovers_delay_and_mass_within_uncertainty(synthetic_log, scenario_path):
    comparison = compare_log(synthetic_log, scenario_path)
    fit = _fitted(comparison)
    assert set(fit) == {"delay_samples", "mass_ratio", "resistance_ratio", "sensor_gain"}
    delay, mass = fit["delay_samples"], fit["mass_ratio"]
    assert 0.0 < delay.sigma <= MAX_SIGMA_DELAY_SAMPLES
    assert 0.0 < mass.sigma <= MAX_SIGMA_MASS_ALL
    assert abs(delay.value - TRUE.delay_samples) <= 3.0 * delay.sigma
    assert abs(mass.value - TRUE.mass_ratio) <= 3.0 * mass.sigma
    # the fit explains the difference: the residual falls to about the noise level
    assert comparison.fit.residual_rms_gap_m < 0.1 * comparison.residual_rms_gap_m
    assert comparison.fit.residual_rms_gap_m < 1e-4
    assert comparison.metrics_log["overshoot_pct"] > comparison.metrics_twin["overshoot_pct"]   # heavier ball


def test_cli_two_parameter_fit_writes_json_plot_and_fragment(synthetic_log, scenario_path, tmp_path, capsys):
    out = tmp_path / "out"
    status, stdout, stderr = run_cli(capsys, "compare", str(synthetic_log), "--scenario", str(scenario_path),
                                     "--fit", "delay,mass", "--json", "--out", str(out))
    assert status in (0, None), stderr
    data = json.loads(stdout)
    assert set(data["metrics"]) == {"log", "twin"}
    for key in ("settling_time_2pct_s", "settling_time_5pct_s", "overshoot_pct", "static_error_m"):
        assert key in data["metrics"]["log"] and key in data["metrics"]["twin"]
    fit = {p["name"]: p for p in data["fit"]["parameters"]}
    assert set(fit) == {"delay_samples", "mass_ratio"}
    delay, mass = fit["delay_samples"], fit["mass_ratio"]
    assert 0.0 < delay["sigma"] <= MAX_SIGMA_DELAY_SAMPLES and 0.0 < mass["sigma"] <= MAX_SIGMA_MASS_TWO
    assert abs(delay["value"] - 1.0) <= 3.0 * delay["sigma"]
    assert abs(mass["value"] - 1.1) <= 3.0 * mass["sigma"]
    assert data["residual_rms"]["gap_m"] > 0.0
    fragment = tomllib.loads((out / "rig-fragment.toml").read_text())
    nominal_mass = load_scenario(scenario_path).rig.mass_kg
    assert fragment["ball"]["mass_kg"] == pytest.approx(mass["value"] * nominal_mass)
    assert "coil" not in fragment and "sensor" not in fragment
    assert data["fragment"] == str(out / "rig-fragment.toml")
    assert (out / "residual.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "compare.json").read_text())["fit"] == data["fit"]


def test_dry_runner_log_loads_and_matches_the_twin(scenario_path, tmp_path):
    scenario = load_scenario(scenario_path)
    result = execute(plan_run(scenario, duration_s=0.8), "dry", log_dir=tmp_path / "run")
    assert not result["safe_state"]
    comparison = compare_log(tmp_path / "run", scenario_path)
    assert comparison.log.n_rows == result["samples_logged"]
    assert comparison.log.gap_column == "measured_gap_m"
    assert comparison.residual_rms_gap_m < 1e-7          # m
    assert comparison.residual_rms_control_V < 1e-4      # V
    assert comparison.metrics_log["settling_time_2pct_s"] == pytest.approx(
        comparison.metrics_twin["settling_time_2pct_s"], abs=1e-6)


def _rows(n=50, period=0.004):
    t = np.arange(n) * period
    return [[ti, 0.006, 0.01] for ti in t]


@pytest.mark.parametrize("columns, rows, expected", [
    (["time_s", "measured_gap_m"], [[0.0, 0.006], [0.004, 0.006], [0.008, 0.006]], "no 'control_V' column"),
    (["t", "measured_gap_m", "control_V"], _rows(), "no 'time_s' column"),
    (["time_s", "control_V"], [[0.0, 0.0], [0.004, 0.0], [0.008, 0.0]], "no gap column"),
    (["time_s", "measured_gap_m", "control_V"], _rows()[:5] + [[0.004, 0.006, 0.0]] + _rows()[6:],
     "row 6 (0.004 s) does not come after row 5"),
    (["time_s", "measured_gap_m", "control_V"], _rows()[:7] + [[0.028, "nan", 0.0]] + _rows()[8:],
     "column 'measured_gap_m' row 8 is 'nan'"),
    (["time_s", "measured_gap_m", "control_V"], [[r[0], 6.0, r[2]] for r in _rows()],
     "column 'measured_gap_m' row 1 is 6, outside"),
    (["time_s", "measured_gap_m", "control_V"], [[r[0] * 1e3, r[1], r[2]] for r in _rows()],
     "is it in seconds?"),
    (["time_s", "measured_gap_m", "control_V"], [[r[0], r[1], 5e3] for r in _rows()],
     "column 'control_V' row 1 is 5000, outside"),
    (["time_s", "sensor_output_V", "control_V"], [[r[0], 50.0, r[2]] for r in _rows()],
     "column 'sensor_output_V' row 1 is 50, outside"),
])
def test_bad_logs_are_one_message_exit_2_nothing_written(columns, rows, expected, scenario_path, tmp_path, capsys):
    log = write_log(tmp_path / "bad.csv", columns, rows)
    out = tmp_path / "out"
    status, _, stderr = run_cli(capsys, "compare", str(log), "--scenario", str(scenario_path), "--out", str(out))
    assert status == 2
    assert expected in stderr and stderr.count("\n") == 1 and "Traceback" not in stderr
    assert not out.exists()


def test_unknown_scenario_and_fit_name(synthetic_log, scenario_path, tmp_path, capsys):
    status, _, stderr = run_cli(capsys, "compare", str(synthetic_log), "--scenario", "no-such-scenario",
                                "--out", str(tmp_path / "a"))
    assert status == 2 and "Unknown scenario 'no-such-scenario'" in stderr and not (tmp_path / "a").exists()
    status, _, stderr = run_cli(capsys, "compare", str(synthetic_log), "--scenario", str(scenario_path),
                                "--fit", "delay,colour", "--out", str(tmp_path / "b"))
    assert status == 2 and "'colour'" in stderr and not (tmp_path / "b").exists()
    status, _, stderr = run_cli(capsys, "compare", str(tmp_path / "missing.csv"), "--scenario",
                                str(scenario_path))
    assert status == 2 and "does not exist" in stderr
