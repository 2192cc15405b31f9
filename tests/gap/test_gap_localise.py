"""Localising a gap: by feature, condition and class; the parts a set of effects leaves unexplained."""
import warnings

import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap._localise import localise_gap, residual_parts
from gearpipe.gap._measures import band_log_power_gap, domain_classifier_auc, mesh_bands

COLS = ["a", "b", "c", "d", "e"]


def table(rng, n, shift=None):
    X = pd.DataFrame(rng.normal(size=(n, len(COLS))), columns=COLS)
    for col, d in (shift or {}).items():
        X[col] += d
    return X


@pytest.fixture(scope="module")
def one_feature():
    """Simulation with a shift of 2 recorded standard deviations in column 'b' only."""
    rng = np.random.default_rng(0)
    sim, real = table(rng, 200, {"b": 2.0}), table(rng, 200)
    return sim, real, localise_gap(sim, real, n_boot=100, random_state=0)


def grouped(rng, key, values, gap_in, n=80, shift=1.5):
    """Tables whose rows fall in groups ``values`` of column ``key``; the sim is shifted in group ``gap_in``."""
    sims, reals, ms, mr = [], [], [], []
    for v in values:
        sims.append(table(rng, n, {c: shift for c in COLS} if v == gap_in else None))
        reals.append(table(rng, n))
        ms += [v] * n
        mr += [v] * n
    return (pd.concat(sims, ignore_index=True), pd.concat(reals, ignore_index=True),
            pd.DataFrame({key: ms}), pd.DataFrame({key: mr}))


# ----------------------------------------------------------------------------- per feature
def test_gap_in_one_feature_is_ranked_first_by_distance_and_importance(one_feature):
    _, _, out = one_feature
    f = out["features"]
    assert list(f.columns) == ["rank", "feature", "wasserstein", "wasserstein_low", "wasserstein_high",
                               "mean_shift", "std_ratio", "importance", "share"]
    assert f["rank"].tolist() == [1, 2, 3, 4, 5]
    assert f["wasserstein"].is_monotonic_decreasing
    top = f.iloc[0]
    assert top["feature"] == "b"
    assert top["wasserstein"] == pytest.approx(2.0, abs=0.3)  # units of the recorded std
    assert top["mean_shift"] == pytest.approx(-2.0, abs=0.3)  # real - sim: the sim sits higher
    assert top["std_ratio"] == pytest.approx(1.0, abs=0.2)
    others = f.iloc[1:]
    # interval excludes 0 and lies above every other feature's interval
    assert 0 < top["wasserstein_low"] <= top["wasserstein"] <= top["wasserstein_high"]
    assert top["wasserstein_low"] > others["wasserstein_high"].max()
    assert (others["share"] < 0.1).all() and top["share"] > 0.7
    assert f["share"].sum() == pytest.approx(1.0)
    # permutation importance: only 'b' carries the domain classifier
    assert f.sort_values("importance", ascending=False)["feature"].iloc[0] == "b"
    assert top["importance"] > 0.3
    assert (others["importance"].abs() < 0.03).all()


def test_overall_auc_is_the_domain_classifier_auc_importance_is_a_drop_of(one_feature):
    sim, real, out = one_feature
    ref = domain_classifier_auc(sim.to_numpy(), real.to_numpy(), cv=5, random_state=0).auc
    assert out["overall"]["auc"] == pytest.approx(ref, abs=1e-9)
    assert out["overall"]["auc"] > 0.85
    assert (out["overall"]["n_sim"], out["overall"]["n_real"]) == (200, 200)
    # the importance of 'b' cannot exceed the AUC above chance it is a drop of
    top = out["features"].iloc[0]
    assert top["importance"] <= out["overall"]["auc"] - 0.5 + 0.05


def test_numpy_input_is_named_and_real_columns_are_aligned_by_name():
    rng = np.random.default_rng(1)
    sim, real = table(rng, 60, {"d": 3.0}), table(rng, 60)
    out = localise_gap(sim.to_numpy(), real.to_numpy(), n_boot=0)
    assert out["features"]["feature"].iloc[0] == "f3"
    assert out["features"]["wasserstein_low"].isna().all()  # n_boot=0 skips the intervals
    shuffled = localise_gap(sim, real[["e", "d", "c", "b", "a"]], n_boot=0)
    assert shuffled["features"]["feature"].iloc[0] == "d"
    assert shuffled["features"]["wasserstein"].iloc[0] == pytest.approx(out["features"]["wasserstein"].iloc[0])


