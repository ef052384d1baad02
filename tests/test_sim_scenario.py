"""Scenario files and bad input: unknown keys, sampling rule, unstable discrete loop, improper controller; CLI."""

import json

import numpy as np
import pytest

from maglab.cli.main import main
from maglab.errors import MaglabError, ScenarioError
from maglab.rig import load_rig
from maglab.sim.scenario import bundled_scenario_names, load_scenario, scenario_from_dict
from maglab.sim.simulator import simulate

BASE = {"scenario": {"name": "t", "duration_s": 0.3}, "controller": {"design": "pd"},
        "sampling": {"period_s": 0.001}, "reference": {"kind": "step", "step_m": 0.0005, "time_s": 0.02}}


def _with(**tables):
    data = {k: dict(v) for k, v in BASE.items()}
    for table, values in tables.items():
        data[table] = values if table == "disturbances" else {**data.get(table, {}), **values}
    return data


@pytest.mark.parametrize("data, key", [
    ({**BASE, "controler": {}}, "'controler'"),
    (_with(sensor={"noise_rms": 0.1}), "'sensor.noise_rms'"),
    (_with(sampling={"period": 0.01}), "'sampling.period'"),
    (_with(disturbances=[{"kind": "force_step", "time_s": 0.1, "force": 1.0}]), "'disturbances[0].force'"),
])
def test_unknown_keys_are_named(data, key):
    with pytest.raises(ScenarioError, match=key.replace("[", r"\[").replace("]", r"\]")):
        scenario_from_dict(data)


@pytest.mark.parametrize("data, fragment", [
    (_with(scenario={"duration_s": -1.0}), "scenario.duration_s"),
    (_with(controller={"expression": "-100"}), "exactly one of 'expression' or 'design'"),
    (_with(reference={"kind": "ramp"}), "reference.kind"),
    (_with(reference={"kind": "staircase", "levels_m": [0.006], "times_s": [0.0, 0.1]}), "equal length"),
    (_with(dac={"min_V": 1.0, "max_V": -1.0}), "dac.max_V"),
    (_with(disturbances=[{"kind": "earthquake"}]), "disturbances[0].kind"),
])
def test_bad_values_are_named(data, fragment):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    assert fragment in str(info.value)


def test_sampling_rule_is_a_warning_with_the_numbers():
    result = simulate("default")
    assert len(result.warnings) == 1
    message = result.warnings[0]
    assert "T = 0.01 s" in message and "w_max = 3000 rad/s" in message and "0.000418879" in message
    assert result.metrics.levitated


def test_unstable_discrete_loop_is_an_error_naming_the_period():
    """Table 4.1's Ks = 226, w2 = 1500 design is stable at 1 ms but not at 10 ms."""
    ok = simulate(scenario_from_dict(_with(controller={"design": "table41-226"})))
    assert ok.spectral_radius < 1.0 and ok.metrics.levitated
    with pytest.raises(ScenarioError, match=r"'sampling.period_s'.*0.01 s.*unstable.*\|z\| = 1\.6"):
        simulate(scenario_from_dict(_with(controller={"design": "table41-226"}, sampling={"period_s": 0.01})))


def test_improper_controller_is_a_clear_error():
    data = _with()
    data["controller"] = {"expression": "-200*(1+s/20)"}
    with pytest.raises(MaglabError, match="improper"):
        simulate(scenario_from_dict(data))


def test_unknown_design_and_reference_outside_travel():
    with pytest.raises(ScenarioError, match="controller.design"):
        simulate(scenario_from_dict(_with(controller={"design": "lqr"})))
    with pytest.raises(ScenarioError, match="leaves the travel"):
        simulate(scenario_from_dict(_with(reference={"step_m": 0.02})))


def test_every_bundled_scenario_loads_and_the_default_is_the_thesis_step():
    names = bundled_scenario_names()
    assert {"default", "default-1khz", "large-step", "lift-off", "disturbances", "coaxial-lasers"} <= set(names)
    for name in names:
        load_scenario(name)
    default = load_scenario("default")
    assert default.sampling["period_s"] == 0.01 and default.reference["step_m"] == 0.001
    assert default.operating_point["z0_m"] == 0.006 and "-6100" in default.controller["expression"]
    assert default.rig == load_rig("mcgill-2015") and default.rig_file == "mcgill-2015"
    assert load_scenario("coaxial-lasers").to_dict()["scenario"]["rig"] == load_scenario("coaxial-lasers").rig.name


