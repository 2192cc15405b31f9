"""Gap measures: two-sample tests, per-feature distances, band gaps, bootstrap."""
import doctest
import importlib

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap import (
    band_log_power_gap,
    bootstrap_ci,
    domain_classifier_auc,
    feature_wasserstein,
    mesh_bands,
    mmd_test,
)
from gearpipe.order import order_spectrum


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(5)


@pytest.fixture(scope="module")
def same(rng):
    return rng.normal(size=(80, 5)), rng.normal(size=(80, 5))


@pytest.fixture(scope="module")
def shifted(rng):
    Xs = rng.normal(size=(80, 5))
    Xr = rng.normal(size=(80, 5))
    Xr[:, 2] += 3.0
    return Xs, Xr


def test_mmd_detects_shift(shifted):
    res = mmd_test(*shifted, n_permutations=200, random_state=0)
    assert res.pvalue < 0.05 and res.statistic > 0 and res.bandwidth > 0
    assert res.pvalue == pytest.approx(1 / 201)


def test_mmd_same_distribution(same):
    res = mmd_test(*same, n_permutations=200, random_state=0)
    assert res.pvalue > 0.05
    assert res == mmd_test(*same, n_permutations=200, random_state=0)  # deterministic


def test_mmd_small_shift_needs_power(rng):
    Xs, Xr = rng.normal(size=(200, 2)), rng.normal(size=(200, 2)) + [0.5, 0.0]
    assert mmd_test(Xs, Xr, random_state=1).pvalue < 0.05


def test_mmd_bad_input_and_low_power(rng):
    with pytest.raises(ParameterError, match="same number of features"):
        mmd_test(rng.normal(size=(10, 3)), rng.normal(size=(10, 4)))
    with pytest.raises(ParameterError, match="non-finite"):
        mmd_test(np.full((10, 2), np.nan), rng.normal(size=(10, 2)))
    with pytest.raises(ParameterError, match="at least 2 rows"):
        mmd_test(rng.normal(size=(1, 2)), rng.normal(size=(10, 2)))
    with pytest.warns(UserWarning, match="low statistical power"):
        mmd_test(rng.normal(size=(5, 2)), rng.normal(size=(5, 2)), n_permutations=20)


def test_domain_auc_identical_and_shifted(same, shifted):
    res_same = domain_classifier_auc(*same, random_state=0)
    assert abs(res_same.auc - 0.5) < 0.15
    assert len(res_same.fold_aucs) == 5
    res_shift = domain_classifier_auc(*shifted, random_state=0)
    assert res_shift.auc > 0.9
    gbm = domain_classifier_auc(*shifted, random_state=0, classifier="gbm")
    assert gbm.auc > 0.9


def test_domain_auc_groups_keep_recordings_whole(shifted):
    Xs, Xr = shifted
    groups = np.r_[np.repeat(np.arange(8), 10), 100 + np.repeat(np.arange(8), 10)]
    res = domain_classifier_auc(Xs, Xr, cv=4, groups=groups, random_state=0)
    assert res.auc > 0.9
    with pytest.raises(ParameterError, match="one entry per row"):
        domain_classifier_auc(Xs, Xr, groups=groups[:-1])
    with pytest.raises(ParameterError, match="at least 10 recordings per domain"):
        domain_classifier_auc(Xs, Xr, cv=10, groups=groups)
    with pytest.raises(ParameterError, match="'classifier' parameter"):
        domain_classifier_auc(Xs, Xr, classifier="svm")


def test_domain_auc_leaky_windows_are_caught_by_groups(rng):
    """Windows of one recording share an offset: random folds see it, folds by recording do not."""
    offsets = rng.normal(scale=2.0, size=(16, 3))
    X = np.repeat(offsets, 10, axis=0) + 0.1 * rng.normal(size=(160, 3))
    Xs, Xr = X[:80], X[80:]
    groups = np.repeat(np.arange(16), 10)
    leaky = domain_classifier_auc(Xs, Xr, classifier="gbm", random_state=0).auc
    honest = domain_classifier_auc(Xs, Xr, classifier="gbm", groups=groups, cv=4, random_state=0).auc
    assert leaky > 0.9 and honest < leaky - 0.2


