"""The CasADi model of the bound is the physics of MaglevPlant.derivatives, for every force law and driver mode."""

import numpy as np
import pytest

from maglab.bound.model import driver_output_range, rig_dynamics
from maglab.plant import MaglevPlant
from maglab.rig import rig_from_dict
from tests.conftest import LAW_MAGNETS, rig_dict_with

CURRENT_DRIVER = {"mode": "current", "gain_A_per_V": 1.3, "offset_A": 0.02, "output_min_A": 0.0,
                  "output_max_A": 1.2, "bandwidth_Hz": 400.0}
GAP_LAG_DRIVER = {"mode": "current", "gain_A_per_V": 4.4, "offset_A": -0.4, "output_min_A": 0.0,
                  "output_max_A": 2.0, "lag": "gap_exponential", "tau_p1_s_m": 1.4142e-4, "tau_p2_m": 4.5626e-3}


@pytest.mark.parametrize("driver", ["voltage", "current", "current, gap-dependent lag"])
@pytest.mark.parametrize("law", sorted(LAW_MAGNETS))
def test_casadi_dynamics_equal_plant_derivatives(law, driver):
    tables = {"magnet": LAW_MAGNETS[law]}
    if driver != "voltage":
        tables["driver"] = CURRENT_DRIVER if driver == "current" else GAP_LAG_DRIVER
    rig = rig_from_dict(rig_dict_with(**tables))
    plant = MaglevPlant(rig)
    f = rig_dynamics(rig)
    low, high = driver_output_range(rig)
    rng = np.random.default_rng(11)
    for _ in range(50):
        x = np.array([rng.uniform(0.001, 0.019), rng.uniform(-0.5, 0.5), rng.uniform(0.05, 1.0)])
        w = rng.uniform(low, high)
        expected = plant.derivatives(x, rig.driver.input_for(w))
        got = np.array(f(x, w)).ravel()
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10 * np.max(np.abs(expected)))