def test_identical_distributions_give_auc_near_half_and_no_importance():
    rng = np.random.default_rng(2)
    sim, real, ms, mr = grouped(rng, "condition", ["c1", "c2"], gap_in=None, n=100)
    out = localise_gap(sim, real, sim_meta=ms, real_meta=mr, n_boot=0)
    assert abs(out["overall"]["auc"] - 0.5) < 0.08
    assert (out["features"]["importance"].abs() < 0.03).all()
    assert (out["features"]["wasserstein"] < 0.35).all()  # sampling noise only
    assert ((out["conditions"]["auc"] - 0.5).abs() < 0.12).all()
    assert (out["conditions"]["mmd"].abs() < 0.02).all()


# ----------------------------------------------------------------------------- per group
@pytest.mark.parametrize("key, entry, column, values, gap_in", [
    ("condition", "conditions", "condition", ["c1", "c2", "c3"], "c2"),
    ("severity", "classes", "class", [0.0, 0.5, 1.0], 1.0),
])
def test_gap_in_one_group_ranks_that_group_first(key, entry, column, values, gap_in):
    rng = np.random.default_rng(3)
    sim, real, ms, mr = grouped(rng, key, values, gap_in)
    out = localise_gap(sim, real, sim_meta=ms, real_meta=mr, n_boot=0)
    g = out[entry]
    assert list(g.columns) == ["rank", column, "n_sim", "n_real", "mmd", "auc", "low_power"]
    assert g["rank"].tolist() == [1, 2, 3]
    assert g[column].iloc[0] == gap_in
    assert g["mmd"].iloc[0] > 0.2
    assert (g["mmd"].iloc[1:].abs() < 0.1 * g["mmd"].iloc[0]).all()  # the others are near 0
    assert g["auc"].iloc[0] > 0.9
    assert ((g["auc"].iloc[1:] - 0.5).abs() < 0.15).all()
    assert (g["n_sim"] == 80).all() and (g["n_real"] == 80).all() and not g["low_power"].any()
    # the metadata holds only one of the two columns: the other table is empty, with its columns
    other, other_col = ("classes", "class") if entry == "conditions" else ("conditions", "condition")
    assert out[other].empty
    assert list(out[other].columns) == ["rank", other_col, "n_sim", "n_real", "mmd", "auc", "low_power"]


def test_no_metadata_gives_empty_group_tables_and_empty_unmatched(one_feature):
    _, _, out = one_feature
    assert out["conditions"].empty and out["classes"].empty
    assert out["unmatched"] == {"conditions_sim_only": [], "conditions_real_only": [], "classes_sim_only": [],
                                "classes_real_only": []}


def test_values_on_one_side_only_are_listed_as_unmatched():
    rng = np.random.default_rng(4)
    sim, real = table(rng, 60), table(rng, 60)
    ms = pd.DataFrame({"condition": ["a", "b", "x"] * 20, "severity": [0, 1, 2] * 20})
    mr = pd.DataFrame({"condition": ["a", "b", "y"] * 20, "severity": [0, 1, 3] * 20})
    out = localise_gap(sim, real, sim_meta=ms, real_meta=mr, n_boot=0)
    assert out["unmatched"] == {"conditions_sim_only": ["x"], "conditions_real_only": ["y"],
                                "classes_sim_only": [2], "classes_real_only": [3]}
    assert sorted(out["conditions"]["condition"]) == ["a", "b"]
    assert sorted(out["classes"]["class"]) == [0, 1]


