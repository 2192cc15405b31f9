"""Trained classifiers with one training recording per class: GFD, train on one load, test on every other load.

Usage::

    python benchmarks/one_recording_per_class.py              # channel a1, loads 0, 30, 60, 90, seeds 0, 1
    python benchmarks/one_recording_per_class.py --channel a2 --loads 0,50 --seeds 0

GFD holds one recording per state (healthy, broken tooth) and load, so a
model trained on one load sees a single recording per class: no
early-stopping split by recording can put a class on both sides. The
networks then validate on the last block of windows of each class's
recording (:func:`gearpipe.models.early_stopping_split`, with an
``EarlyStoppingWarning``). For each training load and seed the script
prints the training accuracy, the accuracy on the nine other loads (whole
recordings never seen in training), the epoch kept, and whether a
``NearChanceWarning`` was raised, for

* the severity pipeline closed by the torch MLP (wavelet-packet features,
  no projection and no condition columns: one load leaves the condition
  columns nothing to learn from), with the default early stopping and,
  measured in the same run, without early stopping (``validation_fraction=0``,
  all ``max_epochs``);
* the raw-signal WDCNN, with and without early stopping.

Features are cached like ``benchmarks/gfd_cross_load.py`` (under
``runs/cache/gfd_cross_load/``). The data are found through ``--data`` (a
folder holding ``gfd/``), else ``GEARPIPE_DATA``, else ``../shared/data``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gfd_cross_load as gfd  # noqa: E402  (its data and feature-cache helpers)


def _fit(make, X, y, groups):
    """Fit, returning the model, the seconds spent and the warning classes raised (out-of-range ones left out)."""
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        model = make().fit(X, y, **groups)
    names = {w.category.__name__ for w in record} - {"OutOfRangeWarning"}
    return model, time.perf_counter() - t0, names


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", help="folder holding gfd/ (default: $GEARPIPE_DATA or ../shared/data)")
    p.add_argument("--channel", default="a1")
    p.add_argument("--loads", default="0,30,60,90", help="training loads, one at a time (default: 0,30,60,90)")
    p.add_argument("--seeds", default="0,1")
    p.add_argument("--no-cache", action="store_true")
    args = p.parse_args(argv)
    import pandas as pd

    from gearpipe.models import WDCNNClassifier, make_severity_pipeline

    root = (gfd.Path(args.data) if args.data else gfd.default_data()) / "gfd"
    if not root.is_dir():
        sys.exit(f"GFD recordings not found in {root}; pass --data or set GEARPIPE_DATA.")
    batch = gfd.read_windows(root, args.channel, 1024)
    cache = None if args.no_cache else gfd.cache_path(gfd.REPO / "runs" / "cache" / "gfd_cross_load", root,
                                                     method="wpt", channel=args.channel, window=1024, level="raw")
    table, seconds, cached = gfd.feature_table(batch, method="wpt", n_jobs=2, cache_file=cache)
    print(f"GFD {args.channel}: {len(table)} windows of 1024 samples, "
          f"{table['recording_id'].nunique()} recordings; WPT features "
          f"{'from the cache' if cached else f'in {seconds:.0f} s'}")
    signals = np.asarray(batch.signals, dtype=np.float64)
    y_all = table["severity"].to_numpy()
    loads = table["load"].to_numpy()

    def mlp(fraction, seed):
        return make_severity_pipeline("mlp", projection=False, conditions=False, random_state=seed,
                                      classifier_params={"validation_fraction": fraction})

    variants = {
        "MLP pipeline, early stopping (default)": ("table", lambda s: mlp(0.2, s)),
        "MLP pipeline, no early stopping": ("table", lambda s: mlp(0.0, s)),
        "WDCNN, early stopping (default)": ("raw", lambda s: WDCNNClassifier(random_state=s)),
        "WDCNN, no early stopping": ("raw", lambda s: WDCNNClassifier(early_stopping=False, random_state=s)),
    }
    rows = []
    for load in [float(v) for v in args.loads.split(",")]:
        train, test = np.flatnonzero(loads == load), np.flatnonzero(loads != load)
        if train.size == 0:
            sys.exit(f"no recording at load {load:g}; loads are {sorted(set(loads.tolist()))}")
        groups = table["recording_id"].astype(str).to_numpy()
        for name, (kind, make) in variants.items():
            for seed in [int(s) for s in args.seeds.split(",")]:
                if kind == "table":
                    X_tr, X_te = table.iloc[train], table.iloc[test]
                    fit_kw = {"classifier__groups": groups[train]}
                else:
                    X_tr, X_te = signals[train], signals[test]
                    fit_kw = {"groups": groups[train]}
                model, secs, warned = _fit(lambda: make(seed), X_tr, y_all[train], fit_kw)
                clf = model.named_steps["classifier"] if kind == "table" else model
                rows.append({"model": name, "train load": load, "seed": seed,
                             "train acc": float(np.mean(model.predict(X_tr) == y_all[train])),
                             "other loads acc": float(np.mean(model.predict(X_te) == y_all[test])),
                             "best epoch": int(clf.best_epoch_),
                             "near chance warned": "NearChanceWarning" in warned,
                             "fit s": round(secs, 1)})
                r = rows[-1]
                print(f"  {name:40s} load {load:4g} seed {seed}: train {r['train acc']:.3f}, "
                      f"other loads {r['other loads acc']:.3f}, best epoch {r['best epoch']}, {secs:.1f} s",
                      flush=True)
    df = pd.DataFrame(rows)
    summary = df.groupby("model", sort=False).agg(
        train_acc=("train acc", "mean"), other_loads_mean=("other loads acc", "mean"),
        other_loads_min=("other loads acc", "min"), near_chance_fits=("near chance warned", "sum"),
        fits=("seed", "size"))
    pd.set_option("display.width", 200)
    print(f"\nTrain on one load (one recording per class), test on the other loads; chance 0.5; "
          f"{len(set(df['train load']))} loads x {len(set(df['seed']))} seeds per row")
    print(summary.round(3).to_string())


if __name__ == "__main__":
    main()
