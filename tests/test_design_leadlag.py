"""Lead/lag from (phi_max, omega_max) (4.36), the thesis' leads 4.37 and J21/J22 (4.85-4.86, Table 4.4)."""

import control
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from maglab.design import lead_at_crossover, lead_design, lead_lag, lead_lag_from_section, thesis_table41_design
from maglab.errors import DesignError
from maglab.lti import as_zpk, frequency_metrics


@settings(max_examples=40, deadline=None)
@given(phi=st.floats(-80, 80).filter(lambda x: abs(x) > 0.5), w=st.floats(0.1, 1e4))
def test_lead_lag_gives_phi_max_at_omega_max(phi, w):
    section = lead_lag(phi, w)
    ws = w * np.logspace(-2, 2, 4001)
    phase = np.degrees(np.angle(control.frequency_response(section.tf, ws).complex))
    assert np.degrees(np.angle(complex(section.tf(1j * w)))) == pytest.approx(phi, abs=1e-9)
    assert np.max(np.abs(phase)) <= abs(phi) + 1e-9  # the extremum of the phase is at omega_max
    assert np.sqrt(section.zero_rad_s * section.pole_rad_s) == pytest.approx(w, rel=1e-12)
    back = lead_lag_from_section(section.zero_rad_s, section.pole_rad_s)
    assert back.phi_max_deg == pytest.approx(phi, abs=1e-9)


def test_thesis_4_37_numbers_and_why_they_differ():
    d = thesis_table41_design(80, 490, k=3)
    J = as_zpk(d.controller) * as_zpk(d.plant)
    m = frequency_metrics(J)
    assert m.w_c_rad_s == pytest.approx(72.5, rel=0.02)  # Table 4.1 prints 72.5 rad/s
    ours = lead_at_crossover(J, 15.0, exact=False)  # eq. 4.36 with phi_max = 15 deg at omega_c
    assert (ours.zero_rad_s, ours.pole_rad_s) == pytest.approx((54.7, 92.9), abs=0.1)
    printed = lead_lag_from_section(156.0, 738.0)
    # (156, 738) is a 40.6 deg lead centred at 339 rad/s = 4.7 omega_c; 4.36 gives that alpha when 15 is taken
    # as radians: sin(15 rad) = 0.650.
    assert printed.phi_max_deg == pytest.approx(40.6, abs=0.05)
    assert printed.omega_max_rad_s == pytest.approx(339.3, abs=0.1)
    assert (1 - np.sin(15.0)) / (1 + np.sin(15.0)) == pytest.approx(printed.alpha, rel=0.01)
    # The printed lead gives Table 4.2's PM of 62.3 deg; ours (15 deg at omega_c) gives less than 42 + 15.
    pm_printed = frequency_metrics(J * as_zpk(printed.tf)).phase_margin_deg
    assert pm_printed == pytest.approx(62.3, abs=0.1)
    pm_ours = frequency_metrics(J * as_zpk(ours.tf)).phase_margin_deg
    assert m.phase_margin_deg < pm_ours < m.phase_margin_deg + 15.0


def test_exact_crossover_lead_reaches_the_target():
    d = thesis_table41_design(80, 490, k=3)
    for increase in (10.0, 15.0, 25.0):
        out = lead_design(d.plant, d.controller, increase, exact=True)
        before = out.spec["phase_margin_before_deg"]
        assert out.analysis.margins.phase_margin_deg == pytest.approx(before + increase, abs=1e-6)
        lead = out.parameters["lead"]
        assert out.analysis.margins.w_c_rad_s == pytest.approx(lead["omega_max_rad_s"], rel=1e-6)


def test_lead_bad_input():
    with pytest.raises(DesignError, match="phi_max_deg"):
        lead_lag(float("nan"), 10.0)
    with pytest.raises(DesignError, match="phi_max_deg"):
        lead_lag(0.0, 10.0)
    with pytest.raises(DesignError, match="omega_max_rad_s"):
        lead_lag(20.0, -1.0)
    d = thesis_table41_design(80, 490, k=3)
    with pytest.raises(DesignError, match="No single lead"):
        lead_design(d.plant, d.controller, 85.0)
