"""Force-field identification: Mudry's numbers from the shipped CSV, the direct fit, synthetic recovery, fragments."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maglab.errors import DataError, OperatingPointError
from maglab.identify import identify_force_field, rig_fragment
from maglab.identify import synthetic
from maglab.rig import bundled_data_path, read_rig_dict, rig_from_dict
from maglab.rig.magnet import ReluctanceLaw

MUDRY_CSV = bundled_data_path("mudry_force_field.csv")
SEEDS = range(8)


@pytest.fixture(scope="module")
def mudry():
    return identify_force_field(MUDRY_CSV, tau_s=0.022, resistance_ohm=80.0)


def test_mudry_numbers_from_the_shipped_csv(mudry):
    # Mudry 3.1-3.3: ki = 0.66 N/A, kz = 12 N/m, a = 3.3 mm, Delta L_max = 0.34 H, L0 = 1.76 H, gamma = 5.2.
    assert mudry.ki_N_per_A == pytest.approx(0.66, abs=0.01)
    assert mudry.kz_N_per_m == pytest.approx(12.1, abs=0.2)
    assert mudry.a_m == pytest.approx(3.3e-3, abs=0.1e-3)
    assert mudry.delta_L_max_H == pytest.approx(0.34, abs=0.01)
    assert mudry.gamma == pytest.approx(5.2, abs=0.1)
    assert mudry.L0_H == pytest.approx(1.76, rel=1e-12)


def test_default_operating_point_is_mudrys(mudry):
    op = mudry.operating_point
    assert (op.z0_m, op.i0_A) == (0.017, 0.3)
    assert op.F0_N == pytest.approx(0.0125 * 9.81, rel=1e-12)  # the bare ball's weight, 123 mN
    d = mudry.to_dict()
    assert d["ki_theory_N_per_A"] == pytest.approx(0.82, abs=0.01)  # Mudry: 2 F0/i0 = 0.83 (with F0 rounded)
    assert d["kz_max_N_per_m"] == pytest.approx(14.5, abs=0.1)


def test_chosen_operating_point_changes_the_estimates():
    other = identify_force_field(MUDRY_CSV, z0_m=0.022)
    assert other.operating_point.z0_m == 0.022
    assert other.operating_point.i0_A == 0.39  # bare-ball lift-off at 22 mm
    assert other.physical and other.a_m > identify_force_field(MUDRY_CSV).a_m
    given = identify_force_field(MUDRY_CSV, i0_A=0.35)
    fit_17mm = [g for g in given.gap_fits if g["gap_m"] == 0.017][0]
    parabola_17mm = [fit_17mm["c2_N_per_A2"], fit_17mm["c1_N_per_A"], fit_17mm["c0_N"]]
    assert given.operating_point.F0_N == pytest.approx(np.polyval(parabola_17mm, 0.35), rel=1e-12)
    assert given.ki_N_per_A > identify_force_field(MUDRY_CSV).ki_N_per_A  # the parabola is convex


def test_non_physical_local_estimates_are_flagged_and_give_no_fragment():
    # At z0 = 12 mm the 1/F(z) parabola is so steep that a = 2 F0/kz - z0 < 0.
    near = identify_force_field(MUDRY_CSV, z0_m=0.012)
    assert near.a_m < 0 and not near.physical
    assert near.to_dict()["physical"] is False
    with pytest.raises(DataError, match="a reluctance law needs both > 0"):
        rig_fragment(near)


def test_operating_point_must_be_a_measured_gap():
    with pytest.raises(OperatingPointError, match="z0_m.*0.012, 0.017, 0.022.*0.015"):
        identify_force_field(MUDRY_CSV, z0_m=0.015)
    with pytest.raises(OperatingPointError, match="i0_A.*-0.1"):
        identify_force_field(MUDRY_CSV, i0_A=-0.1)
    with pytest.raises(OperatingPointError, match="tau_s.*resistance_ohm"):
        identify_force_field(MUDRY_CSV, tau_s=0.022)


def test_direct_fit_beats_the_parabola_law_on_mudrys_data(mudry):
    direct = mudry.direct
    assert direct.n_points == 12
    law = ReluctanceLaw(1.0, direct.k1_H_m, direct.k2_m)
    data = mudry.data
    measured = ~data.is_origin
    residual = data.force_N[measured] - law.force_N(data.current_A[measured], data.gap_m[measured])
    assert direct.rms_N == pytest.approx(np.sqrt(np.mean(residual**2)), rel=1e-9)
    assert direct.rms_N < mudry.rms_parabola_law_N / 2.5  # measured: 10.8 mN vs 31.9 mN
    # Mudry's data grow slower than i^2, so the best reluctance law has a < 0: reported, flagged non-physical.
    assert direct.k2_m < 0 and not direct.physical
    with pytest.raises(DataError, match="direct fit gives k1"):
        rig_fragment(mudry, estimator="direct")


def _write(tmp_path, text, name="data.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("k1, k2", [(1.12e-3, 3.3e-3), (4.3892e-4, 0.0146)])
def test_both_estimators_are_exact_on_noise_free_model_data(tmp_path, k1, k2):
    result = identify_force_field(_write(tmp_path, synthetic.force_field_csv(k1, k2)), tau_s=0.022,
                                  resistance_ohm=80.0)
    law = ReluctanceLaw(1.76, k1, k2)
    op = result.operating_point
    assert result.a_m == pytest.approx(k2, rel=1e-6)
    assert result.delta_L_max_H == pytest.approx(k1 / k2, rel=1e-6)
    assert result.gamma == pytest.approx(law.gamma, rel=1e-6)
    assert result.ki_N_per_A == pytest.approx(law.dforce_di(op.i0_A, op.z0_m), rel=1e-6)
    assert result.kz_N_per_m == pytest.approx(-law.dforce_dz(op.i0_A, op.z0_m), rel=1e-6)
    assert (result.direct.k1_H_m, result.direct.k2_m) == pytest.approx((k1, k2), rel=1e-6)


def _zscores(estimates, truths, stds):
    return [(e - t) / s for e, t, s in zip(estimates, truths, stds)]


def _check_calibrated(z, stds, truths):
    """Every error within 4.5 reported sigmas, sigmas informative (< 20 %), and their scale right on average."""
    z = np.asarray(z)
    assert np.all(np.abs(z) < 4.5), z
    assert np.all(np.asarray(stds) < 0.2 * np.abs(truths))
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert np.all((rms > 0.4) & (rms < 1.8)), rms


def test_noisy_synthetic_data_recovered_within_reported_uncertainty(tmp_path):
    k1, k2 = 1.12e-3, 3.3e-3
    law = ReluctanceLaw(1.76, k1, k2)
    z_parabola, z_direct, stds_p, stds_d = [], [], [], []
    for seed in SEEDS:
        path = _write(tmp_path, synthetic.force_field_csv(k1, k2, noise_N=1e-3, n_loads=8, seed=seed))
        result = identify_force_field(path, tau_s=0.022, resistance_ohm=80.0)
        op = result.operating_point
        names = ["ki_N_per_A", "kz_N_per_m", "a_m", "delta_L_max_H", "gamma"]
        truths_p = [law.dforce_di(op.i0_A, op.z0_m), -law.dforce_dz(op.i0_A, op.z0_m), k2, k1 / k2, law.gamma]
        stds = [result.uncertainties[n] for n in names]
        z_parabola.append(_zscores([getattr(result, n) for n in names], truths_p, stds))
        stds_p.append(stds)
        direct = result.direct
        names = ["k1_H_m", "k2_m", "delta_L_max_H", "gamma"]
        truths_d = [k1, k2, k1 / k2, law.gamma]
        stds = [direct.uncertainties[n] for n in names]
        z_direct.append(_zscores([getattr(direct, n) for n in names], truths_d, stds))
        stds_d.append(stds)
        assert direct.physical
    _check_calibrated(z_parabola, stds_p, truths_p)
    _check_calibrated(z_direct, stds_d, truths_d)


def test_fragment_is_a_valid_magnet_for_a_rig(mudry):
    fragment = rig_fragment(mudry)
    assert fragment["magnet"]["k1_H_m"] == pytest.approx(mudry.a_m * mudry.delta_L_max_H)
    assert "identified by maglab identify force-field from" in fragment["sources"]["magnet.k2_m"]
    rig_dict = read_rig_dict("heig-vd-2008")
    rig_dict["magnet"] = fragment["magnet"]
    rig_dict["coil"] = fragment["coil"]
    rig_dict["sources"] = fragment["sources"]
    rig = rig_from_dict(rig_dict)
    assert rig.magnet.gamma == pytest.approx(mudry.gamma, rel=1e-12)
    assert rig.magnet.a_m == pytest.approx(mudry.a_m, rel=1e-12)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(k1=st.floats(1e-4, 3e-3), k2=st.floats(1e-3, 2e-2))
def test_property_noise_free_data_give_the_parameters_back(tmp_path_factory, k1, k2):
    path = tmp_path_factory.mktemp("ff") / "ff.csv"
    path.write_text(synthetic.force_field_csv(k1, k2))
    result = identify_force_field(path)
    assert (result.a_m, result.delta_L_max_H) == pytest.approx((k2, k1 / k2), rel=1e-6)
    assert (result.direct.k1_H_m, result.direct.k2_m) == pytest.approx((k1, k2), rel=1e-6)
    assert result.direct.rms_N < 1e-9 and result.physical and result.direct.physical


def test_without_n_masses_the_operating_current_must_be_given(tmp_path):
    text = "\n".join(",".join(c for k, c in enumerate(line.split(",")) if k != 1)
                     for line in MUDRY_CSV.read_text().splitlines() if not line.startswith("#"))
    path = _write(tmp_path, text + "\n")
    with pytest.raises(DataError, match="no bare-ball row.*--i0"):
        identify_force_field(path)
    assert identify_force_field(path, i0_A=0.3).operating_point.z0_m == 0.017
