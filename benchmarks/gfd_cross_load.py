"""Cross-load severity recognition on the GFD gearbox recordings: the gearpipe pipeline against the plain baseline.

Usage::

    python benchmarks/gfd_cross_load.py                     # channel a1, EMD features, 3 seeds
    python benchmarks/gfd_cross_load.py --method wpt        # wavelet-packet features instead
    python benchmarks/gfd_cross_load.py --channel a2 --no-tuning --no-diagnostics
    python benchmarks/gfd_cross_load.py --data /path/to/folder_with_gfd --no-cache

What it does:

* reads GFD channel ``a1`` (``--channel``) with the sampling rate unknown
  (``fs=None``) and cuts every recording into 1024-sample windows with hop
  1024 (the issue fixes the window at 1024; ``--window`` exists for
  experiments only);
* extracts the 20 features of every window once
  (:func:`gearpipe.features.extract_features`, ``--method``, default
  ``'emd'``, ``n_jobs=2``) and caches the table under the repository's
  ignored ``runs/cache/gfd_cross_load/``, keyed by method, channel, window,
  hop, signal normalisation and a fingerprint of the data files, so reruns
  skip the decomposition (``--no-cache`` recomputes);
* splits by operating condition, whole recordings on each side: train on
  loads 0-40 % and test on 50-90 %, then the reverse; it checks that no
  recording id is on both sides;
* prints one table of test-side accuracy and macro-F1 in both directions:

  - the severity pipeline (:func:`gearpipe.models.make_severity_pipeline`:
    features scaled to [0, 1] on the training side, working condition
    projected out, scaled speed and load appended) closed by an extreme
    learning machine and by the torch MLP, each with and without the
    projection and with and without the condition columns (8 rows, mean +-
    sample std over ``--seeds``), with the library's default
    hyper-parameters;
  - logistic regression on the pipeline features (projection and condition
    columns on);
  - the plain baseline: the seven raw-window statistics
    (:class:`gearpipe.models.RawStatsTransformer`) standardised on the
    training side, and logistic regression;

* unless ``--no-tuning``: the ELM again with ``n_hidden`` and ``alpha``
  chosen on the training side only (the test loads are never looked at),
  by two inner folds that extrapolate in load like the outer task (fit on
  the lower three training loads, validate on the upper two, and the
  reverse), with the chosen values printed; then the default pipeline's
  sensitivity to ``alpha`` (not a selection: it reads the test side);
  ``--sweep-mlp`` adds MLP rows with other epoch budgets;
* unless ``--no-diagnostics``: rows that show whether the result rests on
  the signal level, which is confounded with the class on ``a1`` (healthy
  ``a1`` is louder than broken ``a1`` at every load; see
  ``data/cards/gfd.md``): the window RMS per class, logistic regression on
  one level feature and on one scale-free feature alone, the pipeline on
  the 11 scale-free features only (the 9 features that scale with the
  amplitude dropped), and the pipeline on features re-extracted from
  windows divided by their own RMS (no level information left at all;
  cached like the main table).

The data are found through ``--data`` (a folder holding ``gfd/``), else the
environment variable ``GEARPIPE_DATA``, else ``../shared/data`` next to the
repository.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

REPO = Path(__file__).resolve().parents[1]
TRAIN_LOW = (0, 10, 20, 30, 40)
TEST_HIGH = (50, 60, 70, 80, 90)
SPLIT_NAMES = ("train 0-40 -> test 50-90", "train 50-90 -> test 0-40")
#: The features that scale with the signal amplitude (a window times c changes them by c or c**2).
LEVEL_FEATURES = ("c1_mean", "c1_std", "c1_rms", "c1_sqrt_amplitude", "c1_mean_abs", "c1_peak",
                  "c1_peak_to_peak", "c1_energy", "c2_energy")
#: ELM grid searched on the training side (leave-one-load-out).
ELM_GRID = {"n_hidden": (50, 200, 1000), "alpha": (1e-3, 1e-1, 1.0, 10.0)}
#: Feature-extraction settings (recorded in the cache key).
N_COMPONENTS = 4
FEATURE_SEED = 0


def default_data():
    return Path(os.environ.get("GEARPIPE_DATA", REPO.parent / "shared" / "data"))


# --------------------------------------------------------------------------- data and features
def read_windows(root, channel, window):
    from gearpipe.io import read_gfd

    return read_gfd(root, fs=None, channels=(channel,), window=window, hop=window)


def normalise_windows(batch):
    """A copy of ``batch`` with every window centred and divided by its own RMS (level removed)."""
    x = np.asarray(batch.signals, dtype=np.float64)
    x = x - x.mean(axis=-1, keepdims=True)
    x = x / np.sqrt(np.mean(x**2, axis=-1, keepdims=True))
    return dataclasses.replace(batch, signals=x)


def _fingerprint(root):
    """Names, sizes and modification times of the data files: part of the cache key."""
    files = sorted(Path(root).glob("*30hz*.csv*"))
    return [(f.name, f.stat().st_size, int(f.stat().st_mtime)) for f in files]


def cache_path(cache_dir, root, *, method, channel, window, level):
    import gearpipe

    key = {"method": method, "channel": channel, "window": window, "hop": window, "level": level,
           "n_components": N_COMPONENTS, "random_state": FEATURE_SEED, "files": _fingerprint(root),
           "gearpipe": getattr(gearpipe, "__version__", "?")}
    digest = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:10]
    return Path(cache_dir) / f"gfd_{channel}_{method}_w{window}_{level}_{digest}.pkl"


def feature_table(batch, *, method, n_jobs, cache_file):
    """The feature table of ``batch``, from ``cache_file`` when it holds the same windows.

    Returns (table, seconds spent, whether it came from the cache).
    """
    import pandas as pd

    from gearpipe.features import extract_features

    ids = batch.meta["signal_id"].astype(str).tolist()
    t0 = time.perf_counter()
    if cache_file is not None and cache_file.exists():
        try:
            table = pd.read_pickle(cache_file)
            if table["signal_id"].astype(str).tolist() == ids:
                return table, time.perf_counter() - t0, True
        except Exception as err:  # a stale or truncated cache file: recompute
            print(f"  cache {cache_file.name} unusable ({type(err).__name__}: {err}); recomputing")
    table = extract_features(batch, method=method, n_components=N_COMPONENTS, random_state=FEATURE_SEED,
                             n_jobs=n_jobs, progress=sys.stderr.isatty())
    seconds = time.perf_counter() - t0
    if cache_file is not None:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache_file.with_suffix(f".{os.getpid()}.tmp")
        table.to_pickle(tmp)
        os.replace(tmp, cache_file)  # atomic: a concurrent reader never sees half a file
    return table, seconds, False


# --------------------------------------------------------------------------- splits and scores
def splits(meta):
    """The two cross-load splits, by whole recordings, checked for shared recording ids and loads."""
    from gearpipe.io import check_recording_split, split_by_condition

    low_tr, low_te = split_by_condition(meta, list(TEST_HIGH), column="load")
    out = {SPLIT_NAMES[0]: (low_tr, low_te), SPLIT_NAMES[1]: (low_te, low_tr)}
    rec = meta["recording_id"].astype(str).to_numpy()
    load = meta["load"].to_numpy()
    for name, (tr, te) in out.items():
        check_recording_split(meta, tr, te)
        shared = set(rec[tr]) & set(rec[te])
        if shared:  # an explicit check: ``assert`` is stripped by python -O
            raise RuntimeError(f"{name}: recordings on both sides: {sorted(shared)}")
        if not set(load[tr]).isdisjoint(load[te]):
            raise RuntimeError(f"{name}: a load appears on both sides.")
    return out


def scores(y_true, y_pred):
    from sklearn.metrics import accuracy_score, f1_score

    return accuracy_score(y_true, y_pred), f1_score(y_true, y_pred, average="macro")


def severity_pipeline(classifier, *, projection, conditions, seed, params=None, feature_columns=None):
    """make_severity_pipeline, optionally on a subset of the 20 feature columns."""
    from gearpipe.models import make_severity_pipeline

    pipe = make_severity_pipeline(classifier, projection=projection, conditions=conditions, random_state=seed,
                                  classifier_params=params)
    if feature_columns is not None:
        pipe.named_steps["features"].set_params(feature_columns=list(feature_columns))
    return pipe


def fit_score(pipe, train, test):
    from gearpipe.models import severity_fit_params

    pipe.fit(train, train["severity"].to_numpy(), **severity_fit_params(pipe, train))
    return scores(test["severity"].to_numpy(), pipe.predict(test))


def raw_baseline(columns=None):
    """Raw-window statistics (all 7 or a subset), standardised on training data, then logistic regression."""
    from sklearn.compose import ColumnTransformer
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from gearpipe.models import RAW_STAT_NAMES, RawStatsTransformer

    steps = [RawStatsTransformer()]
    if columns is not None:
        steps.append(ColumnTransformer([("keep", "passthrough", [RAW_STAT_NAMES.index(c) for c in columns])]))
    return make_pipeline(*steps, StandardScaler(), LogisticRegression(max_iter=1000))


def inner_folds(train):
    """Two extrapolating folds inside the training side, shaped like the outer task.

    With training loads ``l_1 < ... < l_k`` and ``m = ceil(k / 2)``: fit on
    the ``m`` lowest loads and validate on the rest, then fit on the ``m``
    highest and validate on the rest (0-20 -> 30-40 and 20-40 -> 0-10 for
    the 0-40 side). Whole recordings stay together, since a load holds whole
    recordings.
    """
    loads = sorted(train["load"].unique())
    m = -(-len(loads) // 2)
    load = train["load"]
    return [(load.isin(loads[:m]).to_numpy(), (~load.isin(loads[:m])).to_numpy()),
            (load.isin(loads[-m:]).to_numpy(), (~load.isin(loads[-m:])).to_numpy())]


def select_elm(train, *, projection, conditions, seeds):
    """(n_hidden, alpha, inner accuracy) of the ELM grid point best on :func:`inner_folds` of ``train``.

    Only training recordings are used; the test loads are never looked at.
    Ties go to the larger ``alpha``, then the fewer hidden units (the more
    regularised model). The features step is fitted once per fold and
    shared by the grid, which is what the full pipeline would compute.
    """
    from gearpipe.models import make_classifier

    scores_ = {}
    for fit_rows, val_rows in inner_folds(train):
        tr, va = train[fit_rows], train[val_rows]
        feats = severity_pipeline("elm", projection=projection, conditions=conditions, seed=0).named_steps["features"]
        Z_tr = feats.fit(tr, tr["severity"].to_numpy()).transform(tr)
        Z_va = feats.transform(va)
        for alpha in ELM_GRID["alpha"]:
            for n_hidden in ELM_GRID["n_hidden"]:
                for seed in seeds:
                    elm = make_classifier("elm", random_state=seed, n_hidden=n_hidden, alpha=alpha)
                    elm.fit(Z_tr, tr["severity"].to_numpy())
                    scores_.setdefault((n_hidden, alpha), []).append(elm.score(Z_va, va["severity"].to_numpy()))
    ranked = sorted(scores_.items(), key=lambda kv: (-round(float(np.mean(kv[1])), 12), -kv[0][1], kv[0][0]))
    (n_hidden, alpha), accs = ranked[0]
    return n_hidden, alpha, float(np.mean(accs))


# --------------------------------------------------------------------------- printing
def cell(vals):
    a = np.asarray(vals, dtype=float)
    if a.shape[0] == 1:
        return f"{100 * a[0, 0]:6.2f} %  / {a[0, 1]:.4f}"
    sd = a.std(axis=0, ddof=1)
    return f"{100 * a[:, 0].mean():6.2f}+-{100 * sd[0]:4.2f} % / {a[:, 1].mean():.3f}+-{sd[1]:.3f}"


def print_table(rows, title):
    width = max(len(name) for name, _ in rows) + 2
    print(f"\n{title}")
    head = f"  {'model':<{width}s}" + "".join(f" | {s:^31s}" for s in SPLIT_NAMES)
    print(head)
    print("  " + "-" * (len(head) - 2))
    for name, per_split in rows:
        if per_split is None:  # a section heading
            print(f"  {name}")
            continue
        print(f"  {name:<{width}s}" + "".join(f" | {cell(per_split[s]):^31s}" for s in SPLIT_NAMES))


# --------------------------------------------------------------------------- main
def _show(path):
    try:
        return str(Path(path).relative_to(REPO))
    except ValueError:
        return str(path)


def main(argv=None):
    from gearpipe.features import METHODS

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=None,
                        help="folder holding gfd/ (default: $GEARPIPE_DATA or ../shared/data)")
    parser.add_argument("--channel", default="a1", choices=["a1", "a2", "a3", "a4"], help="accelerometer (default: a1)")
    parser.add_argument("--method", default="emd", choices=list(METHODS), help="decomposition (default: emd)")
    parser.add_argument("--window", type=int, default=1024,
                        help="window length and hop in samples (default: 1024, fixed by the issue)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="ELM/MLP seeds (default: 0 1 2)")
    parser.add_argument("--n-jobs", type=int, default=2, help="processes for feature extraction (default: 2)")
    parser.add_argument("--cache-dir", type=Path, default=REPO / "runs" / "cache" / "gfd_cross_load",
                        help="feature-table cache (default: runs/cache/gfd_cross_load, git-ignored)")
    parser.add_argument("--no-cache", action="store_true", help="recompute the features and do not write the cache")
    parser.add_argument("--no-tuning", action="store_true", help="skip the ELM selection on the training loads")
    parser.add_argument("--sweep-mlp", action="store_true", help="add MLP rows with other epoch budgets")
    parser.add_argument("--no-diagnostics", action="store_true", help="skip the level-confound rows")
    args = parser.parse_args(argv)
    if len(args.seeds) < 2:
        parser.error("--seeds needs at least 2 seeds (the table reports mean +- sample std)")

    import torch

    from gearpipe.features import OutOfRangeWarning

    # Test loads lie outside the training range by design (0-40 vs 50-90): the scalers say so for
    # every fit. That is the experiment, not a fault, so those warnings are silenced here.
    warnings.filterwarnings("ignore", category=OutOfRangeWarning)

    t_start = time.perf_counter()
    root = (args.data if args.data is not None else default_data()) / "gfd"
    if not root.is_dir():
        parser.error(f"no GFD folder at {root}; pass --data or set GEARPIPE_DATA")
    cache_dir = None if args.no_cache else args.cache_dir

    def cached(level):
        if cache_dir is None:
            return None
        return cache_path(cache_dir, root, method=args.method, channel=args.channel, window=args.window, level=level)

    batch = read_windows(root, args.channel, args.window)
    meta = batch.meta
    y = meta["severity"].to_numpy()
    rec = meta["recording_id"].astype(str).to_numpy()
    print(f"GFD cross-load severity: channel {args.channel}, fs unknown, windows of {args.window} samples, "
          f"hop {args.window}; {batch.n_signals} windows from {len(set(rec))} recordings read in "
          f"{time.perf_counter() - t_start:.1f} s")
    print(f"  {os.cpu_count()} CPU(s), Python {platform.python_version()}, torch {torch.__version__}; "
          f"labels: severity 0 = healthy, 1 = broken tooth; seeds {args.seeds}")
    table, sec, hit = feature_table(batch, method=args.method, n_jobs=args.n_jobs, cache_file=cached("raw"))
    per_win = 1000 * sec / batch.n_signals
    where = f"read from cache {_show(cached('raw'))}" if hit else (
        f"extracted with n_jobs={args.n_jobs} ({per_win:.1f} ms per window wall-clock)"
        + (f", cached in {_show(cached('raw'))}" if cache_dir is not None else ""))
    print(f"  features: method={args.method!r}, n_components={N_COMPONENTS}, {where}, {sec:.1f} s")

    the_splits = splits(meta)
    for name, (tr, te) in the_splits.items():
        n_tr, n_te = np.bincount(y[tr], minlength=2), np.bincount(y[te], minlength=2)
        print(f"  {name}: train {tr.size} windows ({n_tr[0]} healthy, {n_tr[1]} broken) from "
              f"{len(set(rec[tr]))} recordings; test {te.size} windows ({n_te[0]} healthy, {n_te[1]} broken) "
              f"from {len(set(rec[te]))} recordings; no recording on both sides")

    def over_splits(make, data=table, seeds=args.seeds):
        """{split: [(acc, f1) per seed]} for pipelines ``make(seed, split_name)`` fitted on ``data``."""
        out = {}
        for name, (tr, te) in the_splits.items():
            out[name] = [fit_score(make(seed, name), data.iloc[tr], data.iloc[te]) for seed in seeds]
        return out

    X = np.asarray(batch.signals, dtype=np.float64)

    def over_splits_raw(columns=None):
        return {name: [scores(y[te], raw_baseline(columns).fit(X[tr], y[tr]).predict(X[te]))]
                for name, (tr, te) in the_splits.items()}

    rows = []
    t_models = time.perf_counter()
    rows.append((f"severity pipeline on {args.method.upper()} features, default hyper-parameters "
                 f"(mean +- std over {len(args.seeds)} seeds)", None))
    for clf in ("elm", "mlp"):
        for projection in (True, False):
            for conditions in (True, False):
                label = (f"  {clf.upper():3s}  projection {'on ' if projection else 'off'}, "
                         f"condition columns {'on ' if conditions else 'off'}")
                t1 = time.perf_counter()
                rows.append((label, over_splits(lambda s, n: severity_pipeline(
                    clf, projection=projection, conditions=conditions, seed=s))))
                print(f"  fitted {label.strip()} in {time.perf_counter() - t1:.1f} s", flush=True)
    rows.append(("  logistic regression on the pipeline features (projection, conditions)",
                 over_splits(lambda s, n: severity_pipeline("logreg", projection=True, conditions=True, seed=s),
                             seeds=[0])))
    rows.append(("plain baseline: 7 raw statistics, standardised, + logistic regression", over_splits_raw()))
    print(f"  models of the main table fitted in {time.perf_counter() - t_models:.1f} s")

    # The ELM of the diagnostics, per split: the one selected on the training side for the full
    # pipeline (projection and condition columns on), or the library default with --no-tuning.
    best_elm = {name: {"n_hidden": 200, "alpha": 1e-3} for name in SPLIT_NAMES}
    if not args.no_tuning:
        t1 = time.perf_counter()
        rows.append(("ELM, n_hidden and alpha selected on the training side only (inner 2-fold load "
                     "extrapolation)", None))
        for projection in (True, False):
            for conditions in (True, False):
                per_split, chosen = {}, []
                for name, (tr, te) in the_splits.items():
                    train, test = table.iloc[tr], table.iloc[te]
                    n_hidden, alpha, inner = select_elm(train, projection=projection, conditions=conditions,
                                                        seeds=args.seeds)
                    chosen.append(f"{n_hidden}/{alpha:g} (inner {100 * inner:.1f} %)")
                    params = {"n_hidden": n_hidden, "alpha": alpha}
                    if projection and conditions:
                        best_elm[name] = params
                    per_split[name] = [fit_score(severity_pipeline(
                        "elm", projection=projection, conditions=conditions, seed=s, params=params), train, test)
                        for s in args.seeds]
                label = (f"  ELM  projection {'on ' if projection else 'off'}, "
                         f"condition columns {'on ' if conditions else 'off'}")
                rows.append((label + f" [n_hidden/alpha: {', '.join(c.split(' ')[0] for c in chosen)}]", per_split))
                print(f"  selected {label.strip()}: n_hidden/alpha = {'; '.join(chosen)}", flush=True)
        rows.append(("ELM (projection, conditions, n_hidden=200): sensitivity to alpha (not selected)", None))
        for alpha in (1e-2, 1e-1, 1.0, 10.0):
            rows.append((f"  ELM  alpha={alpha:g}", over_splits(lambda s, n: severity_pipeline(
                "elm", projection=True, conditions=True, seed=s, params={"n_hidden": 200, "alpha": alpha}))))
        print(f"  ELM selection (grid {ELM_GRID}) and sensitivity done in {time.perf_counter() - t1:.1f} s")
    if args.sweep_mlp:
        t1 = time.perf_counter()
        rows.append(("MLP (projection, conditions) with other epoch budgets", None))
        for label, params in [("max_epochs=50", {"max_epochs": 50}),
                              ("max_epochs=500, patience=50", {"max_epochs": 500, "patience": 50}),
                              ("100 epochs, no early stopping", {"max_epochs": 100, "validation_fraction": 0.0})]:
            rows.append((f"  MLP  {label}", over_splits(lambda s, n: severity_pipeline(
                "mlp", projection=True, conditions=True, seed=s, params=params))))
        print(f"  MLP sweep done in {time.perf_counter() - t1:.1f} s")

    if not args.no_diagnostics:
        t1 = time.perf_counter()
        from gearpipe.features import FEATURE_NAMES

        free = [f for f in FEATURE_NAMES if f not in LEVEL_FEATURES]
        rms = np.sqrt(np.mean((X - X.mean(axis=1, keepdims=True)) ** 2, axis=1))
        by_class = {int(k): (rms[y == k].min(), rms[y == k].max()) for k in (0, 1)}
        rows.append((f"diagnostics: level confound (window RMS healthy {by_class[0][0]:.1f}-{by_class[0][1]:.1f}, "
                     f"broken {by_class[1][0]:.1f}-{by_class[1][1]:.1f})", None))
        rows.append(("  baseline on the raw RMS alone + LR", over_splits_raw(("rms",))))
        rows.append(("  LR on c1_rms alone (a level feature)", over_splits(lambda s, n: severity_pipeline(
            "logreg", projection=False, conditions=False, seed=s, feature_columns=["c1_rms"]), seeds=[0])))
        rows.append(("  LR on energy_entropy alone (scale-free)", over_splits(lambda s, n: severity_pipeline(
            "logreg", projection=False, conditions=False, seed=s, feature_columns=["energy_entropy"]), seeds=[0])))
        picks = sorted({(v["n_hidden"], v["alpha"]) for v in best_elm.values()})
        elm_label = "ELM " + " | ".join(f"{h}/{a:g}" for h, a in picks)
        rows.append((f"  {len(free)} scale-free features only: LR (projection, conditions)", over_splits(
            lambda s, n: severity_pipeline("logreg", projection=True, conditions=True, seed=s, feature_columns=free),
            seeds=[0])))
        rows.append((f"  {len(free)} scale-free features only: {elm_label} (proj., cond.)", over_splits(
            lambda s, n: severity_pipeline("elm", projection=True, conditions=True, seed=s, params=best_elm[n],
                                        feature_columns=free))))
        norm_table, sec, hit = feature_table(normalise_windows(batch), method=args.method, n_jobs=args.n_jobs,
                                             cache_file=cached("rmsnorm"))
        print(f"  features of RMS-normalised windows {'read from cache' if hit else 'extracted'} in {sec:.1f} s")
        rows.append(("  windows / own RMS, all 20 features: LR (projection, conditions)", over_splits(
            lambda s, n: severity_pipeline("logreg", projection=True, conditions=True, seed=s),
            data=norm_table, seeds=[0])))
        rows.append((f"  windows / own RMS, all 20 features: {elm_label} (proj., cond.)", over_splits(
            lambda s, n: severity_pipeline("elm", projection=True, conditions=True, seed=s, params=best_elm[n]),
            data=norm_table)))
        rows.append(("  windows / own RMS, all 20 features: MLP (projection, conditions)", over_splits(
            lambda s, n: severity_pipeline("mlp", projection=True, conditions=True, seed=s), data=norm_table)))
        print(f"  diagnostics done in {time.perf_counter() - t1:.1f} s")

    print_table(rows, f"Test-side scores, channel {args.channel}: accuracy / macro-F1 "
                      "(several seeds: mean +- sample std; one value: deterministic)")
    print("  target (issue): the pipeline at >= 98 % in both directions"
          + ("; plain baseline measured before (benchmarks/gfd_baseline.py) on a1: 85.5 % (0-40 -> 50-90), "
             "90.2 % (50-90 -> 0-40)" if args.channel == "a1" else ""))
    print(f"  total run time {time.perf_counter() - t_start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