def test_wasserstein_ranks_shifted_feature_first(shifted):
    names = [f"f{j}" for j in range(5)]
    table = feature_wasserstein(*shifted, names)
    assert list(table.columns) == ["feature", "wasserstein", "mean_shift"]
    assert table["feature"].iloc[0] == "f2"
    assert table["wasserstein"].is_monotonic_decreasing
    assert table["mean_shift"].iloc[0] > 0.3
    assert (table["wasserstein"].between(0, 1)).all()


def test_wasserstein_constant_feature_and_names(rng):
    Xs = np.c_[np.ones(20), rng.normal(size=20)]
    Xr = np.c_[np.ones(20), rng.normal(size=20)]
    table = feature_wasserstein(Xs, Xr)
    assert table.set_index("feature").loc["feature_0", "wasserstein"] == 0
    with pytest.raises(ParameterError, match="3 names for 2 features"):
        feature_wasserstein(Xs, Xr, ["a", "b", "c"])


def test_mesh_bands_layout():
    bands = mesh_bands(20, n_harmonics=2, sideband_orders=(1, 2), width=0.5)
    assert bands["mesh1"] == (19.5, 20.5) and bands["mesh2"] == (39.5, 40.5)
    assert bands["mesh1-sb1"] == (18.5, 19.5) and bands["mesh2+sb2"] == (41.5, 42.5)
    floor = bands["floor"]
    assert floor[0] == (0.5, 17.5) and floor[-1] == (42.5, 50.0)
    named = [iv for k, iv in bands.items() if k != "floor"]
    for lo, hi in floor:  # the floor overlaps no named band
        assert all(hi <= a or lo >= b for a, b in named)
    with pytest.raises(ParameterError, match="at least 2 \\* width"):
        mesh_bands(20, sideband_orders=(0.5,), width=0.5)
    with pytest.raises(ParameterError, match="'z1' must lie in"):
        mesh_bands(0)


def test_band_gap_recovers_known_db():
    spr, revs = 64, 32
    theta = np.arange(spr * revs) / spr
    rng = np.random.default_rng(0)
    xs = np.cos(2 * np.pi * 20 * theta) + 0.2 * np.cos(2 * np.pi * 21 * theta) + 0.01 * rng.normal(size=(6, theta.size))
    xr = 2.0 * np.cos(2 * np.pi * 20 * theta) + 0.2 * np.cos(2 * np.pi * 21 * theta) + 0.01 * rng.normal(size=(6, theta.size))
    amp_s, orders = order_spectrum(xs, spr)
    amp_r, _ = order_spectrum(xr, spr)
    bands = mesh_bands(20, n_harmonics=1, sideband_orders=(1,), width=0.5)
    table = band_log_power_gap(amp_s, amp_r, orders, bands).set_index("band")
    assert list(table.index) == ["mesh1", "mesh1-sb1", "mesh1+sb1", "floor"]
    assert table.loc["mesh1", "gap_db"] == pytest.approx(20 * np.log10(2.0), abs=0.1)
    assert abs(table.loc["mesh1+sb1", "gap_db"]) < 0.3
    assert table.loc["mesh1", "abs_gap_db"] == pytest.approx(abs(table.loc["mesh1", "gap_db"]))


def test_band_gap_power_input_and_errors():
    orders = np.arange(0, 50, 0.25)
    ps = np.ones(orders.size)
    pr = ps.copy()
    pr[(orders >= 10) & (orders < 11)] = 10.0
    table = band_log_power_gap(ps, pr, orders, {"b": (10, 11), "rest": [(0, 10), (11, 50)]}, kind="power")
    np.testing.assert_allclose(table["gap_db"], [10.0, 0.0])
    with pytest.raises(ParameterError, match="holds no bin"):
        band_log_power_gap(ps, pr, orders, {"b": (60, 70)}, kind="power")
    with pytest.raises(ParameterError, match="low < high"):
        band_log_power_gap(ps, pr, orders, {"b": (5, 1)}, kind="power")
    with pytest.raises(ParameterError, match="to match 'orders'"):
        band_log_power_gap(ps[:-1], pr, orders, {"b": (10, 11)})
    with pytest.raises(ParameterError, match="non-negative"):
        band_log_power_gap(-ps, pr, orders, {"b": (10, 11)}, kind="power")


