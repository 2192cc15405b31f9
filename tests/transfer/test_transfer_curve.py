"""transfer_curve, summarise_curve and plot_transfer_curve on the paper's demonstration signals."""
import itertools

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from gearpipe._validation import ParameterError  # noqa: E402
from gearpipe.features import extract_features  # noqa: E402
from gearpipe.simulate import demo_signals  # noqa: E402
from gearpipe.transfer import (  # noqa: E402
    CURVE_COLUMNS,
    combine_tables,
    plot_transfer_curve,
    summarise_curve,
    transfer_curve,
)

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

KS = (0, 1, 5)
METHODS = ("source_only", "target_only", "elm_update", "coral")


@pytest.fixture(scope="module")
def table():
    # 4 conditions (20..80 Hz) x 2 severities x 15 recordings, wavelet-packet features (fast)
    return extract_features(demo_signals(n_sets=15, random_state=0), method="wpt", progress=False)


@pytest.fixture(scope="module")
def curve(table):
    return transfer_curve(table, ks=KS, methods=METHODS, classifier="elm", seeds=(0, 1),
                          pipeline_params={"projection": False})


def test_one_row_per_method_k_seed_target(curve):
    assert list(curve.columns) == list(CURVE_COLUMNS)
    targets = ["f20hz", "f40hz", "f60hz", "f80hz"]
    expected = set(itertools.product(METHODS, KS, (0, 1), targets))
    got = list(curve[["method", "k", "seed", "target_condition"]].itertuples(index=False, name=None))
    assert len(got) == len(expected) == len(curve)
    assert set(got) == expected


def test_curve_bookkeeping(curve):
    # the test set is fixed per (seed, target): the same for every k and method
    assert curve.groupby(["seed", "target_condition"])["n_test"].nunique().eq(1).all()
    assert (curve["n_test"] == 2 * (15 - 5)).all()  # pool of max(ks)=5 recordings per class (1 window each)
    assert (curve["n_source"] == 3 * 2 * 15).all()
    sup = curve[curve.method.isin(["target_only", "elm_update"])]
    assert (sup["n_adapt"] == 2 * sup["k"]).all()
    assert (curve.loc[curve.method.isin(["source_only", "coral"]), "n_adapt"] == 0).all()
    assert (curve.loc[curve.method == "coral", "n_unlabelled"] == 10).all()
    assert curve.loc[(curve.method == "target_only") & (curve.k == 0), "accuracy"].isna().all()
    ok = curve.dropna(subset=["accuracy"])
    assert ok["accuracy"].between(0, 1).all() and ok["macro_f1"].between(0, 1).all()
    # k = 0: the ELM update is the source model
    a = curve[(curve.method == "elm_update") & (curve.k == 0)].set_index(["seed", "target_condition"]).accuracy
    b = curve[(curve.method == "source_only") & (curve.k == 0)].set_index(["seed", "target_condition"]).accuracy
    pd.testing.assert_series_equal(a, b)


def test_reproducible(table, curve):
    again = transfer_curve(table, ks=KS, methods=METHODS, classifier="elm", seeds=(0, 1),
                           pipeline_params={"projection": False})
    pd.testing.assert_frame_equal(again, curve)


def test_summarise_mean_and_std(curve):
    s = summarise_curve(curve)
    assert len(s) == len(METHODS) * len(KS)
    assert list(s["method"].unique()) == list(METHODS)
    row = s[(s.method == "elm_update") & (s.k == 5)].iloc[0]
    runs = curve[(curve.method == "elm_update") & (curve.k == 5)]["accuracy"]
    assert row["accuracy_mean"] == pytest.approx(runs.mean())
    assert row["accuracy_std"] == pytest.approx(runs.std(ddof=1))
    assert row["n_runs"] == 8 and row["n_seeds"] == 2 and row["n_targets"] == 4
    per_t = curve[(curve.method == "elm_update") & (curve.k == 5)].groupby("target_condition")["accuracy"]
    assert row["accuracy_std_targets"] == pytest.approx(per_t.mean().std(ddof=1))
    assert row["accuracy_std_seeds"] == pytest.approx(per_t.std(ddof=1).mean())
    nan_row = s[(s.method == "target_only") & (s.k == 0)].iloc[0]
    assert np.isnan(nan_row["accuracy_mean"]) and nan_row["n_runs"] == 0
    by_t = summarise_curve(curve, by=("method", "k", "target_condition"))
    assert len(by_t) == len(METHODS) * len(KS) * 4 and "accuracy_std_targets" not in by_t


