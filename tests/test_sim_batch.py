"""The batched twin against single runs: nominal runs equal simulate(), overridden runs equal the single-run
kernel on the same vectors, a sensor calibration error moves the final gap where the inverse curve says."""

import dataclasses

import numpy as np
import pyarrow.parquet as pq
import pytest

from maglab.errors import SimulationError
from maglab.plant import physics as ph
from maglab.sim import batch as B
from maglab.sim.loops import run_compiled
from maglab.sim.metrics import compute_metrics
from maglab.sim.scenario import load_scenario, scenario_from_dict
from maglab.sim.sensors import curve_gap_m, curve_output
from maglab.sim.setup import prepare
from maglab.sim.simulator import simulate


def _heig_scenario():
    return scenario_from_dict({
        "scenario": {"name": "heig-pd", "rig": "heig-vd-2008", "duration_s": 0.6, "seed": 3},
        "operating_point": {"z0_m": 0.017}, "controller": {"design": "pd"}, "sampling": {"period_s": 0.001},
        "reference": {"kind": "step", "step_m": 0.0005, "time_s": 0.05},
        "sensor": {"kind": "laser", "noise_rms_m": 1e-6, "delay_samples": 1}})


def _assert_row_matches(row, metrics):
    expected = [1.0 if (metrics.levitated and metrics.hit_stop is None) else 0.0, float(metrics.levitated),
                metrics.settling_time_2pct_s, metrics.overshoot_pct, metrics.static_error_m,
                metrics.peak_coil_voltage_V, metrics.final_gap_m]
    expected = np.array([np.nan if v is None else v for v in expected], float)
    np.testing.assert_array_equal(row, expected)   # bit for bit (the final-gap mean in NumPy's summation order)


@pytest.mark.parametrize("scenario", ["default-1khz", "default", "lift-off", "disturbances", "coaxial-lasers"])
def test_nominal_batch_equals_simulate(scenario):
    setup = prepare(load_scenario(scenario))
    rows = B.run_batch(setup, B.nominal_overrides(setup, 3))
    metrics = simulate(scenario).metrics
    for row in rows:
        _assert_row_matches(row, metrics)


def test_nominal_batch_equals_simulate_current_driver():
    scenario = _heig_scenario()
    setup = prepare(scenario)
    _assert_row_matches(B.run_batch(setup, B.nominal_overrides(setup, 2))[1], simulate(scenario).metrics)


def _overridden(setup, mass_kg, resistance_ohm, gain, k1, delay, noise_rms):
    """Overrides of one run and the equivalent single-run setup (same vectors given to the kernel's run_loop)."""
    params = setup.params.copy()
    params[ph.Q_R], params[ph.Q_DGAIN], params[ph.Q_M1] = resistance_ohm, gain, k1
    unit = B.scenario_unit_noise(setup)
    single = dataclasses.replace(setup, params=params, mass_kg=setup.mass_kg + (mass_kg - setup.rig.mass_kg),
                                 delay_samples=delay, noise=unit * noise_rms)
    overrides = B.RunOverrides(params=params[np.newaxis], mass_kg=np.array([mass_kg]), sensor_gain=np.ones(1),
                               sensor_offset=np.zeros(1), noise_rms=np.array([noise_rms]),
                               delay_samples=np.array([delay]))
    return overrides, single


@pytest.mark.parametrize("mass_kg, resistance_ohm, gain, k1, delay, noise_rms", [
    (0.0115, 27.0, 24.0, 4.2e-4, 0, 0.0),
    (0.0101, 24.0, 25.5, 4.5e-4, 1, 2e-4),
    (0.0125, 30.0, 23.0, 4.4e-4, 2, 1e-3),   # a heavy ball on a hot coil with two samples of delay
])
def test_overridden_runs_equal_single_runs(mass_kg, resistance_ohm, gain, k1, delay, noise_rms):
    setup = prepare(load_scenario("default-1khz"))
    overrides, single = _overridden(setup, mass_kg, resistance_ohm, gain, k1, delay, noise_rms)
    record, _ = run_compiled(single)
    metrics = compute_metrics(record, setup.period_s, True, setup.step_time_s, setup.step_m)
    _assert_row_matches(B.run_batch(setup, overrides)[0], metrics)


def test_batch_of_different_rigs_equals_each_alone():
    setup = prepare(load_scenario("default-1khz"))
    cases = [(0.0115, 27.0, 24.0, 4.2e-4, 0, 0.0), (0.0101, 24.0, 25.5, 4.5e-4, 1, 2e-4)]
    pairs = [_overridden(setup, *case) for case in cases]
    together = B.RunOverrides(*(np.concatenate([getattr(o, f) for o, _ in pairs]) for f in B.OVERRIDE_FIELDS))
    rows = B.run_batch(setup, together)
    for row, (overrides, _) in zip(rows, pairs):
        np.testing.assert_array_equal(row, B.run_batch(setup, overrides, parallel=False)[0])


@pytest.mark.parametrize("gain, offset_V", [(1.05, 0.0), (1.0, 0.01), (0.97, -0.005)])
def test_sensor_calibration_error_moves_the_final_gap(gain, offset_V):
    """The controller drives its *measured* gap to the reference, so the true gap ends where the true sensor reads
    what the nominal curve gives at the reference: z = c^-1((c(r) - offset) / gain)."""
    setup = prepare(load_scenario("default-1khz"))
    overrides = B.nominal_overrides(setup, 1)
    overrides = dataclasses.replace(overrides, sensor_gain=np.array([gain]), sensor_offset=np.array([offset_V]))
    row = B.run_batch(setup, overrides)[0]
    c = setup.curve
    r = setup.reference_m[-1]
    expected = curve_gap_m((curve_output(r, c.breakpoints_m, c.slopes_V_per_m, c.intercepts_V) - offset_V) / gain,
                           c.breakpoints_m, c.slopes_V_per_m, c.intercepts_V)
    assert abs(expected - r) > 1e-4  # the error is large against the ADC's 3.4 um step
    assert row[B.M_FINAL_GAP_M] == pytest.approx(expected, abs=1e-5)


def test_parquet_stream_holds_every_run(tmp_path):
    setup = prepare(load_scenario("default-1khz").replace(scenario={"duration_s": 0.3}))
    overrides = B.nominal_overrides(setup, 5)
    path = tmp_path / "runs.parquet"
    rows = B.run_batch_to_parquet(setup, overrides, path, chunk_runs=2, parameters={"mass_kg": overrides.mass_kg})
    table = pq.read_table(path)
    assert table.num_rows == 5 and table.column("run").to_pylist() == [0, 1, 2, 3, 4]
    np.testing.assert_array_equal(rows, B.run_batch(setup, overrides))
    np.testing.assert_array_equal(table.column("final_gap_m").to_numpy(), rows[:, B.M_FINAL_GAP_M])


def test_bad_overrides_are_refused():
    setup = prepare(load_scenario("default-1khz").replace(scenario={"duration_s": 0.1}))
    overrides = dataclasses.replace(B.nominal_overrides(setup, 2), mass_kg=np.array([0.01, -0.01]))
    with pytest.raises(SimulationError, match="mass_kg > 0"):
        B.run_batch(setup, overrides)
