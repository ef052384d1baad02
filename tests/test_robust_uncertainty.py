"""Uncertainty tables: validation messages (a distribution that leaves a parameter's physical range is refused),
the rig file's own [uncertainty] table and its precedence, sampling from the seed, and the mapping of rig-file keys
onto the batched twin's parameter vector."""

import dataclasses

import numpy as np
import pytest

from maglab.errors import RigError
from maglab.plant.physics import N_PLANT, plant_parameters
from maglab.rig import (
    load_rig,
    merge_fragment,
    read_rig_dict,
    rig_from_dict,
    rig_to_dict,
)
from maglab.robust.uncertainty import (
    UncertaintyError,
    overrides_for,
    read_uncertainty_table,
    run_uncertainty,
    sample_values,
    uncertainty_from_table,
    with_values,
)
from maglab.sim.scenario import load_scenario, scenario_from_dict
from maglab.sim.setup import prepare


@pytest.fixture(scope="module")
def setup():
    return prepare(load_scenario("default-1khz").replace(scenario={"duration_s": 0.2}))


@pytest.mark.parametrize("table, message", [
    ({"ball.mass_kg": {"normal_sigma": 0.005}},
     "The 'uncertainty.ball.mass_kg' distribution of Uncertainty reaches -0.00415 (nominal 0.01085 +- 3 sigma); "
     "ball.mass_kg must stay > 0"),
    ({"ball.mass_kg": {"uniform": [-0.001, 0.02]}}, "reaches -0.001 (uniform); ball.mass_kg must stay > 0"),
    ({"coil.resistance_ohm": {"percent": 100}}, "reaches 0 (nominal 25.267 +- 100 %); coil.resistance_ohm must"),
    ({"sensor.noise_rms_V": {"uniform": [-1e-4, 1e-4]}}, "sensor.noise_rms_V must stay >= 0"),
    ({"coil.resistance_ohm": {"percent": [-100, 30]}}, "reaches 0 (nominal 25.267 -100 % .. +30 %)"),
    ({"coil.resistance_ohm": {"percent": [30, 0]}}, "must have low <= high"),
    ({"coil.resistance_ohm": {"percent": [-150, 0]}}, "must be a finite float >= -100"),
    ({"ball.mass_kg": {"percent": 150}}, "The 'uncertainty.ball.mass_kg.percent' parameter of Uncertainty must be "
                                         "a finite float >= 0 and <= 100. Got 150.0 instead."),
    ({"ball.mass_kg": {"uniform": [0.02, 0.01]}}, "must have low <= high"),
    ({"ball.mass_kg": {"sigma": 0.001}}, "must be a table with one of normal_sigma, uniform, percent"),
    ({"ball.mass_kg": {"percent": 5, "normal_sigma": 1e-4}}, "must be a table with one of"),
    ({"sensor.offset_V": {"percent": 5}}, "relative to a nominal value of 0"),
    ({"sensor.offset": {"normal_sigma": 0.01}}, "Unknown key 'sensor.offset'"),
    ({"ball.diameter_m": {"percent": 5}}, "Unknown key 'ball.diameter_m' in Uncertainty for rig 'mcgill-2015'"),
    ({"magnet.gamma": {"percent": 5}}, "Unknown key 'magnet.gamma'"),
    ({"travel.z_max_m": {"percent": 5}}, "Unknown key 'travel.z_max_m'"),
])
def test_bad_tables_are_refused_with_one_message(setup, table, message):
    with pytest.raises(UncertaintyError) as caught:
        uncertainty_from_table(table, setup)
    assert message in str(caught.value)


def test_bundled_rig_files_carry_their_uncertainty(setup):
    """The defaults are the rig files' own tables; the sensor offset of the other unit does not apply."""
    uncertainty = run_uncertainty(setup)
    assert uncertainty.source == "rig file of 'mcgill-2015'" and uncertainty.not_applied == ("sensor.offset_m",)
    assert len(uncertainty.distributions) == 9 and uncertainty.to_dict()["sensor.offset_V"]["sigma"] == 0.005
    resistance = uncertainty.to_dict()["coil.resistance_ohm"]
    assert resistance["low"] == 25.267 and resistance["high"] == pytest.approx(25.267 * 1.3, rel=1e-15)
    heig = prepare(scenario_from_dict({
        "scenario": {"name": "heig", "rig": "heig-vd-2008", "duration_s": 0.1, "seed": 0},
        "operating_point": {"z0_m": 0.017}, "controller": {"design": "pd"}, "sampling": {"period_s": 0.001},
        "sensor": {"kind": "laser"}}))
    uncertainty = run_uncertainty(heig)
    assert uncertainty.keys[0] == "ball.mass_kg" and uncertainty.to_dict()["sensor.offset_m"]["sigma"] == 1e-4
    assert uncertainty.not_applied == ()


