"""maglab report on three rigs of other labs (tests/rigs/: quanser-maglev, inteco-mls, humusoft-ce152; each its own
force law and driver): the report runs to the end and writes every file, every shipped design's sampled loop is
stable when checked independently, the twin simulates the file's own parameters, the written rig.toml, lab.toml
and scenarios reload, and a twin run that is not a response says why on the page. The reproduction table (the same
on every rig) is left out of these runs (run_report(..., reproduce=False))."""

import copy
from html import escape
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from maglab.cli.report_cmd import report_files, write_files
from maglab.design.specs import default_specs, driver_input_headroom_V, driver_input_range_V
from maglab.discrete import discretize
from maglab.discrete.loop import analyze_discrete_loop
from maglab.lab import lab_from_dict, load_lab
from maglab.lti import parse_zpk
from maglab.plant import linearize
from maglab.report.pipeline import run_report
from maglab.report.twin import twin_scenario, twin_step_metrics
from maglab.rig import load_rig, read_rig_dict, rig_from_dict, rig_to_dict
from maglab.sim.scenario import load_scenario, scenario_from_dict
from maglab.sim.simulator import simulate
from maglab.sim.setup import prepare
from maglab.sim import kernel as K
from tests.test_rig_published import HAND

RIGS = Path(__file__).parent / "rigs"
NAMES = ("quanser-maglev", "inteco-mls", "humusoft-ce152")


def _lab(path, **keys):
    return lab_from_dict({"rig": str(path), **keys}, base_dir=Path.cwd(), source=f"test lab on {path}")