def test_low_power_groups_warn_once_with_the_counts():
    rng = np.random.default_rng(5)
    sim, real = table(rng, 34), table(rng, 39)
    ms = pd.DataFrame({"condition": ["big"] * 30 + ["small"] * 3 + ["tiny"]})
    mr = pd.DataFrame({"condition": ["big"] * 30 + ["small"] * 4 + ["tiny"] * 5})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = localise_gap(sim, real, sim_meta=ms, real_meta=mr, n_boot=0, min_per_group=5)
    msgs = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    assert len(msgs) == 1
    assert "min_per_group=5" in msgs[0]
    assert "'small': 3 simulated / 4 recorded" in msgs[0] and "'tiny': 1 simulated / 5 recorded" in msgs[0]
    g = out["conditions"].set_index("condition")
    assert g["low_power"].to_dict() == {"big": False, "small": True, "tiny": True}
    assert np.isfinite(g.loc["small", ["mmd", "auc"]].astype(float)).all()  # computed where possible
    assert g.loc["tiny", ["mmd", "auc"]].isna().all()  # 1 row: no test
    assert out["conditions"]["condition"].iloc[-1] == "tiny"  # NaN ranks last
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        localise_gap(sim, real, sim_meta=ms, real_meta=mr, n_boot=0, min_per_group=1)


# ----------------------------------------------------------------------------- errors
def test_mismatched_columns_raise_naming_them():
    rng = np.random.default_rng(6)
    sim, real = table(rng, 20), table(rng, 20).rename(columns={"e": "z"})
    with pytest.raises(ParameterError, match=r"only in 'sim_features': \['e'\].*only in 'real_features': \['z'\]"):
        localise_gap(sim, real)
    with pytest.raises(ParameterError, match="same feature columns"):
        localise_gap(sim, real.drop(columns="z"))


def test_meta_of_the_wrong_length_raises_naming_it():
    rng = np.random.default_rng(7)
    sim, real = table(rng, 40), table(rng, 30)
    with pytest.raises(ParameterError, match=r"'sim_meta' has 39 rows but 'sim_features' has 40"):
        localise_gap(sim, real, sim_meta=pd.DataFrame({"condition": ["a"] * 39}))
    with pytest.raises(ParameterError, match=r"'real_meta' has 31 rows but 'real_features' has 30"):
        localise_gap(sim, real, real_meta=pd.DataFrame({"condition": ["a"] * 31}))


def test_non_numeric_or_metadata_columns_in_the_feature_table_raise():
    rng = np.random.default_rng(8)
    sim, real = table(rng, 20), table(rng, 20)
    with pytest.raises(ParameterError, match=r"non-numeric column\(s\) \['condition'\]"):
        localise_gap(sim.assign(condition="a"), real.assign(condition="a"))
    with pytest.raises(ParameterError, match=r"metadata column\(s\) \['severity'\]"):
        localise_gap(sim.assign(severity=0.0), real.assign(severity=1.0))


# ----------------------------------------------------------------------------- residual parts
def test_residual_parts_keeps_the_feature_gap_an_effect_did_not_remove():
    rng = np.random.default_rng(9)
    real = table(rng, 150)
    sim = table(rng, 150, {"a": 2.0, "b": 1.5})
    corrected = sim.assign(a=sim["a"] - 2.0)  # the synthetic effect explains the shift of 'a' only
    before = localise_gap(sim, real, n_boot=0)["features"]
    after = localise_gap(corrected, real, n_boot=0)["features"]
    res = residual_parts(before, after)
    assert list(res.columns) == ["feature", "before", "after", "remaining"]
    assert res["feature"].iloc[0] == "b"
    assert "a" not in set(res["feature"])
    assert res["after"].is_monotonic_decreasing
    assert (res["remaining"] > 0.5).all()
    row = res.set_index("feature").loc["b"]
    assert row["remaining"] == pytest.approx(1.0, abs=0.05)
    assert row["before"] == pytest.approx(before.set_index("feature").loc["b", "wasserstein"])


