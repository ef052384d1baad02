"""Batch evaluator edge cases: repeated closed-loop poles, generic controller families, streaming, bad input."""

import math

import control
import numpy as np
import pytest

from maglab.design import bmethod
from maglab.design.tune_families import (ControllerFamily, MethodBFamily, MethodBStaticErrorFamily,
                                         MethodBZeroErrorFamily, PIDFamily)
from maglab.errors import DesignError
from maglab.lti import as_zpk, frequency_metrics, step_metrics, zpk
from maglab.lti.batch import LoopBatch, evaluate, evaluate_batch, iter_evaluate
from maglab.design.thesis import thesis_plant

PLANT = thesis_plant(6)


def test_repeated_closed_loop_poles_match_the_single_design_analysis():
    # J = 2/(s (s^2 + 4 s + 5)) closes into (s + 1)^2 (s + 2): a double pole, where residues are unusable.
    J = control.tf([2.0], [1.0, 4.0, 5.0, 0.0])
    batch = LoopBatch(rows=np.array([0]), num=np.array([[2.0]]), den=np.array([[1.0, 4.0, 5.0, 0.0]]),
                      specifies="loop", plant_num=np.array([1.0]), plant_den=np.array([1.0]))
    got = evaluate_batch(batch)
    T = zpk([], [-1.0, -1.0, -2.0], 2.0)  # exactly (maglab.lti's Loop(loop=J) adds a spurious 4th pole here)
    two, five = step_metrics(T, 0.02), step_metrics(T, 0.05)
    assert got["stable"][0] and got["final_value"][0] == pytest.approx(1.0)
    assert got["settling_time_2pct_s"][0] == pytest.approx(two.settling_time_s, rel=1e-6)
    assert got["settling_time_5pct_s"][0] == pytest.approx(five.settling_time_s, rel=1e-6)
    assert got["rise_time_s"][0] == pytest.approx(two.rise_time_s, rel=1e-6)
    assert got["overshoot_pct"][0] == pytest.approx(two.overshoot_pct, abs=1e-9)
    margins = frequency_metrics(J)
    assert got["phase_margin_deg"][0] == pytest.approx(margins.phase_margin_deg, abs=1e-6)
    assert got["ms"][0] == pytest.approx(margins.Ms, rel=1e-9)


def test_generic_controller_family_equals_the_vectorized_pid_family():
    def builder(row):
        kp, kd, tf = row
        return control.tf([kp * tf + kd, kp], [tf, 1.0])  # PD with filter

    params = np.array([[-250.0, -5.0, 3e-4], [-300.0, -6.0, 5e-4], [-120.0, -3.0, 2e-4]])
    generic = evaluate(ControllerFamily(PLANT, builder, ("kp", "kd", "tf_s"), name="pdf"), params)
    pid = evaluate(PIDFamily(PLANT), np.column_stack([params[:, 0], np.zeros(3), params[:, 1], params[:, 2]]))
    for name, values in generic.to_dict().items():
        np.testing.assert_allclose(values, getattr(pid, name), rtol=1e-9, err_msg=name)
    assert generic.stable.any()


def test_unstable_candidates_have_no_step_metrics_but_keep_their_margins():
    m = evaluate(MethodBStaticErrorFamily(PLANT), [[0.5, 490, 3], [80, 490, 3]])
    assert list(m.stable) == [False, True]
    assert math.isnan(m.settling_time_2pct_s[0]) and math.isnan(m.peak_control_per_unit[0])
    # Ks = 0.5 < 1 (eq. 4.34): the loop gain must grow by 1/(0.5 x 0.0328) to reach the -1 point
    assert m.gain_margin_upper_db[0] > 0 and np.isfinite(m.cmax[0])


