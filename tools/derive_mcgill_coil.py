"""Derive the McGill rig's coil L0 (H) and R (ohm), which the thesis does not print, from its P(s) at z0 = 6 mm.

The thesis gives m, k1, k2 and k_driver (section 3.3) and P(s) (eq. 3.61). With the reluctance model, the poles
and gain of the linearization depend on (L0, R); a least-squares fit of log|pole| and log|gain| at 6 mm gives
them, and the 4 mm model (eq. 3.62) is then a prediction. Run: python tools/derive_mcgill_coil.py
"""

import numpy as np
from scipy.optimize import least_squares

from maglab.plant import linearize
from maglab.rig import load_rig, read_rig_dict, rig_from_dict

THESIS = {
    0.006: ([30.5122, -31.3407, -184.378], -7817.5),   # eq. (3.61)
    0.004: ([32.0553, -33.077, -181.1305], -8515.2),   # eq. (3.62)
}


def model(L0_H, R_ohm, z0_m):
    data = read_rig_dict("mcgill-2015")
    data["magnet"]["L0_H"] = L0_H
    data["coil"]["resistance_ohm"] = R_ohm
    poles, _, gain = linearize(rig_from_dict(data), z0_m).zpk()
    return np.sort(poles.real)[::-1], gain


def residuals(params):
    poles, gain = model(*params, 0.006)
    ref_poles, ref_gain = THESIS[0.006]
    return np.concatenate([np.log(np.abs(poles / np.array(ref_poles))), [np.log(gain / ref_gain)]])


def main():
    rig = load_rig("mcgill-2015")
    fit = least_squares(residuals, x0=[rig.magnet.L0_H, rig.coil_resistance_ohm], x_scale=[0.1, 10.0],
                        xtol=1e-14, ftol=1e-14)
    L0, R = fit.x
    print(f"L0_H = {L0:.5g}, resistance_ohm = {R:.5g}")
    for z0, (ref_poles, ref_gain) in THESIS.items():
        poles, gain = model(L0, R, z0)
        pole_err = np.max(np.abs(poles / np.array(ref_poles) - 1.0)) * 100
        print(f"z0 = {z0 * 1e3:.0f} mm: poles {np.round(poles, 4)} (max error {pole_err:.3f} %), "
              f"gain {gain:.1f} (error {(gain / ref_gain - 1) * 100:.3f} %)")


if __name__ == "__main__":
    main()