def test_residual_parts_on_band_tables_keeps_the_floor_and_drops_the_explained_mesh_band():
    orders = np.arange(0.0, 50.0, 0.05)
    bands = mesh_bands(20, n_harmonics=2, sideband_orders=(1,), width=0.5)

    def mask(spec):
        ivs = [spec] if isinstance(spec, tuple) else spec
        return np.any([(orders >= lo) & (orders < hi) for lo, hi in ivs], axis=0)

    sim = np.ones(orders.size)
    real = sim.copy()
    real[mask(bands["floor"])] = 2.0  # +6 dB floor: no effect below adds it
    real[mask(bands["mesh1"])] = 10.0  # +20 dB mesh line
    with_effect = sim.copy()
    with_effect[mask(bands["mesh1"])] = 10.0  # the effect explains the mesh line
    before = band_log_power_gap(sim, real, orders, bands)
    after = band_log_power_gap(with_effect, real, orders, bands)
    res = residual_parts(before, after)
    assert res["band"].tolist() == ["floor"]
    assert res["after"].iloc[0] == pytest.approx(20 * np.log10(2.0))
    assert res["remaining"].iloc[0] == pytest.approx(1.0)


def test_residual_parts_threshold_new_gaps_and_errors():
    before = pd.DataFrame({"feature": ["x", "y", "z", "w"], "wasserstein": [1.0, 1.0, 0.0, 0.0]})
    after = pd.DataFrame({"feature": ["w", "z", "y", "x"], "wasserstein": [0.0, 0.3, 0.6, 0.4]})
    res = residual_parts(before, after, threshold=0.5)
    # y keeps 60 %; z is a gap the effects opened (inf); x (40 %) and w (0 / 0) are dropped
    assert res["feature"].tolist() == ["y", "z"]
    assert np.isposinf(res.set_index("feature").loc["z", "remaining"])
    assert residual_parts(before, after, threshold=0.3)["feature"].tolist() == ["y", "x", "z"]
    bands = pd.DataFrame({"band": ["x"], "abs_gap_db": [1.0]})
    with pytest.raises(ParameterError, match="different kinds"):
        residual_parts(before, bands)
    with pytest.raises(ParameterError, match=r"needs the columns .*'feature', 'wasserstein'.*got \['name'"):
        residual_parts(pd.DataFrame({"name": ["x"], "gap": [1.0]}), after)
    with pytest.raises(ParameterError, match=r"only in 'before': \['w'\]"):
        residual_parts(before, after.iloc[1:])
    with pytest.raises(ParameterError, match="non-negative"):
        residual_parts(before.assign(wasserstein=[1.0, -1.0, 0.0, 0.0]), after)


def test_band_localisation_has_a_noise_floor_and_names_the_line():
    """Spectra that scatter alike give no band beyond the floor; an excess line is found and named in orders."""
    from gearpipe.gap._features import gap_bands
    from gearpipe.gap._localise import localise_bands

    rng = np.random.default_rng(3)
    orders = np.arange(0, 102.4, 0.2)
    bands = gap_bands(20.0, n_harmonics=4, top=102.4, n_floor_bands=8)
    shape = 1.0 / (1.0 + orders) + 5.0 * np.isin(np.round(orders, 1), [20.0, 40.0, 60.0, 80.0])

    def spectra(n, line=0.0):
        p = shape * rng.chisquare(2, size=(n, orders.size)) / 2  # the scatter of periodogram bins
        p[:, np.argmin(np.abs(orders - 27.4))] += line
        return p / p.sum(axis=1, keepdims=True)

    null = localise_bands(spectra(24), spectra(24), orders, bands, z1=20.0, n_boot=100, random_state=0)
    assert set(null["band"]) == set(bands)
    assert not null["beyond_floor"].any(), null.loc[null["beyond_floor"], ["band", "gap_db", "noise_db"]]
    line = localise_bands(spectra(24), spectra(24, line=3.0), orders, bands, z1=20.0, hz_per_order=30.0,
                          n_boot=100, random_state=0)
    top = line.iloc[0]
    assert top["beyond_floor"] and top["gap_db"] > 0 and top["kind"] == "floor"
    assert top["line_order"] == pytest.approx(27.4) and top["line_mesh_ratio"] == pytest.approx(1.37)
    assert top["shape"] == "line" and "order 27.40 = 1.37 x mesh order, 822 Hz" in top["note"]
    lo, hi = (float(v) for v in top["edges"].split(", ")[0].split("-"))
    assert lo <= 27.4 < hi and top["edges_hz"]
