"""The twin's physics end to end: the linear static value, disturbances, ripple, noise, seeds, lift-off, and the
Python path for force laws the kernel does not compile."""

import control
import numpy as np
import pytest
import tomli_w

from maglab.plant import linearize
from maglab.rig import load_rig, read_rig_dict
from maglab.sim import kernel as K
from maglab.sim.designs import design_controller
from maglab.sim.loops import run_compiled, run_python
from maglab.sim.scenario import scenario_from_dict
from maglab.sim.setup import prepare
from maglab.sim.simulator import simulate

RIG = load_rig("mcgill-2015")


def _scenario(**tables):
    data = {"scenario": {"name": "p", "duration_s": 1.0}, "controller": {"design": "pd"},
            "sampling": {"period_s": 0.001}, "reference": {"kind": "constant"}}
    for table, values in tables.items():
        data[table] = values if table == "disturbances" else {**data.get(table, {}), **values}
    return scenario_from_dict(data)


def test_table41_static_value_matches_the_linear_prediction():
    """Table 4.1 (Ks = 80, w2 = 490): y(inf) = T(0) = 1.62, the '60 %' static error; small step, ideal sensor."""
    controller = design_controller("table41-80", RIG, 0.006)
    j0 = control.dcgain(controller * linearize(RIG, 0.006).tf)
    t0 = j0 / (1.0 + j0)
    assert t0 == pytest.approx(1.62, abs=0.01)
    step = 0.0002
    result = simulate(_scenario(controller={"design": "table41-80"}, sensor={"kind": "laser"},
                                reference={"kind": "step", "step_m": step, "time_s": 0.05}))
    moved = result.metrics.final_gap_m - 0.006
    assert moved / step == pytest.approx(t0, rel=0.01)


def test_force_step_pushes_the_ball_down_and_it_comes_back():
    result = simulate(_scenario(disturbances=[{"kind": "force_step", "time_s": 0.2, "force_N": 0.01,
                                               "duration_s": 0.4}]))
    t, z = result.series["time_s"], result.series["gap_m"]
    during, after = (t > 0.5) & (t < 0.6), t > 0.95
    assert np.all(z[during] > 0.006 + 1e-5)  # a PD has a finite stiffness: the ball sags
    assert np.all(np.abs(z[after] - 0.006) < 1e-5)
    assert result.metrics.levitated


def test_added_mass_is_rejected_by_the_lag_of_the_thesis_controller():
    result = simulate(_scenario(controller={"design": "thesis-4.88"}, scenario={"duration_s": 1.5},
                                disturbances=[{"kind": "added_mass", "time_s": 0.2, "mass_kg": 0.002}]))
    z, t = result.series["gap_m"], result.series["time_s"]
    assert z[(t > 0.2) & (t < 0.4)].max() > 0.006 + 1e-4  # the heavier ball first drops
    assert abs(result.metrics.final_gap_m - 0.006) < 2e-5  # then the near-integral lag brings it back
    assert np.all(result.series["moving_mass_kg"][t >= 0.2] == pytest.approx(RIG.mass_kg + 0.002))


def test_impulse_gives_the_expected_velocity_kick():
    impulse = 0.001
    result = simulate(_scenario(disturbances=[{"kind": "force_impulse", "time_s": 0.1, "impulse_N_s": impulse}]))
    v, t = result.series["velocity_m_per_s"], result.series["time_s"]
    k = int(np.argmin(np.abs(t - 0.1)))
    assert v[k + 1] - v[k] == pytest.approx(impulse / RIG.mass_kg, rel=0.05)


def test_ripple_shows_at_60_hz_in_the_coil_voltage():
    result = simulate(_scenario(disturbances=[{"kind": "ripple", "amplitude_V": 0.3, "frequency_Hz": 60.0}]))
    volts = result.series["driver_output_V"]
    spectrum = np.abs(np.fft.rfft(volts - volts.mean()))
    freqs = np.fft.rfftfreq(volts.size, 0.001)
    assert freqs[np.argmax(spectrum)] == pytest.approx(60.0, abs=1.0)
    assert np.ptp(result.series["gap_m"]) < 1e-4


def test_noise_is_seeded_and_raises_the_control_effort():
    def run(seed, noise):
        return simulate(_scenario(scenario={"seed": seed, "duration_s": 0.5}, sensor={"noise_rms_V": noise}))
    a, b, c = run(3, 1e-4), run(3, 1e-4), run(4, 1e-4)
    assert np.array_equal(a.series["control_V"], b.series["control_V"])
    assert not np.array_equal(a.series["control_V"], c.series["control_V"])
    assert run(3, 4e-4).metrics.rms_control_V > 2.0 * a.metrics.rms_control_V > 0.0


def test_lift_off_scenario_leaves_the_support_only_when_the_force_exceeds_the_weight():
    result = simulate("lift-off")
    m = result.metrics
    assert m.levitated and m.hit_stop is None and m.lift_off_s is not None and m.lift_off_s > 0.0
    resting = result.series["contact"] > 0
    force = RIG.magnet.force_N(result.series["current_A"][resting], RIG.z_max_m)
    assert np.all(force <= RIG.weight_N * 1.0001)
    assert abs(m.final_gap_m - 0.006) < 2e-5


