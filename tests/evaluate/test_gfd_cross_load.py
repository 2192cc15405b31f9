"""Cross-load checks on the recorded GFD gearbox data (issues 3 and 4).

Channel ``a1``, sampling rate unknown, 1024-sample windows (hop 1024), split
by operating condition with whole recordings on each side: train on loads
0-40 % and test on 50-90 %, and the reverse. To stay fast (well under 60 s
on two busy cores) only the first 30 windows of every recording are used,
on both sides alike (600 windows, about 70 input-shaft revolutions per
recording); the baseline is scored on the very same windows.
``benchmarks/gfd_cross_load.py`` runs the full comparison on all windows.

The recordings are not part of the repository: they are found through the
environment variable ``GEARPIPE_DATA`` (the folder that holds ``gfd/``),
default ``../shared/data`` next to the repository, and the tests skip when
``gfd/`` is absent.
"""
from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np
import pytest

DATA = Path(os.environ.get("GEARPIPE_DATA", Path(__file__).resolve().parents[2].parent / "shared" / "data"))
GFD = DATA / "gfd"

pytestmark = [
    pytest.mark.skipif(
        not GFD.is_dir(),
        reason=f"GFD recordings not found at {GFD}: set GEARPIPE_DATA to the folder that holds gfd/ "
               "(the data are not part of the repository)",
    ),
    # Test loads lie outside the training range by design; the scalers report it at every transform.
    pytest.mark.filterwarnings("ignore::gearpipe.features.OutOfRangeWarning"),
]

CHANNEL = "a1"
WINDOW = 1024
WINDOWS_PER_RECORDING = 30
#: EMD costs about 15-25 ms per window here: 600 windows take 5-10 s on 2 processes.
METHOD = "emd"
TEST_LOADS = [50, 60, 70, 80, 90]
SEEDS = (0, 1, 2)
#: The best configuration of benchmarks/gfd_cross_load.py on a1 with EMD features: the full severity
#: pipeline (projection and condition columns on) closed by an ELM whose n_hidden and alpha were
#: selected on the training side only (inner load-extrapolation folds), in both directions.
BEST = {"classifier": "elm", "projection": True, "conditions": True,
        "classifier_params": {"n_hidden": 50, "alpha": 10.0}}


@pytest.fixture(scope="module")
def gfd():
    """Features and raw windows of the first 30 windows of every GFD a1 recording, and both splits."""
    from gearpipe.features import extract_features
    from gearpipe.io import check_recording_split, read_gfd, split_by_condition

    t0 = time.perf_counter()
    batch = read_gfd(GFD, fs=None, channels=(CHANNEL,), window=WINDOW, hop=WINDOW)
    keep = (batch.meta["window_index"] < WINDOWS_PER_RECORDING).to_numpy()
    batch = dataclasses.replace(batch, signals=batch.signals[keep], meta=batch.meta[keep].reset_index(drop=True))
    per_rec = batch.meta.groupby("recording_id").size()
    assert per_rec.size == 20 and (per_rec == WINDOWS_PER_RECORDING).all(), per_rec.to_dict()
    t1 = time.perf_counter()
    table = extract_features(batch, method=METHOD, n_jobs=2, progress=False)
    t2 = time.perf_counter()

    meta = batch.meta
    low_tr, low_te = split_by_condition(meta, TEST_LOADS, column="load")
    splits = {"train 0-40 -> test 50-90": (low_tr, low_te), "train 50-90 -> test 0-40": (low_te, low_tr)}
    rec = meta["recording_id"].astype(str).to_numpy()
    for tr, te in splits.values():
        check_recording_split(meta, tr, te)
        assert not set(rec[tr]) & set(rec[te])
        assert set(meta["load"].to_numpy()[tr]).isdisjoint(meta["load"].to_numpy()[te])
    print(f"\nGFD {CHANNEL}: {batch.n_signals} windows read in {t1 - t0:.1f} s, "
          f"{METHOD.upper()} features in {t2 - t1:.1f} s")
    return {"table": table, "X": np.asarray(batch.signals, dtype=np.float64),
            "y": meta["severity"].to_numpy(), "splits": splits}


def _fit_accuracy(pipe, train, test):
    from sklearn.metrics import accuracy_score

    from gearpipe.models import severity_fit_params

    pipe.fit(train, train["severity"].to_numpy(), **severity_fit_params(pipe, train))
    return accuracy_score(test["severity"].to_numpy(), pipe.predict(test))


def _baseline_accuracy(X, y, tr, te):
    """The plain baseline: 7 raw-window statistics, standardised on training data, logistic regression."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import accuracy_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from gearpipe.models import RawStatsTransformer

    clf = make_pipeline(RawStatsTransformer(), StandardScaler(), LogisticRegression(max_iter=1000))
    return accuracy_score(y[te], clf.fit(X[tr], y[tr]).predict(X[te]))


@pytest.mark.slow
def test_features_separate_broken_tooth_on_unseen_loads(gfd, record_property):
    """Issue 3: the 20 scaled features of a1 tell healthy from broken tooth on loads never trained on."""
    from gearpipe.models import make_severity_pipeline

    tr, te = gfd["splits"]["train 0-40 -> test 50-90"]
    table = gfd["table"]
    pipe = make_severity_pipeline("logreg", projection=False, conditions=False)
    acc = _fit_accuracy(pipe, table.iloc[tr], table.iloc[te])
    record_property("accuracy_0_40_to_50_90", acc)
    print(f"logistic regression on the 20 scaled {METHOD.upper()} features, train 0-40 -> test 50-90: "
          f"accuracy {acc:.4f} (chance 0.5)")
    assert acc > 0.75, f"accuracy {acc:.4f} on unseen loads 50-90 %, expected clearly above chance (> 0.75)"


@pytest.mark.slow
@pytest.mark.parametrize("direction", ["train 0-40 -> test 50-90", "train 50-90 -> test 0-40"])
def test_pipeline_beats_raw_statistics_baseline_on_unseen_loads(gfd, direction, record_property):
    """Issue 4: the severity pipeline beats the plain raw-statistics baseline on unseen loads."""
    from gearpipe.models import make_severity_pipeline

    tr, te = gfd["splits"][direction]
    table = gfd["table"]
    base = _baseline_accuracy(gfd["X"], gfd["y"], tr, te)
    accs = [_fit_accuracy(make_severity_pipeline(BEST["classifier"], projection=BEST["projection"],
                                                 conditions=BEST["conditions"], random_state=seed,
                                                 classifier_params=BEST["classifier_params"]),
                          table.iloc[tr], table.iloc[te]) for seed in SEEDS]
    record_property("pipeline_accuracy_per_seed", accs)
    record_property("baseline_accuracy", base)
    print(f"{direction}: pipeline ({METHOD.upper()}, ELM {BEST['classifier_params']}, projection, conditions) "
          f"accuracy per seed {[round(a, 4) for a in accs]}; raw-statistics baseline {base:.4f}")
    assert min(accs) > base, (
        f"{direction}: pipeline accuracy per seed {accs} does not beat the raw-statistics baseline {base:.4f}"
    )
