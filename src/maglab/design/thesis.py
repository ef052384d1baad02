"""The thesis' maglev designs (Houimdi 2015, chapter 4), reproduced on its own plant P(s) (eq. 3.61).

Sign convention: the thesis prints C(s) with a positive gain (4.84, 4.88) while 4.83 gives Ksc = -22.55 Ks; with
maglab's unity negative feedback and P's negative gain the stabilizing controller is C = -6100 (...). The printed
4.84/4.88 also use (1 + s/181.13), the a3 of the 4 mm plant (3.62), not 184.378 of 3.61: :func:`thesis_controller`
keeps the printed numbers, :func:`thesis_bmethod` derives C from Ks on the 3.61 plant (Ksc = -6089.6 for Ks = 270).
"""

from maglab.design.base import make_design
from maglab.design.bmethod import bmethod, first_order, low_pass_power
from maglab.design.factor import factor_plant
from maglab.errors import DesignError
from maglab.lti import zpk

# Eq. 3.61 (z0 = 6 mm) and 3.62 (z0 = 4 mm): P(s) = Ka / ((s - a1)(s + a2)(s + a3)), driver volts -> gap m.
THESIS_POLES_6MM = (30.5122, -31.3407, -184.378)
THESIS_GAIN_6MM = -7817.5
THESIS_POLES_4MM = (32.0553, -33.077, -181.1305)
THESIS_GAIN_4MM = -8515.2
# Tables 4.3/4.4 column 1 (the chosen design) and the leads of 4.85-4.86.
TABLE43_LOOP_DC_GAIN = 270.0  # printed as "Ks" in Tables 4.3/4.4: the loop's DC gain |J(0)| (bmethod's loop_dc_gain)
TABLE43_LAG = (3.0, 0.019)
TABLE43_OMEGA2 = 3000.0
TABLE43_K = 3
J21 = (70.0, 100.0)
J22 = (45.0, 70.0)


def thesis_plant(gap_mm=6):
    """P(s) of eq. 3.61 (``gap_mm=6``) or 3.62 (``gap_mm=4``) as a TransferFunction."""
    return thesis_plant_zpk(gap_mm).to_tf()


def thesis_plant_zpk(gap_mm=6):
    """P(s) of eq. 3.61 (``gap_mm=6``) or 3.62 (``gap_mm=4``) as a :class:`maglab.lti.Zpk` (the printed poles)."""
    if gap_mm == 6:
        return zpk([], list(THESIS_POLES_6MM), THESIS_GAIN_6MM)
    if gap_mm == 4:
        return zpk([], list(THESIS_POLES_4MM), THESIS_GAIN_4MM)
    raise DesignError(f"The 'gap_mm' parameter of thesis_plant must be one of 6, 4. Got {gap_mm!r} instead.")


def thesis_table41_design(ks_table, omega2_rad_s, k=3, plant=None, analyze=True):
    """Table 4.1's loop ``J = Ks (w2/(s + w2))^k / (s - a1)`` (GUIDE errata) as a Method B design.

    With the monic ``P2 = 1/(s - a1)`` this is Method B with ``ks = Ks`` and sign +1 (Table 4.1's Ks is maglab's
    ``ks``), a1 the plant's unstable pole (30.5122 rad/s on 3.61).
    """
    plant = thesis_plant(6) if plant is None else plant
    unstable = factor_plant(plant).unstable_poles
    if unstable.size != 1 or unstable[0].imag != 0 or unstable[0].real <= 0:
        raise DesignError(f"Table 4.1's loop needs a plant with one real unstable pole a1. Got unstable poles "
                          f"{[complex(p) for p in unstable]} instead.")
    return bmethod(plant, ks_table, omega2_rad_s=omega2_rad_s, k=k, sign=1, analyze=analyze)


def thesis_bmethod(leads=(), loop_dc_gain=TABLE43_LOOP_DC_GAIN, plant=None, analyze=True,
                   static_error_lag=TABLE43_LAG):
    """Tables 4.3/4.4: ``J = -Ks J3 J11 J2 / (1 - s/a1)``, w2 = 3000, k = 3, J11 = (1 + s/s1)/(1 + s/p1) with
    (s1, p1) = ``static_error_lag`` (default (3, 0.019) rad/s, Table 4.3 column 1). The tables' "Ks" is the loop
    DC gain ``|J(0)|`` (``loop_dc_gain``, default 270); maglab's ``ks`` is then 270 a1 (sign +1, monic P2)."""
    plant = thesis_plant(6) if plant is None else plant
    return bmethod(plant, loop_dc_gain=loop_dc_gain, omega2_rad_s=TABLE43_OMEGA2, k=TABLE43_K,
                   static_error_lag=static_error_lag, leads=leads, sign=1, analyze=analyze)


def thesis_controller_zpk(equation="4.84"):
    """C(s) exactly as printed in eq. 4.84 (J2 = 1) or 4.88 (J2 = J21), as factors, with maglab's sign:

    C = -6100 (1 + s/3)/(1 + s/0.019) [(1 + s/70)/(1 + s/100)] (1/(1 + s/3000))^3 (1 + s/31.34)(1 + s/181.13).
    """
    if equation not in ("4.84", "4.88"):
        raise DesignError(f"The 'equation' parameter of thesis_controller must be one of '4.84', '4.88'. "
                          f"Got {equation!r} instead.")
    c = (first_order(3.0, 0.019) * low_pass_power(3000.0, 3) * zpk([-31.34, -181.13], [], 1 / (31.34 * 181.13))
         ).scaled(-6100.0)
    return c * first_order(70.0, 100.0) if equation == "4.88" else c


def thesis_controller(equation="4.84"):
    """:func:`thesis_controller_zpk` as a python-control TransferFunction."""
    return thesis_controller_zpk(equation).to_tf()


def thesis_controller_design(equation="4.84", plant=None, analyze=True):
    """The printed controller of 4.84/4.88 on P(s) of 3.61, as a Design."""
    plant = thesis_plant(6) if plant is None else plant
    notes = ("Printed coefficients kept: gain 6100 (sign flipped for negative feedback), a3 = 181.13 "
             "(the 4 mm plant's) instead of 184.378.",)
    return make_design(f"thesis_{equation}", plant, thesis_controller_zpk(equation), {"equation": equation},
                       {"equation": equation}, notes=notes, analyze=analyze)