def test_cli_simulate_json_and_outputs(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text("[scenario]\nname = 'cli'\nduration_s = 0.4\n[controller]\ndesign = 'pd'\n"
                        "[sampling]\nperiod_s = 0.001\n[reference]\nstep_m = 0.0005\ntime_s = 0.02\n")
    out = tmp_path / "out"
    assert main(["simulate", str(scenario), "--json", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["metrics"]["levitated"] is True and data["period_s"] == 0.001
    header = (out / "series.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["time_s", "reference_m", "gap_m"] and "driver_output_V" in header
    table = np.loadtxt(out / "series.csv", delimiter=",", skiprows=1)
    assert table.shape == (401, len(header))
    assert json.loads((out / "metrics.json").read_text())["metrics"] == data["metrics"]
    assert (out / "trajectory.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_bad_scenario_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nname = 'x'\nduration_s = 1.0\nfoo = 3\n[controller]\ndesign = 'pd'\n")
    out = tmp_path / "never"
    assert main(["simulate", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'scenario.foo'" in err
    assert not out.exists()


def test_parquet_series_equal_the_csv_series():
    import io

    import pyarrow.parquet as pq

    from maglab.sim.output import parquet_bytes, series_csv_text

    result = simulate(scenario_from_dict(_with(scenario={"duration_s": 0.05})))
    table = pq.read_table(io.BytesIO(parquet_bytes(result)))
    assert table.column_names == list(result.series)
    assert np.array_equal(table.column("gap_m").to_numpy(), result.series["gap_m"])
    csv = np.loadtxt(io.StringIO(series_csv_text(result)), delimiter=",", skiprows=1)
    assert np.allclose(csv[:, 2], result.series["gap_m"], rtol=1e-9)


def test_cli_unwritable_output_is_one_line_exit_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    scenario = tmp_path / "s.toml"
    scenario.write_text("[scenario]\nname = 'w'\nduration_s = 0.05\n[controller]\ndesign = 'pd'\n"
                        "[sampling]\nperiod_s = 0.001\n")
    assert main(["simulate", str(scenario), "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Cannot write the outputs" in err


@pytest.mark.parametrize("tables, fragment", [
    ({"scenario": {"rig": "heig-vd-2008"}, "operating_point": {"z0_m": 0.017}}, "has no [sensor] table"),
    ({"sensor": {"kind": "laser", "noise_rms_V": 0.001}}, "'sensor.noise_rms_V'"),
    ({"sensor": {"kind": "capacitive", "noise_rms_m": 1e-6}}, "'sensor.noise_rms_m'"),
    ({"sensor": {"kind": "coaxial_lasers", "distance_m": 0.05}}, "'sensor.distance_m'"),
    ({"sensor": {"kind": "rig", "distance_m": 0.1}}, "coaxial_lasers"),
    ({"dac": {"min_V": -10.0, "max_V": 0.2}}, "excludes the equilibrium driver input"),
    ({"disturbances": [{"kind": "ripple", "amplitude_V": 0.1}, {"kind": "ripple", "amplitude_V": 0.2}]},
     "one 'ripple'"),
    ({"disturbances": [{"kind": "added_mass", "time_s": 0.1, "mass_kg": -0.02}]}, "non-positive"),
    ({"disturbances": [{"kind": "force_step", "force_N": 0.1}]}, "'disturbances[0].time_s'"),
    ({"scenario": {"rig": "no-such-rig"}}, "'scenario.rig'"),
])
def test_setup_errors_name_the_field(tables, fragment):
    with pytest.raises(ScenarioError) as info:
        simulate(scenario_from_dict(_with(**tables)))
    assert fragment in str(info.value)


def test_replace_keeps_a_staircase_reference():
    """Scenario.replace round-trips list-valued keys (the staircase's levels_m), e.g. for a run's duration."""
    scenario = load_scenario("lift-off").replace(scenario={"duration_s": 1.0})
    assert scenario.duration_s == 1.0 and scenario.reference["levels_m"] == (0.015, 0.010, 0.006)
