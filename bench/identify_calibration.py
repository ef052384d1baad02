"""Are the uncertainties `maglab identify` reports the right size? Monte Carlo over seeded synthetic files.

For each method, synthetic files are made from known parameters plus Gaussian noise (maglab.identify.synthetic);
the standardized errors (estimate - truth) / reported sigma should have mean ~0 and RMS ~1 (a little above 1
with few degrees of freedom: Student's t).

    python bench/identify_calibration.py [SEEDS]
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

from maglab.identify import (
    identify_coil_step,
    identify_driver,
    identify_equilibrium,
    identify_force_field,
    identify_sensor,
    synthetic,
)
from maglab.rig import load_rig
from maglab.rig.magnet import ReluctanceLaw


def _force_field(path, seed):
    k1, k2 = 1.12e-3, 3.3e-3
    path.write_text(synthetic.force_field_csv(k1, k2, noise_N=1e-3, n_loads=8, seed=seed))
    r = identify_force_field(path)
    law = ReluctanceLaw(1.0, k1, k2)
    op = r.operating_point
    pairs = {"parabolas a_m": (r.a_m, k2, r.uncertainties["a_m"]),
             "parabolas kz_N_per_m": (r.kz_N_per_m, -law.dforce_dz(op.i0_A, op.z0_m), r.uncertainties["kz_N_per_m"]),
             "direct k1_H_m": (r.direct.k1_H_m, k1, r.direct.uncertainties["k1_H_m"]),
             "direct k2_m": (r.direct.k2_m, k2, r.direct.uncertainties["k2_m"])}
    return pairs


def _equilibrium(path, seed):
    path.write_text(synthetic.equilibrium_csv(4.3892e-4, 0.0146, noise_A=1e-3, seed=seed))
    r = identify_equilibrium(path)
    return {"k1_H_m": (r.k1_H_m, 4.3892e-4, r.uncertainties["k1_H_m"]),
            "k2_m": (r.k2_m, 0.0146, r.uncertainties["k2_m"])}


def _coil_step(path, seed):
    path.write_text(synthetic.coil_step_csv(80.0, 1.76, step_voltage_V=60.0, noise_A=3e-3, seed=seed))
    r = identify_coil_step(path, step_voltage_V=60.0, step_time_s=0.005)
    return {"tau_s": (r.tau_s, 0.022, r.uncertainties["tau_s"]), "L0_H": (r.L0_H, 1.76, r.uncertainties["L0_H"])}


def _driver(path, seed):
    path.write_text(synthetic.driver_csv(gain_V_per_V=24.6603, offset_V=0.0344, gain_A_per_V=0.9747, offset_A=0.0014,
                                         noise_V=4e-3, noise_A=1e-4, seed=seed))
    fit = identify_driver(path).fits["coil_voltage_V"]
    return {"gain_V_per_V": (fit["gain_V_per_V"], 24.6603, fit["uncertainties"]["gain_V_per_V"])}


def _sensor(path, seed):
    truth = load_rig("mcgill-2015").sensor
    path.write_text(synthetic.sensor_csv(truth, noise_V=5e-4, seed=seed))
    r = identify_sensor(path)
    s, c = truth.slopes_V_per_m, truth.intercepts_V
    b1 = (c[1] - c[0]) / (s[0] - s[1])
    return {"breakpoint 1 (m)": (r.calibration.breakpoints_m[0], b1, r.uncertainties["breakpoints_m"][0]),
            "slope 2 (V/m)": (r.calibration.slopes_V_per_m[1], s[1], r.uncertainties["slopes_V_per_m"][1])}


def main(seeds=100):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "synthetic.csv"
        print(f"{'method':<12} {'parameter':<22} {'mean z':>7} {'rms z':>6} {'max |z|':>8}   ({seeds} seeds)")
        for name, run in [("force-field", _force_field), ("equilibrium", _equilibrium), ("coil-step", _coil_step),
                          ("driver", _driver), ("sensor", _sensor)]:
            z = {}
            for seed in range(seeds):
                for key, (estimate, truth, sigma) in run(path, seed).items():
                    z.setdefault(key, []).append((estimate - truth) / sigma)
            for key, values in z.items():
                values = np.asarray(values)
                print(f"{name:<12} {key:<22} {values.mean():7.2f} {np.sqrt(np.mean(values**2)):6.2f} "
                      f"{np.abs(values).max():8.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