def test_bootstrap_covers_true_mean():
    rng = np.random.default_rng(1)
    x = rng.normal(3.0, 1.0, size=200)
    est, low, high = bootstrap_ci(np.mean, x, n_boot=300, random_state=0)
    assert est == pytest.approx(x.mean())
    assert low < 3.0 < high and high - low == pytest.approx(2 * 1.96 / np.sqrt(200), rel=0.25)
    assert bootstrap_ci(np.mean, x, n_boot=300, random_state=0) == (est, low, high)


def test_bootstrap_two_samples_groups_and_paired():
    rng = np.random.default_rng(2)
    a, b = rng.normal(0, 1, 100), rng.normal(1, 1, 120)
    est, low, high = bootstrap_ci(lambda u, v: v.mean() - u.mean(), a, b, n_boot=200, random_state=0)
    assert low < 1.0 < high
    # groups: rows of one recording share an offset, so group resampling gives a wider interval
    g = np.repeat(np.arange(10), 10)
    c = rng.normal(0, 1, 10)[g] + 0.1 * rng.normal(size=100)
    _, lo_rows, hi_rows = bootstrap_ci(np.mean, c, random_state=0)
    _, lo_grp, hi_grp = bootstrap_ci(np.mean, c, groups=[g], random_state=0)
    assert hi_grp - lo_grp > 2 * (hi_rows - lo_rows)
    X, y = rng.normal(size=50), np.arange(50.0)
    est, *_ = bootstrap_ci(lambda u, v: float(np.corrcoef(u, v)[0, 1]), X + y, y, paired=True, random_state=0)
    assert est > 0.99
    with pytest.raises(ParameterError, match="one length"):
        bootstrap_ci(np.mean, a, b, paired=True)
    with pytest.raises(ParameterError, match="'alpha' must lie in"):
        bootstrap_ci(np.mean, a, alpha=1.5)
    with pytest.raises(ParameterError, match="one entry per array"):
        bootstrap_ci(np.mean, a, groups=[None, None])


def test_bootstrap_of_a_gap_measure(shifted):
    Xs, Xr = shifted
    est, low, high = bootstrap_ci(
        lambda u, v: feature_wasserstein(u, v).set_index("feature").loc["feature_2", "wasserstein"],
        Xs, Xr, n_boot=50, random_state=0,
    )
    assert low <= est <= high and low > 0.2


def test_docstring_examples():
    mod = importlib.import_module("gearpipe.gap._measures")
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0


@pytest.mark.parametrize("measure", ["mmd", "auc"])
def test_bootstrap_interval_holds_its_estimate_on_a_null_case(measure):
    # copies of one resampled row must not sit in both folds of the AUC (nor count as neighbours in the MMD):
    # otherwise the replicates see a gap that the data do not have, and the interval lies above the estimate
    from gearpipe.gap._diagnose import _measure_with_ci

    gen = np.random.default_rng(11)
    for seed in range(2):
        Xs, Xr = gen.normal(size=(36, 8)), gen.normal(size=(36, 8))
        est, low, high = _measure_with_ci(Xs, Xr, measure, 30, 0.05, np.random.default_rng(seed))
        assert low <= est <= high, (est, low, high)


def _domains(offset_real, n_faulty_real=80, seed=0):
    """Simulated healthy/faulty rows (faulty +3 in every feature) and a recording with the same change, moved by
    ``offset_real`` in every feature, healthy and faulty alike; 20 healthy recorded rows first, then 20 more, then
    the faulty ones (80 %: the mean of all recorded rows lies near the faulty state)."""
    gen = np.random.default_rng(seed)
    ys = np.repeat([0, 1], 40)
    Xs = gen.normal(size=(80, 4)) + 3.0 * ys[:, None]
    yr = np.repeat([0, 1], [40, n_faulty_real])
    Xr = gen.normal(size=(len(yr), 4)) + 3.0 * yr[:, None] + offset_real
    return Xs, ys, Xr, yr


