"""Thesis Tables 4.1, 4.3 (column 1) and 4.4 reproduced from the loops of GUIDE.md and the thesis' Matlab
programs, with unity negative feedback, MATLAB's 2 % settling band and Cmax = ||J/P||_inf.

Each printed number is compared within 2 % (0.1 point for overshoots printed with decimals, 0.5 degree
for PM). Exceptions are listed in DISCREPANCIES with the evidence; those are checked against an
independent dense simulation instead (docs/analysis.md, "Reproducing the thesis tables").
"""

import math

import numpy as np
import pytest
import scipy.signal

from maglab.lti import Loop, analyze, parse_zpk, zpk

A1 = 30.51
# The plant of the thesis' Matlab programs (a1, a2, a3, Ka) and eq. (3.61) (the brief's P).
PLANT_PROGRAM = zpk([], [30.51, -31.34, -184.38], -7817.5)
PLANT_361 = parse_zpk("-7817.5/((s-30.5122)*(s+31.3407)*(s+184.378))")


def table41_loop(Ks, w2, k=3):
    """J = Ks (w2/(s+w2))^k / (s - a1)  (GUIDE.md)."""
    return parse_zpk(f"{Ks}*({w2}/(s+{w2}))^{k}/(s-{A1})")


def table43_loop(Ks, s1, p1, lead=None, w2=3000, k=3):
    """J = -Ks J3 J11 J2 / (1 - s/a1), J3 = (w2/(s+w2))^k, J11 = (1+s/s1)/(1+s/p1)  (program 3, eq. 4.56)."""
    text = f"-{Ks}*({w2}/(s+{w2}))^{k}*(1+s/{s1})/(1+s/{p1})/(1-s/{A1})"
    if lead is not None:
        text += f"*(1+s/{lead[0]})/(1+s/{lead[1]})"
    return parse_zpk(text)


# name: (loop, printed values). Times in ms, Cmax absolute (Table 4.1) or dB (4.3, 4.4).
TABLE_41 = {
    "4.1 col 1": (table41_loop(80, 490), dict(Cmax=981.5, ts=34.6, os=1.8, ess=60, tr=21.3, tp=47.1, GM=-8.37,
                                               PM=42, Ms_db=4.3, wc=72.5)),
    "4.1 col 2": (table41_loop(139, 900), dict(Cmax=5.6e3, ts=17.6, os=1.9, ess=30, tr=10.6, tp=23.3, GM=-13.2,
                                                PM=52, Ms_db=3.45, wc=131)),
    "4.1 col 3": (table41_loop(226, 1500), dict(Cmax=2.5e4, ts=10.0, os=1.9, ess=15, tr=6.1, tp=13.4, GM=15,
                                                 PM=57.3, Ms_db=3.17, wc=217)),
}
TABLE_43_44 = {
    "4.3 col 1": (table43_loop(270, 3, 0.019), dict(Cmax_db=87.3, ts=459, os_int=105, tr=18.5, tp=105, GM=-4.65,
                                                     PM=47.9, wc=42.66, Ms_db=3.78)),
    "4.4 col 1": (table43_loop(270, 3, 0.019), dict(ts=459, tr=18.5, tp=105.9, os_int=105, Ms_db=3.78, PM=47.9,
                                                     GM=-4.65, Cmax_db=87.3)),
    "4.4 col 2": (table43_loop(270, 3, 0.019, (70, 100)), dict(ts=461, tr=17.8, tp=113.9, os_int=96, Ms_db=3.26,
                                                               PM=60.3, GM=-4.78, Cmax_db=90.4)),
    "4.4 col 3": (table43_loop(270, 3, 0.019, (45, 70)), dict(ts=471, tr=16.2, tp=124, os=90.81, Ms_db=2.81,
                                                              PM=68.6, GM=-4.92, Cmax_db=91.1)),
}
# (table, key) -> why it is not within 2 %, and the looser bound the printed value still meets.
DISCREPANCIES = {
    ("4.1 col 2", "ts"): ("exact 17.25 ms; the response is inside the 2 % band from the rise on "
                          "(overshoot 1.90 %), so 17.6 ms is a coarse-grid reading", 0.025),
    ("4.3 col 1", "tr"): ("exact 18.13 ms; MATLAB's auto-grid over a 1.5 s horizon is coarse on the 18 ms rise",
                          0.025),
    ("4.4 col 1", "tr"): ("same loop as 4.3 col 1", 0.025),
    ("4.4 col 2", "tr"): ("exact 17.25 ms vs 17.8 printed; ts, PM, GM, Ms, Cmax of the same column match",
                          0.035),
    ("4.4 col 2", "tp"): ("exact 116.18 ms; the peak is flat (y changes by 1e-4 over +-1 ms), so a coarse "
                          "grid reads it ms away", 0.025),
}


