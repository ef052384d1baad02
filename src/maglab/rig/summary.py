"""A rig as JSON-ready plain data (both magnet parameterizations, driver, sensor, uncertainty, sources)."""

from dataclasses import asdict

from maglab.rig.io import driver_table


def rig_summary(rig):
    """The rig as a JSON-ready dict (SI units, unit in every key)."""
    magnet = {"law": rig.magnet.name, **asdict(rig.magnet)}
    if rig.magnet.name == "reluctance":
        magnet.update(gamma=rig.magnet.gamma, a_m=rig.magnet.a_m, delta_L_max_H=rig.magnet.delta_L_max_H)
    driver = driver_table(rig.driver)  # a current driver: only the parameters of its own current-loop lag
    return {
        "name": rig.name,
        "description": rig.description,
        "mass_kg": rig.mass_kg,
        "gravity_m_per_s2": rig.gravity_m_per_s2,
        "magnet": magnet,
        "coil_resistance_ohm": rig.coil_resistance_ohm,
        "driver": driver,
        "z_max_m": rig.z_max_m,
        "z0_m": rig.z0_m,
        "sample_period_s": rig.sample_period_s,
        "sensor": asdict(rig.sensor) if rig.sensor is not None else None,
        "uncertainty": rig.uncertainty,
        "sources": rig.sources,
    }
