"""Monte Carlo: zero spread is the nominal twin run, a fragile design holds less often than a robust one, the
summary is computed from the runs, and chunking does not change a run."""

import numpy as np
import pytest

from maglab.robust.montecarlo import monte_carlo, percentiles, sensitivity
from maglab.robust.uncertainty import run_uncertainty, uncertainty_from_table
from maglab.sim import batch as B
from maglab.sim.designs import design_controller
from maglab.sim.scenario import load_scenario
from maglab.sim.setup import prepare
from maglab.sim.simulator import simulate

ZERO_SPREAD = {"ball.mass_kg": {"normal_sigma": 0.0}, "coil.resistance_ohm": {"uniform": [25.267, 25.267]},
               "magnet.k1_H_m": {"percent": 0.0}, "driver.gain_V_per_V": {"normal_sigma": 0.0},
               "sensor.gain": {"normal_sigma": 0.0}, "sensor.offset_V": {"normal_sigma": 0.0},
               "loop.delay_samples": {"uniform": [0.0, 0.0]}}


@pytest.mark.parametrize("scenario", ["default-1khz", "disturbances", "lift-off"])
def test_zero_spread_equals_the_nominal_twin_run(scenario):
    setup = prepare(load_scenario(scenario))
    result = monte_carlo(setup, uncertainty_from_table(ZERO_SPREAD, setup), 6, seed=3, linear_runs=0)
    m = simulate(scenario).metrics
    nominal = np.array([float(m.levitated and m.hit_stop is None), float(m.levitated), m.settling_time_2pct_s,
                        m.overshoot_pct, m.static_error_m, m.peak_coil_voltage_V, m.final_gap_m], dtype=float)
    for row in result.metrics:
        np.testing.assert_array_equal(row, nominal)   # exactly: NaN where simulate() has None
    data = result.to_dict()
    assert data["runs"] == 6 and data["hold_fraction"] == 1.0
    if m.settling_time_2pct_s is not None:
        assert data["settling_time_s"]["p99"] == m.settling_time_2pct_s
    assert all(s["rank_correlation_settling"] is None for s in data["sensitivity"])


def _hold(scenario, design, samples=160):
    sc = load_scenario(scenario)
    setup = prepare(sc, controller=design_controller(design, sc.rig, 0.006))
    return monte_carlo(setup, run_uncertainty(setup), samples, seed=0,
                       design=design, linear_runs=12).to_dict()


def test_fragile_design_holds_less_often_than_a_robust_one():
    """Method B with J21 (Table 4.4) sampled at 10 ms has a negative phase margin on the nominal rig; at 1 ms
    it has about 54 degrees. Over the same sampled rigs the 10 ms loop drops the ball far more often."""
    fragile, robust = _hold("default", "method-b-j21"), _hold("default-1khz", "method-b-j21")
    assert fragile["linear"]["phase_margin_deg"]["p50"] < 20.0 < robust["linear"]["phase_margin_deg"]["min"]
    assert robust["linear"]["stable_fraction"] == 1.0 > fragile["linear"]["stable_fraction"]
    assert fragile["hold_fraction"] < 0.5 < 0.9 < robust["hold_fraction"]
    worst = fragile["worst"][0]
    assert worst["metrics"]["held"] is False and set(worst["parameters"]) == set(run_uncertainty(
        prepare(load_scenario("default"))).keys)
    ranked = [s["parameter"] for s in fragile["sensitivity"]]
    assert ranked.index("loop.delay_samples") < 3  # a sample of delay at 10 ms costs ~36 degrees at 240 rad/s


def test_chunking_does_not_change_a_run():
    setup = prepare(load_scenario("default-1khz").replace(scenario={"duration_s": 0.4}))
    uncertainty = run_uncertainty(setup)
    one = monte_carlo(setup, uncertainty, 40, seed=9, linear_runs=0, chunk_runs=40)
    many = monte_carlo(setup, uncertainty, 40, seed=9, linear_runs=0, chunk_runs=7)
    np.testing.assert_array_equal(one.metrics, many.metrics)


def test_summary_statistics_are_the_runs():
    values = {"a": np.arange(100.0), "b": np.ones(100)}
    metrics = np.zeros((100, B.N_METRICS))
    metrics[:, B.M_HELD] = 1.0
    metrics[:, B.M_SETTLING_2PCT_S] = 0.01 * np.arange(100.0)   # grows with 'a'
    metrics[:5, B.M_SETTLING_2PCT_S] = np.nan
    stats = percentiles(metrics[:, B.M_SETTLING_2PCT_S])
    assert stats["p50"] == pytest.approx(np.percentile(0.01 * np.arange(5.0, 100.0), 50))
    ranked = sensitivity(values, metrics)
    assert ranked[0]["parameter"] == "a" and ranked[1]["effect"] == 0.0
    assert ranked[1]["rank_correlation_settling"] is None
