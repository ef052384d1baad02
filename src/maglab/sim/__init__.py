"""The nonlinear digital twin: sampled-data simulation of a rig with its driver, sensor, converters and a
discrete controller; scenarios from TOML; metrics, time series and plots (docs/simulation.md)."""

from maglab.sim.metrics import SimulationMetrics
from maglab.sim.scenario import Scenario, bundled_scenario_names, load_scenario, scenario_from_dict
from maglab.sim.setup import TwinSetup, prepare
from maglab.sim.simulator import SimulationResult, simulate

__all__ = ["Scenario", "SimulationMetrics", "SimulationResult", "TwinSetup", "bundled_scenario_names",
           "load_scenario", "prepare", "scenario_from_dict", "simulate"]