@pytest.fixture(scope="module")
def reports():
    return {name: run_report(_lab(RIGS / f"{name}.toml"), reproduce=False) for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_report_runs_to_the_end_and_writes_every_file(reports, name, tmp_path):
    result = reports[name]
    files = report_files(result)
    write_files(files, tmp_path / "out")
    written = {str(p.relative_to(tmp_path / "out")) for p in (tmp_path / "out").rglob("*") if p.is_file()}
    assert {"report.html", "report.json", "summary.md", "rig.toml", "lab.toml"} <= written
    assert len([w for w in written if w.startswith("scenarios/")]) == 2 * len(result.data["designs"])
    html = files["report.html"].decode("utf-8")
    assert name in html and all(design in html for design in result.data["designs"])
    assert result.data["reproduction"] is None and "Reproduction of the sources" not in html
    assert result.data["designs"], "no design shipped"


@pytest.mark.parametrize("name", NAMES)
def test_report_has_the_rigs_own_minimum_time_bound_below_every_design(reports, name):
    data = reports[name].data
    bound = data["bound"]
    assert bound["minimum_time_s"] is not None, bound["reason"]
    assert bound["period_s"] == load_rig(RIGS / f"{name}.toml").sample_period_s
    for design, step in data["twin_step"].items():
        if step["settling_time_s"] is not None:
            assert step["settling_time_s"] > bound["minimum_time_s"], design
            assert bound["ratio_to_bound"][design] > 1.0
    tracking = data["tracking"]
    assert tracking["reason"] is None
    for design, entry in tracking["designs"].items():
        if entry["settling_time_s"] is not None:
            assert entry["settling_time_s"] > bound["minimum_time_s"], design


@pytest.mark.parametrize("name", NAMES)
def test_report_poles_are_the_hand_derived_ones(reports, name):
    poles = [p if not isinstance(p, dict) else p["re"] for p in reports[name].data["linear_model"]["poles"]]
    _, hand, gain = HAND[name]()
    np.testing.assert_allclose(np.sort(poles), np.sort(hand), rtol=1e-9)
    assert reports[name].data["linear_model"]["gain"] == pytest.approx(gain, rel=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_every_shipped_design_has_a_stable_sampled_loop_checked_independently(reports, name):
    rig = load_rig(RIGS / f"{name}.toml")
    plant = linearize(rig).tf
    data = reports[name].data
    for design, entry in data["designs"].items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            deq = discretize(parse_zpk(entry["controller"]), rig.sample_period_s, method="tustin")
        sampled = analyze_discrete_loop(deq, plant)
        assert sampled.stable, design
        assert sampled.max_pole_magnitude == pytest.approx(data["discretization"][design]["max_pole_magnitude"],
                                                           rel=1e-6), design
        verdict = entry["sampled_verdict"]
        pm = sampled.frequency.phase_margin_deg
        assert verdict["poor"] == (pm is None or pm < 30.0 or sampled.frequency.Ms_db > 6.0), design


@pytest.mark.parametrize("name", NAMES)
def test_written_rig_lab_and_scenarios_reload(reports, name, tmp_path):
    files = report_files(reports[name])
    write_files(files, tmp_path)
    file_rig = load_rig(RIGS / f"{name}.toml")
    assert load_rig(tmp_path / "rig.toml") == file_rig
    lab = load_lab(tmp_path / "lab.toml")
    assert lab.rig == file_rig and lab.specs.to_dict() == reports[name].data["specs"]
    for path in (tmp_path / "scenarios").glob("*.toml"):
        scenario = load_scenario(path)
        assert scenario.rig == file_rig, path.name


@pytest.mark.parametrize("name", NAMES)
def test_rig_to_dict_is_toml_and_reloads_to_the_same_rig(name):
    rig = load_rig(RIGS / f"{name}.toml")
    table = rig_to_dict(rig)
    assert rig_from_dict(tomllib.loads(tomli_w.dumps(table))) == rig
    assert ("coil" in table) == (rig.driver.mode == "voltage")


def test_a_changed_mass_changes_the_twin_result_through_the_whole_report(tmp_path):
    data = copy.deepcopy(read_rig_dict(RIGS / "inteco-mls.toml"))
    data["ball"]["mass_kg"] *= 1.2
    heavy = tmp_path / "inteco-heavy.toml"
    heavy.write_text(tomli_w.dumps(data), encoding="utf-8")
    results = {path.stem: run_report(_lab(path, designs=["bmethod"]), reproduce=False).data
               for path in (RIGS / "inteco-mls.toml", heavy)}
    base, changed = results["inteco-mls"], results["inteco-heavy"]
    assert changed["rig"]["mass_kg"] == pytest.approx(1.2 * base["rig"]["mass_kg"])
    assert changed["scenarios"]["Method B"]["step"]["rig"]["ball"]["mass_kg"] == changed["rig"]["mass_kg"]
    # the heavier ball needs more current at z0: the twin's equilibrium and its whole response move
    assert changed["linear_model"]["operating_point"]["i0_A"] > base["linear_model"]["operating_point"]["i0_A"]
    twin_base, twin_changed = base["twin"]["Method B"]["step"], changed["twin"]["Method B"]["step"]
    assert twin_changed["peak_current_A"] > twin_base["peak_current_A"]
    assert twin_changed["peak_control_V"] != pytest.approx(twin_base["peak_control_V"], rel=1e-3)


@pytest.mark.parametrize("name", NAMES)
def test_the_integral_method_b_meets_the_specs_and_holds_the_ball_on_every_rig(reports, name):
    """The report's Method B with an integral J11 and a prefilter: the default specs on the sampled loop, and on the
    twin the ball held to the end within 2 % settling of the 1 mm step with no static error."""
    result = reports[name]
    design = "Method B with integral + prefilter"
    assert result.data["design_search"][design]["meets"] is True
    twin = result.data["twin"][design]["step"]
    assert twin["levitated"] is True and twin["reason"] is None
    assert twin["settling_time_2pct_s"] is not None and abs(twin["static_error_m"]) < 1e-6


def test_a_run_that_ends_on_a_stop_shows_its_reason_on_the_page(reports):
    result = reports["humusoft-ce152"]
    lost = {n: m for n, m in result.data["twin_step"].items() if m["reason"] is not None}
    assert lost, "expected at least one twin step run that does not hold the ball"
    files = report_files(result)
    html, summary = files["report.html"].decode("utf-8"), files["summary.md"].decode("utf-8")
    for name, metrics in lost.items():
        assert metrics["settling_time_s"] is None and metrics["overshoot_pct"] is None
        assert escape("n/a: " + metrics["reason"]) in html and "n/a: " + metrics["reason"] in summary
        assert escape(f"{name}: {metrics['reason']}") in html
        assert result.data["twin"][name]["step"]["levitated"] is False
    assert "twin: " + next(iter(lost.values()))["reason"] in files["designs.txt"].decode("utf-8")


def test_twin_step_metrics_are_relative_to_the_final_deviation_as_the_linear_ones(reports):
    """One overshoot definition: 100 (y_peak - y_final)/|y_final| on y = gap - z0, y_final its last 5 %."""
    result = reports["quanser-maglev"]
    rig = load_rig(RIGS / "quanser-maglev.toml")
    held = [n for n, m in result.data["twin_step"].items() if m["reason"] is None]
    assert held, "expected a design that holds the ball on the Quanser twin"
    from_report = result.data["twin_step"][held[0]]
    run = simulate(scenario_from_dict(result.data["scenarios"][held[0]]["step"], source="report.json"))
    series = run.series
    after = series["time_s"] >= run.metrics.step_time_s
    y = series["gap_m"][after] - rig.z0_m
    y_final = run.metrics.final_gap_m - rig.z0_m
    assert from_report["final_deviation_m"] == pytest.approx(y_final, rel=1e-9)
    assert from_report["overshoot_pct"] == pytest.approx(max(0.0, 100 * (y.max() - y_final) / abs(y_final)), rel=1e-6)
    assert twin_step_metrics(run, rig.z0_m, 0.02) == pytest.approx(from_report)


def test_the_labs_step_drives_the_twin_step(reports):
    rig = load_rig(RIGS / "quanser-maglev.toml")
    design = parse_zpk(reports["quanser-maglev"].data["designs"]["Method B"]["controller"])

    class Design:  # the two attributes twin_scenario reads
        controller, prefilter = design, None

    scenario = twin_scenario(rig, Design, "step", 0.5, 0.0004)
    assert scenario.reference["step_m"] == 0.0004
    assert reports["quanser-maglev"].data["settings"]["step_m"] == 0.001
    assert reports["quanser-maglev"].data["scenarios"]["Method B"]["step"]["reference"]["step_m"] == 0.001


@pytest.mark.parametrize("name", NAMES)
def test_the_twins_default_dac_spans_the_drivers_input_range(reports, name):
    """The report's scenarios give no DAC range: it is the driver's input range; a scenario's [dac] still wins."""
    rig = load_rig(RIGS / f"{name}.toml")
    low, high = driver_input_range_V(rig.driver)
    data = next(iter(reports[name].data["scenarios"].values()))["step"]
    assert set(data["dac"]) == {"bits"}
    setup = prepare(scenario_from_dict(data))
    assert tuple(setup.digital[[K.D_DAC_LO, K.D_DAC_HI, K.D_DAC_BITS]]) == (low, high, 16)
    given = prepare(scenario_from_dict({**data, "dac": {"min_V": -30.0, "max_V": 30.0}}))
    assert tuple(given.digital[[K.D_DAC_LO, K.D_DAC_HI]]) == (-30.0, 30.0)


def test_default_peak_input_is_what_the_twin_can_output():
    rig = load_rig(RIGS / "quanser-maglev.toml")
    u0 = linearize(rig).operating_point.driver_input_V     # R i0 = 11 ohm x 0.8576 A = 9.433 V
    assert u0 == pytest.approx(11.0 * HAND["quanser-maglev"]()[0], rel=1e-9)
    assert driver_input_headroom_V(rig) == pytest.approx(min(24.0 - u0, u0 + 24.0))
    assert default_specs(rig).peak_voltage_per_mm_V == pytest.approx(24.0 - u0)
    assert default_specs(rig, step_m=0.0005).peak_voltage_per_mm_V == pytest.approx(2 * (24.0 - u0))