def test_stable_only_keeps_the_stable_rows_and_drops_the_margins_of_the_others():
    family = MethodBStaticErrorFamily(PLANT)
    params = np.column_stack([np.linspace(0.5, 200, 17), np.full(17, 490.0), np.full(17, 3.0)])
    (_, full), = iter_evaluate(family, params)
    (_, tuned), = iter_evaluate(family, params, stable_only=True)
    assert full.stable.any() and not full.stable.all() and list(tuned.stable) == list(full.stable)
    for name, values in full.to_dict().items():  # the stable rows: the same numbers, bit for bit
        np.testing.assert_array_equal(np.asarray(getattr(tuned, name))[full.stable], np.asarray(values)[full.stable])
    unstable = ~full.stable
    assert np.isfinite(full.gain_margin_upper_db[unstable]).all()
    assert np.isnan(tuned.phase_margin_deg[unstable]).all() and np.isnan(tuned.ms[unstable]).all()
    assert np.isnan(tuned.cmax[unstable]).all()


def test_streaming_yields_bounded_chunks_in_order():
    family = MethodBStaticErrorFamily(PLANT)
    params = np.column_stack([np.linspace(60, 120, 23), np.full(23, 490.0), np.full(23, 3.0)])
    chunks = list(iter_evaluate(family, params, chunk_size=5))
    assert [start for start, _ in chunks] == [0, 5, 10, 15, 20] and max(len(m) for _, m in chunks) == 5
    whole = evaluate(family, params)
    np.testing.assert_array_equal(np.concatenate([m.settling_time_2pct_s for _, m in chunks]),
                                  whole.settling_time_2pct_s)
    assert len(evaluate(family, np.zeros((0, 3)))) == 0


@pytest.mark.parametrize("params, message", [
    ([[80, float("nan"), 3]], "Row 0 of the bmethod-static parameters has omega2_rad_s = nan"),
    ([[80, 490, 3], [80, 490, 2.5]], "Row 1 of the bmethod-static parameters has k = 2.5"),
    ([[80, -490, 3]], "omega2_rad_s = -490.0; it must be > 0"),
    ([[80, 490]], "(N, 3) array"),
])
def test_bad_parameters_raise_design_errors(params, message):
    with pytest.raises(DesignError, match=message.replace("(", r"\(").replace(")", r"\)")):
        evaluate(MethodBStaticErrorFamily(PLANT), params)


def test_method_b_families_are_design_bmethod():
    """Same factorization, same names: one candidate's loop and controller are bmethod's (the plant's own a1)."""
    w = np.logspace(-2, 4, 40)
    static = MethodBStaticErrorFamily(PLANT)
    assert static.parameter_names == ("ks", "omega2_rad_s", "k")
    assert static.factors.unstable_poles[0].real == pytest.approx(30.5122, abs=1e-9)
    reference = bmethod(PLANT, 80.0, omega2_rad_s=490.0, k=3, sign=1)
    assert np.allclose(as_zpk(static.loop([80, 490, 3])).freqresp(w),
                       (reference.controller * as_zpk(PLANT)).freqresp(w), rtol=1e-9)
    assert np.allclose(as_zpk(static.controller([80, 490, 3])).freqresp(w), reference.controller.freqresp(w),
                       rtol=1e-9)
    zero = MethodBZeroErrorFamily(PLANT, lead=(70.0, 100.0))
    assert zero.parameter_names == ("loop_dc_gain", "s1_rad_s", "p1_rad_s")
    table44 = bmethod(PLANT, loop_dc_gain=270.0, omega2_rad_s=3000.0, k=3, static_error_lag=(3.0, 0.019),
                      leads=[(70.0, 100.0)], sign=1)
    assert np.allclose(as_zpk(zero.loop([270, 3, 0.019])).freqresp(w),
                       (table44.controller * as_zpk(PLANT)).freqresp(w), rtol=1e-9)
    with pytest.raises(DesignError, match="'ks' or 'loop_dc_gain' followed by"):
        MethodBFamily(PLANT, ("omega2_rad_s",))