def test_classifier_gap_healthy_reference_removes_a_shared_domain_offset():
    from gearpipe.gap import classifier_gap

    Xs, ys, Xr, yr = _domains(10.0)
    ref = np.arange(len(yr)) < 20
    plain = classifier_gap(Xs, ys, Xr, yr, n_boot=20, random_state=0)
    referenced = classifier_gap(Xs, ys, Xr, yr, healthy_reference=ref, n_boot=20, random_state=0)
    assert plain["accuracy"] == pytest.approx(0.5)  # every recorded row called faulty
    assert referenced["accuracy"] > 0.95 and referenced["accuracy_low"] > 0.9
    # the reference is the healthy state: centring the recording on all its rows (mostly faulty) does not do it
    centred = classifier_gap(Xs - Xs[ys == 0].mean(0), ys, Xr - Xr.mean(0), yr, n_boot=20, random_state=0)
    assert centred["accuracy"] < 0.7
    # without an offset the referencing changes nothing that matters
    Xs0, ys0, Xr0, yr0 = _domains(0.0)
    assert classifier_gap(Xs0, ys0, Xr0, yr0, healthy_reference=ref, n_boot=20, random_state=0)["accuracy"] > 0.95


def test_classifier_gap_sim_reference_is_the_simulation_at_the_reference_condition():
    # the simulation at condition A (offset 0) gives the reference, the classifier is trained at condition B
    # (offset 5); the recording's reference is its healthy rows at A (offset 10), its scored rows are at B (15)
    from gearpipe.gap import classifier_gap

    gen = np.random.default_rng(1)
    ys = np.repeat([0, 0, 1], 30)
    cond_b = np.repeat([False, True, True], 30)
    Xs = gen.normal(size=(90, 3)) + 3.0 * ys[:, None] + 5.0 * cond_b[:, None]
    yr = np.repeat([0, 0, 1], [30, 30, 30])
    ref = np.repeat([True, False, False], 30)
    Xr = gen.normal(size=(90, 3)) + 3.0 * yr[:, None] + 10.0 + 5.0 * (~ref)[:, None]
    good = classifier_gap(Xs, ys, Xr, yr, healthy_reference=ref, sim_reference=~cond_b, n_boot=20, random_state=0)
    assert good["accuracy"] > 0.95
    # the simulation trained at both conditions and referenced to all its healthy rows misses the condition
    pooled = classifier_gap(Xs, ys, Xr, yr, healthy_reference=ref, n_boot=20, random_state=0)
    assert pooled["accuracy"] < 0.7


def test_classifier_gap_healthy_reference_is_checked():
    from gearpipe.gap import classifier_gap

    Xs, ys, Xr, yr = _domains(10.0)
    with pytest.raises(ParameterError, match="outside the healthy class"):
        classifier_gap(Xs, ys, Xr, yr, healthy_reference=yr == 1)
    with pytest.raises(ParameterError, match="boolean mask"):
        classifier_gap(Xs, ys, Xr, yr, healthy_reference=np.ones(3, bool))
    with pytest.raises(ParameterError, match="selects no recorded row"):
        classifier_gap(Xs, ys, Xr, yr, healthy_reference=np.zeros(len(yr), bool))
    with pytest.raises(ParameterError, match="needs 'healthy_reference'"):
        classifier_gap(Xs, ys, Xr, yr, sim_reference=ys == 0)
    with pytest.raises(ParameterError, match="healthy class 0"):
        classifier_gap(Xs, ys, Xr, yr, healthy_reference=np.arange(len(yr)) < 20, sim_reference=ys == 1)
    with pytest.raises(ParameterError, match="two classes"):  # every healthy recorded row set aside
        classifier_gap(Xs, ys, Xr, yr, healthy_reference=yr == 0)