def test_hand_made_curve_summary():
    curve = pd.DataFrame({"method": ["a"] * 4, "k": [1] * 4, "seed": [0, 1, 0, 1],
                          "target_condition": ["x", "x", "y", "y"], "accuracy": [0.5, 0.7, 0.9, 0.9],
                          "macro_f1": [0.4, 0.6, 0.8, 1.0]})
    row = summarise_curve(curve).iloc[0]
    assert row["accuracy_mean"] == pytest.approx(0.75)
    assert row["accuracy_std"] == pytest.approx(np.std([0.5, 0.7, 0.9, 0.9], ddof=1))
    assert row["accuracy_std_targets"] == pytest.approx(np.std([0.6, 0.9], ddof=1))
    assert row["accuracy_std_seeds"] == pytest.approx(np.mean([np.std([0.5, 0.7], ddof=1), 0.0]))


def test_plot_one_line_per_method(curve):
    fig = plot_transfer_curve(summarise_curve(curve), chance=0.5)
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert len(ax.containers) == len(METHODS)
    assert {t.get_text() for t in ax.get_legend().get_texts()} == set(METHODS) | {"chance"}
    assert ax.get_xlabel().startswith("labelled target samples")
    fig2, ax2 = plt.subplots()
    assert plot_transfer_curve(curve, ax=ax2) is fig2  # a raw curve is summarised first
    plt.close("all")


def test_explicit_source_and_target_filters(table):
    t = table.copy()
    t["domain"] = np.where(t["condition"].isin(["f20hz", "f40hz"]), "sim", "real")
    curve = transfer_curve(t, source={"domain": "sim"}, target={"domain": "real"}, ks=(0, 2),
                           methods=("source_only", "elm_update"), seeds=(0,), pipeline_params={"projection": False})
    # target conditions not in the source: each in turn
    assert sorted(curve.target_condition.unique()) == ["f60hz", "f80hz"]
    assert (curve["n_source"] == 60).all()
    one = transfer_curve(t, source={"domain": "sim"}, target=lambda df: df["condition"] == "f60hz", ks=(1,),
                         methods=("source_only",), seeds=(0,), pipeline_params={"projection": False},
                         target_conditions=["f60hz"])
    assert one.target_condition.tolist() == ["f60hz"]


def test_same_conditions_in_both_domains_give_one_target(table):
    sim = table[table.condition.isin(["f20hz", "f40hz"])]
    real = table[table.condition.isin(["f20hz", "f40hz"])].copy()
    both = combine_tables({"sim": sim, "real": real}, prefix_ids=True)
    curve = transfer_curve(both, source={"domain": "sim"}, target={"domain": "real"}, ks=(0,),
                           methods=("source_only",), seeds=(0,))
    assert curve.target_condition.tolist() == ["all"]


def test_errors(table):
    with pytest.raises(ParameterError, match="needs classifier='mlp'"):
        transfer_curve(table, methods=("fine_tune_all",), classifier="elm")
    with pytest.raises(ParameterError, match="Did you mean 'coral'"):
        transfer_curve(table, methods=("corall",))
    with pytest.raises(ParameterError, match="'ks' lists a value twice"):
        transfer_curve(table, ks=(1, 1))
    with pytest.raises(ParameterError, match="The target filter: .*'f90hz' does not occur"):
        transfer_curve(table, target={"condition": "f90hz"})
    with pytest.raises(ParameterError, match=r"no k of \[20\] fits: .* at most 14 labelled"):
        transfer_curve(table, ks=(20,), methods=("source_only",), seeds=(0,), pipeline_params={"projection": False})
    spans = table.copy()  # one recording with windows at 20 and at 40 Hz
    spans.loc[spans.index[spans.condition == "f40hz"][0], "recording_id"] = spans.loc[0, "recording_id"]
    with pytest.raises(ParameterError, match=r"1 recording\(s\) lie in both the source and the target set"):
        transfer_curve(spans, ks=(0,), methods=("source_only",), seeds=(0,), target_conditions=["f40hz"])


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_mlp_fine_tune_curve_runs(table):
    curve = transfer_curve(table, ks=(0, 5), methods=("source_only", "fine_tune_head"), classifier="mlp",
                           seeds=(0,), target_conditions=["f80hz"],
                           pipeline_params={"projection": False,
                                            "classifier_params": {"max_epochs": 30, "patience": 5}},
                           method_options={"fine_tune_head": {"epochs": 10, "lr": 1e-2}})
    assert len(curve) == 4 and curve["accuracy"].notna().all()


def test_ks_beyond_the_target_pool_are_dropped_with_one_warning(table):
    # 15 one-window recordings per class and condition: at most 14 can be spared with one left for test
    with pytest.warns(UserWarning, match=r"k = \[15, 20\] dropped: .* at most 14 .*running k = \[0, 1\]") as rec:
        curve = transfer_curve(table, ks=(0, 1, 15, 20), methods=("source_only", "elm_update"), seeds=(0,),
                               target_conditions=["f40hz"], pipeline_params={"projection": False})
    assert sum("dropped" in str(w.message) for w in rec) == 1
    assert sorted(curve["k"].unique()) == [0, 1] and curve.attrs["dropped_ks"] == [15, 20]
