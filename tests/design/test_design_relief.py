"""Loaded transmission error and tip-relief optimisation on the seed paper's Table 3 pair."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.design import PairRelief, optimise_relief, seed_pair, te_fluctuation, te_step_ratio, transmission_error
from gearpipe.simulate import TipRelief, mesh_stiffness

DESIGN_LOAD = 7.62  # N m, seed Table 3


@pytest.fixture(scope="module")
def pair():
    return seed_pair()


@pytest.fixture(scope="module")
def optimum(pair):
    return optimise_relief(pair, [DESIGN_LOAD], maxiter=30, n_points=128, random_state=0)


def test_seed_pair_is_table_3(pair):
    assert (pair.z1, pair.z2, pair.module, pair.face_width) == (47, 61, 2.5e-3, 0.021)
    assert 1.7 < pair.contact_ratio < 1.8


def test_static_te_without_relief_is_load_over_mesh_stiffness(pair):
    te, angle = transmission_error(pair, [DESIGN_LOAD, 100.0], n_points=256)
    k = mesh_stiffness(pair, angle)
    force = np.array([DESIGN_LOAD, 100.0])[:, None] / pair.base_radius2
    np.testing.assert_allclose(te, force / k, rtol=1e-12)
    # the unmodified curve steps between single and double contact (Fig. 8, dashed)
    assert np.all(te_step_ratio(te) > 0.8)


def test_relief_off_contact_carries_no_load(pair):
    """A pair relieved beyond the deflection does not touch: the other pair alone carries F."""
    big = PairRelief(TipRelief(50e-6, 3e-3, "linear", "pinion"), TipRelief(50e-6, 3e-3, "linear", "gear"))
    te, angle = transmission_error(pair, DESIGN_LOAD, relief=big, n_points=256)
    from gearpipe.simulate import tooth_pair_stiffness
    step = 2 * np.pi / pair.z1
    k_new, k_old = tooth_pair_stiffness(pair, angle), tooth_pair_stiffness(pair, angle + step)
    s_new = pair.start_of_contact + pair.base_radius1 * angle
    s_old = s_new + pair.base_radius1 * step
    e_new, e_old = big.deviation(pair, s_new), big.deviation(pair, s_old)
    force = DESIGN_LOAD / pair.base_radius2
    # where exactly one pair has no relief, it alone carries the load
    only_old = (e_new > 1e-6) & (e_old == 0)
    assert only_old.any()
    np.testing.assert_allclose(te[only_old], force / k_old[only_old], rtol=1e-12)
    residual = k_new * np.clip(te - e_new, 0, None) + k_old * np.clip(te - e_old, 0, None) - force
    np.testing.assert_allclose(residual, 0, atol=1e-9 * force)


def test_optimum_reduces_te_fluctuation_by_the_papers_20_percent(pair, optimum):
    before, _ = transmission_error(pair, DESIGN_LOAD)
    after, _ = transmission_error(pair, DESIGN_LOAD, relief=optimum.relief)
    assert te_fluctuation(after) <= 0.8 * te_fluctuation(before)
    # the single/double-contact steps are gone: the largest jump is a small part of the fluctuation
    assert te_step_ratio(after) < 0.15 < 0.8 < te_step_ratio(before)
    # both shapes searched, each better than no relief, the best reported
    assert set(optimum.table["kind"]) == {"linear", "parabolic"}
    assert np.all(optimum.table["objective"] < 0.8)
    assert optimum.objective == optimum.table["objective"].min()
    parabolic = optimum.results["parabolic"].fun
    assert parabolic <= 0.8  # the paper's shape alone meets the paper's -20 %


def test_dynamic_te_oscillates_about_the_static_mean(pair, optimum):
    te_s, _ = transmission_error(pair, DESIGN_LOAD)
    te_d, angle = transmission_error(pair, DESIGN_LOAD, kind="dynamic", speed=20.0, n_points=64, n_meshes=4)
    assert te_d.shape == angle.shape == (256,)
    assert te_d.mean() == pytest.approx(te_s.mean(), rel=0.05)
    relieved, _ = transmission_error(pair, DESIGN_LOAD, relief=optimum.relief, kind="dynamic", speed=20.0,
                                     n_points=64, n_meshes=4)
    assert te_fluctuation(relieved) < te_fluctuation(te_d)


def test_bad_input_is_named(pair):
    with pytest.raises(ParameterError, match="objective"):
        optimise_relief(pair, [DESIGN_LOAD], objective="noise")
    with pytest.raises(ParameterError, match="load"):
        transmission_error(pair, -1.0)
    with pytest.raises(ParameterError, match="PairRelief.pinion"):
        transmission_error(pair, 1.0, relief=PairRelief(pinion=TipRelief(1e-6, 1e-3, "linear", "gear")))


def test_relief_lowers_the_vibration_acceleration(pair, optimum):
    """Seed Table 7: the modified pair vibrates less (1-DOF RMS acceleration, the 'acceleration_rms' criterion)."""
    from gearpipe.design._relief import _criterion

    crit = _criterion("acceleration_rms", pair, np.array([DESIGN_LOAD]), speed=40.0, n_points=64)
    assert crit(optimum.relief)[0] < 0.5 * crit(None)[0]
