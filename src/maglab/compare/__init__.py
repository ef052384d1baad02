"""Measured runs against the twin: a rig's step log aligned with the twin run of its scenario, metrics side by
side, residuals, and the rig parameters (loop delay, mass, coil resistance, sensor gain) fitted to the log."""

from maglab.compare.comparison import Comparison, compare_log, fragment_toml
from maglab.compare.log import StepLog, load_step_log
from maglab.compare.twin import RigOffsets, run_with_offsets, twin_setup

__all__ = ["Comparison", "RigOffsets", "StepLog", "compare_log", "fragment_toml", "load_step_log",
           "run_with_offsets", "twin_setup"]
