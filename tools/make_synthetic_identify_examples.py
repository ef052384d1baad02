"""Write the SYNTHETIC example files of `maglab identify` into src/maglab/rig/data/ (run from the repository root).

They are made by maglab.identify.synthetic from the sources' published parameters plus seeded noise, and say so
in their first line; they are examples of the formats, not measurements. (The only measured example is
mudry_force_field.csv, Mudry's own data.)

    python tools/make_synthetic_identify_examples.py
"""

from pathlib import Path

from maglab.identify import synthetic
from maglab.rig import load_rig

DATA = Path(__file__).resolve().parents[1] / "src" / "maglab" / "rig" / "data"
SEED = 2015

FILES = {
    # thesis 3.3: k1 = 2/alpha1^2 = 4.3892e-4 H m, k2 = alpha0/alpha1 = 0.0146 m, m = 10.85 g
    "synthetic_mcgill_equilibrium.csv": synthetic.equilibrium_csv(4.3892e-4, 0.0146, mass_kg=0.01085,
                                                                  noise_A=1e-3, seed=SEED),
    # Mudry 3.2: 60 V step, R = 80 ohm, tau = 22 ms (L0 = 1.76 H)
    "synthetic_heig_coil_step.csv": synthetic.coil_step_csv(80.0, 1.76, step_voltage_V=60.0, step_time_s=0.005,
                                                            noise_A=3e-3, seed=SEED),
    # thesis (3.40) and 3.3: U = 24.6603 U_d + 0.0344, I = 0.9747 U_d + 0.0014
    "synthetic_mcgill_driver.csv": synthetic.driver_csv(gain_V_per_V=24.6603, offset_V=0.0344, gain_A_per_V=0.9747,
                                                        offset_A=0.0014, noise_V=0.004, noise_A=1e-4, seed=SEED),
    # thesis eq. 2.1-2.3 (the mcgill-2015 rig's sensor)
    "synthetic_mcgill_sensor.csv": synthetic.sensor_csv(load_rig("mcgill-2015").sensor, noise_V=5e-4, seed=SEED),
}


def main():
    for name, text in FILES.items():
        (DATA / name).write_text(text, encoding="utf-8")
        print(f"wrote {DATA / name}")


if __name__ == "__main__":
    main()