def test_rig_file_table_round_trips_and_a_file_wins(setup, tmp_path):
    rig = load_rig("mcgill-2015")
    assert rig.uncertainty["coil.resistance_ohm"] == {"percent": [0, 30]}
    assert rig_from_dict(rig_to_dict(rig)) == rig
    path = tmp_path / "u.toml"
    path.write_text('[uncertainty]\n"ball.mass_kg" = { percent = 1 }\n')
    assert run_uncertainty(setup, read_uncertainty_table(path), str(path)).keys == ("ball.mass_kg",)
    bare = dataclasses.replace(setup, rig=dataclasses.replace(setup.rig, uncertainty={}))
    with pytest.raises(UncertaintyError, match="Rig 'mcgill-2015' has no \\[uncertainty\\] table"):
        run_uncertainty(bare)


@pytest.mark.parametrize("entry, message", [
    ({"ball.mass_kg": {"normal_sigma": 0.005}},
     ("The 'uncertainty.ball.mass_kg' distribution of Rig reaches -0.00415 (nominal 0.01085 +- 3 sigma); "
      "ball.mass_kg must stay > 0")),
    ({"magnet.L0_H": {"percent": [-100, 10]}}, "magnet.L0_H must stay > 0"),
    ({"sensor.noise_rms_V": {"uniform": [1e-3]}}, "'uncertainty.sensor.noise_rms_V.uniform' parameter of Rig must be"),
    ({"travel.z_max_m": {"percent": 5}}, "Unknown key 'travel.z_max_m' in Rig for rig 'mcgill-2015'"),
])
def test_rig_file_with_a_non_physical_distribution_does_not_load(entry, message):
    data = read_rig_dict("mcgill-2015")
    data["uncertainty"] = data["uncertainty"] | entry   # one entry replaced or added
    with pytest.raises(RigError) as caught:
        rig_from_dict(data)
    assert message in str(caught.value)


def test_samples_stay_in_range_and_follow_the_seed(setup):
    table = {"ball.mass_kg": {"normal_sigma": 0.0003}, "coil.resistance_ohm": {"uniform": [25.0, 33.0]},
             "loop.delay_samples": {"uniform": [0.0, 2.0]}}
    uncertainty = uncertainty_from_table(table, setup)
    values = sample_values(uncertainty, 20000, seed=4)
    mass = values["ball.mass_kg"]
    assert np.all(np.abs(mass - 0.01085) <= 3 * 0.0003 + 1e-15)
    assert np.std(mass) == pytest.approx(0.0003 * 0.9866, rel=0.03)   # the sd of a normal truncated at 3 sigma
    assert 25.0 <= values["coil.resistance_ohm"].min() and values["coil.resistance_ohm"].max() <= 33.0
    assert set(np.unique(values["loop.delay_samples"])) == {0.0, 1.0, 2.0}
    again = sample_values(uncertainty, 20000, seed=4)
    assert all(np.array_equal(values[k], again[k]) for k in values)
    other = sample_values(uncertainty, 20000, seed=5)
    assert not np.array_equal(values["ball.mass_kg"], other["ball.mass_kg"])


def test_overrides_are_the_sampled_rigs_own_physics_vectors(setup):
    """Each sampled rig, built as a Rig object, gives the plant vector the batch runs on."""
    uncertainty = run_uncertainty(setup)
    values = sample_values(uncertainty, 5, seed=1)
    overrides = overrides_for(setup, values, 5)
    for k in range(5):
        rig = with_values(setup.rig, {key: column[k] for key, column in values.items()})
        np.testing.assert_array_equal(overrides.params[k, :N_PLANT], plant_parameters(rig))
        assert overrides.mass_kg[k] == rig.mass_kg
    np.testing.assert_array_equal(overrides.sensor_gain, values["sensor.gain"])
    np.testing.assert_array_equal(overrides.delay_samples, values["loop.delay_samples"].astype(int))


def test_uncertainty_file(tmp_path, setup):
    path = tmp_path / "u.toml"
    path.write_text('[uncertainty]\n"ball.mass_kg" = { percent = 5 }\n"sensor.gain" = { normal_sigma = 0.02 }\n')
    uncertainty = uncertainty_from_table(read_uncertainty_table(path), setup)
    assert uncertainty.keys == ("ball.mass_kg", "sensor.gain")
    (tmp_path / "none.toml").write_text("[rig]\n")
    with pytest.raises(UncertaintyError, match="has no \\[uncertainty\\] table"):
        read_uncertainty_table(tmp_path / "none.toml")


def test_a_replaced_table_drops_its_uncertainty_entries():
    """A force law fitted anew replaces [magnet]: its old entries (and their sources) go, the loop's stay."""
    fitted = {"magnet": {"law": "fitted", "L_H": 0.4, "b0_A2_per_N": 1.0, "b1_A2_per_N_m": 100.0,
                         "b2_A2_per_N_m2": 0.0, "b3_A2_per_N_m3": 0.0}}
    merged = merge_fragment(read_rig_dict("mcgill-2015"), fitted, replace=("magnet",))
    rig = rig_from_dict(merged)
    assert not any(key.startswith("magnet.") for key in rig.uncertainty)
    assert "sensor.gain" in rig.uncertainty and "uncertainty.magnet.k1_H_m" not in rig.sources
