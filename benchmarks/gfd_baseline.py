"""Cross-load baselines on the GFD gearbox recordings: raw statistics + logistic regression, and WDCNN.

Usage::

    python benchmarks/gfd_baseline.py                      # channel a1, 1024-sample windows, 3 CNN seeds
    python benchmarks/gfd_baseline.py --channel a2 --seeds 0 1 2 3 4
    python benchmarks/gfd_baseline.py --data /path/to/folder_with_gfd

What it does:

* reads GFD channel ``a1`` (``--channel``) with the sampling rate unknown
  (``fs=None``) and cuts every recording into 1024-sample windows with hop
  1024 (no overlap);
* splits by operating condition, whole recordings on each side: train on
  loads 0-40 % and test on 50-90 %, then the reverse; it checks that no
  recording id is on both sides (windows of one recording are near-copies,
  so a split of windows leaks);
* prints the windows per side, then accuracy and macro-F1 on the test side
  for

  (a) the plain baseline: the seven raw-window statistics of
      :func:`gearpipe.models._raw_stats.raw_window_statistics`,
      standardised on the training side only, and logistic regression;
  (b) :class:`gearpipe.models._cnn.WDCNNClassifier` on the raw windows
      (standardised per window), early-stopped on held-out training
      recordings, mean +- sample std over the seeds (``--seeds``);

  and, unless ``--no-diagnostics``, two rows that show how much of (a) is
  the signal level, which is confounded with the class on ``a1`` (see
  ``data/cards/gfd.md``): logistic regression on the RMS alone, and on the
  three scale-free statistics (kurtosis, skewness, crest factor).

The data are found through ``--data`` (a folder holding ``gfd/``), else the
environment variable ``GEARPIPE_DATA``, else ``../shared/data`` next to the
repository.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

TRAIN_LOW = (0, 10, 20, 30, 40)
TEST_HIGH = (50, 60, 70, 80, 90)


def default_data():
    return Path(os.environ.get("GEARPIPE_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data"))


def splits(meta):
    """The two cross-load splits, by whole recordings, checked for shared recording ids."""
    from gearpipe.io import check_recording_split, split_by_condition

    low_tr, low_te = split_by_condition(meta, list(TEST_HIGH), column="load")
    high_tr, high_te = low_te, low_tr
    out = {"train 0-40 -> test 50-90": (low_tr, low_te), "train 50-90 -> test 0-40": (high_tr, high_te)}
    rec = meta["recording_id"].astype(str).to_numpy()
    for name, (tr, te) in out.items():
        check_recording_split(meta, tr, te)
        shared = set(rec[tr]) & set(rec[te])
        if shared:  # an explicit check: ``assert`` is stripped by python -O
            raise RuntimeError(f"{name}: recordings on both sides: {sorted(shared)}")
        if not set(meta["load"].to_numpy()[tr]).isdisjoint(meta["load"].to_numpy()[te]):
            raise RuntimeError(f"{name}: a load appears on both sides.")
    return out


def scores(y_true, y_pred):
    from sklearn.metrics import accuracy_score, f1_score

    return accuracy_score(y_true, y_pred), f1_score(y_true, y_pred, average="macro")


def logistic_on(columns):
    """Raw statistics (a subset of columns), standardised on training data, then logistic regression."""
    from sklearn.compose import ColumnTransformer
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from gearpipe.models._raw_stats import RAW_STAT_NAMES, RawStatsTransformer

    idx = [RAW_STAT_NAMES.index(c) for c in columns]
    select = ColumnTransformer([("keep", "passthrough", idx)])
    return make_pipeline(RawStatsTransformer(), select, StandardScaler(), LogisticRegression(max_iter=1000))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=None,
                        help="folder holding gfd/ (default: $GEARPIPE_DATA or ../shared/data)")
    parser.add_argument("--channel", default="a1", choices=["a1", "a2", "a3", "a4"], help="accelerometer (default: a1)")
    parser.add_argument("--window", type=int, default=1024, help="window length and hop in samples (default: 1024)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="CNN seeds (default: 0 1 2)")
    parser.add_argument("--max-epochs", type=int, default=30, help="CNN maximum epochs (default: 30)")
    parser.add_argument("--normalize", default="window", choices=["window", "none"],
                        help="CNN input scaling (default: window)")
    parser.add_argument("--no-diagnostics", action="store_true", help="skip the RMS-only and scale-free rows")
    args = parser.parse_args(argv)

    import torch

    from gearpipe.io import read_gfd
    from gearpipe.models._cnn import WDCNNClassifier
    from gearpipe.models._raw_stats import RAW_STAT_NAMES

    root = (args.data if args.data is not None else default_data()) / "gfd"
    t0 = time.perf_counter()
    batch = read_gfd(root, fs=None, channels=(args.channel,), window=args.window, hop=args.window)
    X, meta = np.asarray(batch.signals, dtype=np.float64), batch.meta
    y = meta["severity"].to_numpy()
    rec = meta["recording_id"].astype(str).to_numpy()
    print(f"GFD cross-load baselines: channel {args.channel}, fs unknown, windows of {args.window} samples, "
          f"hop {args.window}; {X.shape[0]} windows from {len(set(rec))} recordings read in "
          f"{time.perf_counter() - t0:.1f} s")
    print(f"  {os.cpu_count()} CPU(s), Python {platform.python_version()}, torch {torch.__version__}; "
          f"labels: severity 0 = healthy, 1 = broken tooth")

    results = {}  # (model, split) -> list of (acc, f1)
    for split_name, (tr, te) in splits(meta).items():
        n_tr = np.bincount(y[tr], minlength=2)
        n_te = np.bincount(y[te], minlength=2)
        print(f"\n{split_name}: train {tr.size} windows ({n_tr[0]} healthy, {n_tr[1]} broken) from "
              f"{len(set(rec[tr]))} recordings; test {te.size} windows ({n_te[0]} healthy, {n_te[1]} broken) "
              f"from {len(set(rec[te]))} recordings; no recording on both sides")
        models = [("(a) raw stats (7) + logistic regression", RAW_STAT_NAMES)]
        if not args.no_diagnostics:
            models += [("    diag: RMS only + logistic regression", ("rms",)),
                       ("    diag: kurtosis, skewness, crest + LR", ("kurtosis", "skewness", "crest_factor"))]
        for name, cols in models:
            clf = logistic_on(cols).fit(X[tr], y[tr])
            results.setdefault(name, {})[split_name] = [scores(y[te], clf.predict(X[te]))]
        name = f"(b) WDCNN (normalize={args.normalize!r}), {len(args.seeds)} seeds"
        for seed in args.seeds:
            t1 = time.perf_counter()
            cnn = WDCNNClassifier(normalize=args.normalize, max_epochs=args.max_epochs, random_state=seed)
            cnn.fit(X[tr], y[tr], groups=rec[tr])
            acc, f1 = scores(y[te], cnn.predict(X[te]))
            results.setdefault(name, {}).setdefault(split_name, []).append((acc, f1))
            print(f"  WDCNN seed {seed}: accuracy {acc:.4f}, macro-F1 {f1:.4f}; {cnn.n_epochs_} epochs "
                  f"(best {cnn.best_epoch_}), validation recordings {[str(g) for g in cnn.validation_groups_]}, "
                  f"{time.perf_counter() - t1:.1f} s")

    split_names = list(splits(meta))
    print("\nTest-side scores (accuracy / macro-F1; CNN: mean +- sample std over seeds)")
    head = f"  {'model':<44s}" + "".join(f" | {s:^31s}" for s in split_names)
    print(head)
    print("  " + "-" * (len(head) - 2))

    def cell(vals):
        a = np.array(vals)
        if len(a) == 1:
            return f"{100 * a[0, 0]:6.2f} %  / {a[0, 1]:.4f}".center(31)
        sd = a.std(axis=0, ddof=1)
        return f"{100 * a[:, 0].mean():5.1f}+-{100 * sd[0]:.1f} % / {a[:, 1].mean():.3f}+-{sd[1]:.3f}".center(31)

    for name, per_split in results.items():
        print(f"  {name:<44s}" + "".join(f" | {cell(per_split[s])}" for s in split_names))
    print("  reference for (a): about 85 % (0-40 -> 50-90) and 90 % (50-90 -> 0-40)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