def measured(loop, plant=PLANT_PROGRAM):
    result = analyze(Loop(loop=loop, plant=plant))
    step, margins = result.step, result.margins
    return result, dict(
        ts=step.settling_time_s * 1e3, tr=step.rise_time_s * 1e3, tp=step.peak_time_s * 1e3,
        os=step.overshoot_pct, os_int=step.overshoot_pct, ess=100 * abs(step.steady_state_error),
        GM=margins.gain_margin_db, PM=margins.phase_margin_deg, wc=margins.w_c_rad_s, Ms_db=margins.Ms_db,
        Cmax=result.controller.hinf, Cmax_db=result.controller.hinf_db)


def check(table, printed, got):
    for key, value in printed.items():
        mine = got[key]
        if key == "os":  # printed with decimals
            assert abs(mine - value) <= 0.1, (table, key, mine, value)
        elif key == "os_int":  # printed as integers, truncated (105.17 -> 105, 82.64 -> 82, 56.89 -> 56)
            assert value <= mine < value + 1, (table, key, mine, value)
        elif key == "PM":
            assert abs(mine - value) <= 0.5, (table, key, mine, value)
        elif key == "ess":  # printed rounded to 5 % (61.6 -> 60, 28.1 -> 30, 15.6 -> 15)
            assert abs(mine - value) <= 2.5, (table, key, mine, value)
        elif (table, key) in DISCREPANCIES:
            bound = DISCREPANCIES[(table, key)][1]
            assert abs(mine - value) <= bound * abs(value), (table, key, mine, value)
        else:
            assert abs(mine - value) <= 0.02 * abs(value), (table, key, mine, value)


@pytest.mark.parametrize("table", sorted(TABLE_41))
def test_table_41(table):
    loop, printed = TABLE_41[table]
    result, got = measured(loop)
    check(table, printed, got)
    assert result.closed_loop_stable
    assert result.nyquist.open_loop_rhp_poles == 1 and result.nyquist.encirclements_ccw == 1
    # Final value from the closed form T(0) = Ks/(Ks - a1).
    Ks = -loop.dc_gain() * A1
    assert math.isclose(result.step.final_value, Ks / (Ks - A1), rel_tol=1e-12)
    # Both gain margins are reported: a lower one at w = 0 (J(0) = -Ks/a1) and an upper one.
    gms = result.margins.gain_margins
    assert [g.kind for g in gms] == ["lower", "upper"]
    assert gms[0].w_rad_s == 0 and math.isclose(gms[0].db, -20 * math.log10(Ks / A1), rel_tol=1e-12)


def test_table_41_column_1_second_gain_margin_and_plant_361():
    """GUIDE: col 1 has -8.37 dB and +13.4 dB at 258 rad/s; Cmax with the brief's P (3.61) is 981.5 too."""
    result, got = measured(TABLE_41["4.1 col 1"][0], plant=PLANT_361)
    upper = result.margins.gain_margins[1]
    assert abs(upper.db - 13.4) <= 0.02 * 13.4 and abs(upper.w_rad_s - 258) <= 0.02 * 258
    assert abs(got["Cmax"] - 981.5) <= 0.002 * 981.5


@pytest.mark.parametrize("table", sorted(TABLE_43_44))
def test_tables_43_44(table):
    loop, printed = TABLE_43_44[table]
    result, got = measured(loop)
    check(table, printed, got)
    assert result.closed_loop_stable
    # Three gain margins (w = 0, the low-frequency crossing the table prints, the upper one).
    kinds = [g.kind for g in result.margins.gain_margins]
    assert kinds == ["lower", "lower", "upper"]


def _dense_step(loop, t_end_s, dt_s):
    """Independent reference: python-control TF -> scipy state space, ZOH-exact step on a fine grid."""
    T = loop.to_tf().feedback(1)
    num, den = T.num[0][0], T.den[0][0]
    t = np.arange(0.0, t_end_s, dt_s)
    _, y = scipy.signal.step(scipy.signal.lti(num, den), T=t)
    return t, y


@pytest.mark.parametrize("table,key", sorted(DISCREPANCIES))
def test_discrepancies_are_the_exact_values(table, key):
    """Where the thesis differs by more than 2 %, a dense independent simulation agrees with our value."""
    loop = {**TABLE_41, **TABLE_43_44}[table][0]
    _, got = measured(loop)
    horizon = 0.05 if table.startswith("4.1") else 0.15
    t, y = _dense_step(loop, horizon, 1e-6)
    yf = analyze(Loop(loop=loop)).step.final_value
    if key == "tr":
        t10 = np.interp(0.1 * yf, y[: np.argmax(y >= 0.9 * yf) + 1], t[: np.argmax(y >= 0.9 * yf) + 1])
        t90 = np.interp(0.9 * yf, y[: np.argmax(y >= 0.95 * yf) + 1], t[: np.argmax(y >= 0.95 * yf) + 1])
        reference = (t90 - t10) * 1e3
    elif key == "tp":
        reference = t[np.argmax(y)] * 1e3
    else:
        outside = np.nonzero(np.abs(y - yf) > 0.02 * abs(yf))[0]
        reference = t[outside[-1] + 1] * 1e3
    assert abs(got[key] - reference) <= 1e-3 * reference, (table, key, got[key], reference)