def _rig_file(tmp_path, name, magnet):
    data = read_rig_dict("mcgill-2015")
    data["name"] = name
    data["magnet"] = magnet
    data["sources"] = {k: v for k, v in data.get("sources", {}).items()
                       if not k.startswith(("magnet.", "uncertainty.magnet."))}
    data["uncertainty"] = {k: v for k, v in data["uncertainty"].items() if not k.startswith("magnet.")}
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(data))
    return str(path)


def test_fitted_law_in_the_kernel_agrees_with_the_equivalent_constant_inductance_law(tmp_path):
    """The fitted law F = i^2/(b0 + b1 z + b2 z^2) equals the constant-inductance law k i^2/(z + zo)^2 when
    b0 = zo^2/k, b1 = 2 zo/k, b2 = 1/k: both run in the kernel (each its own formula), and the fitted one on the
    Python reference path too."""
    k, zo, inductance = RIG.magnet.k1_H_m / 2.0, RIG.magnet.k2_m, float(RIG.magnet.inductance_H(0.006))
    constant = _rig_file(tmp_path, "const", {"law": "constant_inductance", "L_H": inductance,
                                             "k_N_m2_per_A2": k, "z_offset_m": zo})
    fitted = _rig_file(tmp_path, "fitted", {"law": "fitted", "L_H": inductance, "b0_A2_per_N": zo**2 / k,
                                            "b1_A2_per_N_m": 2 * zo / k, "b2_A2_per_N_m2": 1 / k,
                                            "b3_A2_per_N_m3": 0.0})
    reference = {"kind": "step", "step_m": 0.0005, "time_s": 0.05}
    quantizers_off = {"adc_bits": 0}
    fast = prepare(_scenario(scenario={"rig": constant}, reference=reference, sensor=quantizers_off,
                             dac={"bits": 0}))
    slow = prepare(_scenario(scenario={"rig": fitted}, reference=reference, sensor=quantizers_off,
                             dac={"bits": 0}))
    assert fast.compiled and slow.compiled
    z_fast = run_compiled(fast)[0][:, K.R_Z]
    z_slow = simulate(slow.scenario).series["gap_m"]
    z_ref = run_python(fast, rtol=1e-10, atol_m=1e-13)[0][:, K.R_Z]
    z_slow_ref = run_python(slow, rtol=1e-10, atol_m=1e-13)[0][:, K.R_Z]
    assert np.abs(z_fast - z_ref).max() < 1e-6
    assert np.abs(z_slow - z_ref).max() < 1e-6
    assert np.abs(z_slow_ref - z_ref).max() < 1e-7
    assert z_ref.max() > 0.0063


def test_sensor_delay_is_whole_samples():
    result = simulate(_scenario(sensor={"kind": "laser", "delay_samples": 2},
                                reference={"kind": "step", "step_m": 0.0005, "time_s": 0.05}))
    z, measured = result.series["gap_m"], result.series["measured_gap_m"]
    assert np.array_equal(measured[2:], z[:-2])
    assert measured[0] == measured[1] == z[0]


def test_coaxial_lasers_average_two_noisy_readings():
    """z_c = (d + x1 - x2)/2 halves the variance of one laser: the gap estimate's noise is sigma / sqrt(2)."""
    sigma = 2e-6
    result = simulate(_scenario(controller={"design": "pid"}, scenario={"duration_s": 2.0, "seed": 5},
                                sensor={"kind": "coaxial_lasers", "distance_m": 0.08, "noise_rms_m": sigma}))
    residual = result.series["measured_gap_m"] - result.series["gap_m"]
    assert np.std(residual) == pytest.approx(sigma / np.sqrt(2.0), rel=0.1)
    assert result.metrics.levitated


def test_prefilter_shapes_the_reference_and_cuts_the_overshoot():
    """Thesis chapter 5: a first-order prefilter on the reference of the 4.88 loop; the step still counts from
    the first sample the prefiltered reference moves."""
    step = {"kind": "step", "step_m": 0.0005, "time_s": 0.05}
    plain = simulate(_scenario(controller={"design": "thesis-4.88"}, scenario={"duration_s": 2.0}, reference=step))
    shaped = simulate(_scenario(controller={"design": "thesis-4.88"}, scenario={"duration_s": 2.0},
                                reference={**step, "prefilter": "1/(1+s/5)"}))
    r, t = shaped.series["reference_m"], shaped.series["time_s"]
    tau = 0.2  # 1/(1+s/5): r - z0 = 0.5 mm (1 - exp(-(t - 0.05)/0.2)) at the samples, to the Tustin accuracy
    expected = 0.006 + 0.0005 * (1.0 - np.exp(-(t - 0.05) / tau)) * (t >= 0.05)
    tustin_jump = 0.0005 * 0.001 / (2.0 * tau + 0.001)  # Tustin's feedthrough b0 at the step sample
    assert np.abs(r - expected).max() == pytest.approx(tustin_jump, rel=0.01)
    assert shaped.metrics.step_time_s == pytest.approx(0.05, abs=1e-3)
    assert shaped.metrics.overshoot_pct < 0.5 * plain.metrics.overshoot_pct
