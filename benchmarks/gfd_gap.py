"""The sim-to-real gap of the GFD gearbox: its simulated 32:80 twin against the recordings, in orders.

Usage::

    python benchmarks/gfd_gap.py                       # a1, all loads, report in runs/gfd_gap
    python benchmarks/gfd_gap.py --out /tmp/gfd_gap --budget 40 --repetitions 3
    python benchmarks/gfd_gap.py --candidates in-model,BacklashRattle --budget 8   # a reduced run
    python benchmarks/gfd_gap.py --classifier-only     # the classifier rows only (no diagnosis)

What it does:

* reads GFD channel ``a1`` with the sampling rate unknown, in 4300-sample
  windows (about 10 input revolutions), and simulates the twin
  (:func:`gearpipe.simulate.simulate_gfd_twin`) at the same loads;
* runs :func:`gearpipe.gap.diagnose_gap` with the whole effect library and the
  in-model candidates (re-simulating the twin) on the **calibration loads**
  (0-40 %) and writes its report;
* trains a severity classifier (logistic regression on the level-free gap
  features, standardised on the training side) on the plain twin and on the
  twin with the diagnosis's effects (or, when it is unexplained, the effects an
  exploratory greedy combination keeps when no significance is demanded:
  ``min_shrinkage=0``, ``min_step_shrinkage=0``), all loads, and tests both on the recordings of the
  **held-out loads** (50-90 %), which the calibration never saw;
* trains the same classifier on the plain twin with both sides referenced to
  the healthy state of their own domain (:func:`gearpipe.gap.classifier_gap`
  with ``healthy_reference``): the recordings relative to the mean of the
  healthy recordings at the other loads, which are not scored, the twin
  relative to its healthy signals at those loads, trained at the scored
  loads; on the gap features and on the default feature family
  (:data:`gearpipe.features.DEFAULT_FEATURES`, ``scale_free``), loads 0-40 %
  as the reference and 50-90 % scored, and back; and with the first 5
  windows of the healthy recording at every scored load as that load's
  reference (not scored), the twin relative to its healthy signals at each
  load; and the severity pipeline with its healthy-reference correction
  (``make_severity_pipeline('logreg', projection='reference')``, the
  recordings' conditions renamed so that each takes its own flagged
  reference windows) on the mesh-harmonic levels and on ``scale_free``.
  ``--classifier-only`` runs only these rows and the plain one (about a
  minute), not the diagnosis.

The recorded data stay in ``../shared/data/gfd`` (``--data`` or
``GEARPIPE_DATA`` name the folder that holds ``gfd/``).
"""
from __future__ import annotations

import argparse
import functools
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CAL_LOADS = (0, 10, 20, 30, 40)
TEST_LOADS = (50, 60, 70, 80, 90)


def _data_root(arg):
    for cand in (arg, os.environ.get("GEARPIPE_DATA"), ROOT.parent / "shared" / "data"):
        if cand and (Path(cand) / "gfd").is_dir():
            return Path(cand) / "gfd"
    sys.exit("GFD data not found: pass --data FOLDER (the folder that holds gfd/) or set GEARPIPE_DATA.")


def _subset(batch, loads):
    return batch.subset(np.isin(batch.meta["load"].to_numpy(float), loads))


def _accuracy(train_batch, test_batch, feature_fn):
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import balanced_accuracy_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    Xtr, ytr = feature_fn(train_batch).to_numpy(), train_batch.meta["severity"].to_numpy(int)
    Xte, yte = feature_fn(test_batch).to_numpy(), test_batch.meta["severity"].to_numpy(int)
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=5000)).fit(Xtr, ytr)
    return balanced_accuracy_score(yte, model.predict(Xte))


def healthy_referenced(twin, real, feature_fn, ref_loads, test_loads, *, n_boot=200, seed=0):
    """Balanced accuracy on the recordings at ``test_loads`` of the classifier trained on the twin, each domain
    relative to its own healthy state at ``ref_loads``.

    The recordings' reference is their healthy windows at ``ref_loads`` (never scored); the twin's its healthy
    signals at ``ref_loads``, and it is trained on its signals at ``test_loads`` (a mirror of the recordings' split).
    ``feature_fn`` maps a batch to a feature table (rows in batch order). Returns
    :func:`gearpipe.gap.classifier_gap`'s dict (interval over recorded windows).
    """
    from gearpipe.gap import classifier_gap

    def side(batch):
        load, healthy = batch.meta["load"].to_numpy(float), batch.meta["severity"].to_numpy(int) == 0
        ref = healthy & np.isin(load, ref_loads)
        keep = ref | np.isin(load, test_loads)
        part = batch.subset(keep)
        return feature_fn(part).to_numpy(float), part.meta["severity"].to_numpy(int), ref[keep], part

    Xs, ys, ref_s, _ = side(twin)
    Xr, yr, ref_r, part = side(real)
    return classifier_gap(Xs, ys, Xr, yr, healthy_reference=ref_r, sim_reference=ref_s,
                          groups_real=part.meta["recording_id"].to_numpy(), n_boot=n_boot, random_state=seed)


def first_windows_referenced(twin, real, feature_fn, test_loads, *, n_windows=5, n_boot=200, seed=0):
    """As :func:`healthy_referenced`, the reference taken at every scored load: the recordings' first
    ``n_windows`` windows of the healthy recording at that load (never scored), the twin's healthy signals at it.

    Deployment at a new load that starts with a few minutes of healthy data. The twin is trained on all its
    signals at ``test_loads``, each relative to its load's healthy mean.
    """
    from gearpipe.gap import classifier_gap

    def referenced(batch, ref):
        X = feature_fn(batch).to_numpy(float, copy=True)
        load = batch.meta["load"].to_numpy(float)
        for value in np.unique(load):
            X[load == value] -= X[ref & (load == value)].mean(axis=0)
        return X

    tw, re = _subset(twin, test_loads), _subset(real, test_loads)
    Xs = referenced(tw, tw.meta["severity"].to_numpy(int) == 0)
    start = re.meta["start_sample"].to_numpy(int) // re.n_samples  # window number within its recording
    ref = (re.meta["severity"].to_numpy(int) == 0) & (start < n_windows)
    Xr = referenced(re, ref)
    return classifier_gap(Xs, tw.meta["severity"].to_numpy(int), Xr[~ref], re.meta["severity"].to_numpy(int)[~ref],
                          groups_real=re.meta["recording_id"].to_numpy()[~ref], n_boot=n_boot, random_state=seed)


_TABLES = []  # (batch, its feature table): the whole twin and recordings are extracted once


def _feature_table(batch):
    """feature_table (all families, the default settings) of every signal, one row per signal in batch order."""
    from gearpipe.features import DEFAULT_FEATURES, feature_table

    for cached, table in _TABLES:
        if cached is batch:
            return table

    settings = {k: v for k, v in DEFAULT_FEATURES.items() if k != "features"}
    table = feature_table(batch, features="all", n_jobs=1, progress=False, **settings)
    # one window per signal (4300 samples hold one 4-revolution window); the table's rows follow the windowing
    # (sorted by signal id), not the batch, so they are put back in batch order by the signal they were cut from
    ids = batch.meta["signal_id"].astype(str).to_numpy()
    parent = table["parent_signal_id"].astype(str).to_numpy()
    if len(table) != batch.n_signals or set(parent) != set(ids):
        raise RuntimeError(f"feature_table gave {len(table)} windows for {batch.n_signals} signals, not one each")
    table = table.set_index(parent).loc[ids].reset_index(drop=True)
    _TABLES.append((batch, table))
    return table


def _default_family(batch):
    """The default feature family (``scale_free``) of every signal, one row per signal in batch order."""
    from gearpipe.features import DEFAULT_FEATURES, family_columns

    table = _feature_table(batch)
    return table[family_columns(table, DEFAULT_FEATURES["features"])]


def severity_pipeline_referenced(twin, real, family, test_loads, *, n_windows=5, classifier="logreg"):
    """Balanced accuracy on the recordings at ``test_loads`` of the severity pipeline trained on the twin with the
    healthy-reference correction (``make_severity_pipeline(classifier, projection='reference')``, the default
    selection), feature ``family`` of the default feature settings.

    The recordings' conditions are renamed so that none is a twin's: each then takes its reference from its own
    flagged rows, the first ``n_windows`` windows of the healthy recording at that load (never scored), as
    ``benchmarks/new_conditions.py`` does at an unseen condition; the twin's conditions from its healthy signals.
    """
    import pandas as pd
    from sklearn.metrics import balanced_accuracy_score

    from gearpipe.features import family_columns
    from gearpipe.models import DEFAULT_SEVERITY, make_severity_pipeline, severity_fit_params

    tw = _feature_table(twin)
    re = _feature_table(real).copy()
    re["condition"] = "recorded_" + re["condition"].astype(str)
    cols = family_columns(re, family)
    re = re[np.isin(re["load"].to_numpy(float), test_loads)]
    start = re["start_sample"].to_numpy(int) // real.n_samples  # window number within its recording
    reference = (re["severity"].to_numpy(int) == 0) & (start < n_windows)
    pipe = make_severity_pipeline(random_state=0, feature_columns=cols,
                                  **{**DEFAULT_SEVERITY, "classifier": classifier, "projection": "reference"})
    pipe.fit(tw, tw["severity"].to_numpy(int), **severity_fit_params(pipe, tw))
    pred = np.asarray(pipe.predict(pd.DataFrame(re).assign(reference=reference)))
    return balanced_accuracy_score(re["severity"].to_numpy(int)[~reference], pred[~reference])


def _print_referenced(twin, real, gap_fn, seed):
    rows = []
    for name, fn in (("gap features", gap_fn), ("default family (scale_free)", _default_family)):
        for ref_loads, test_loads in ((CAL_LOADS, TEST_LOADS), (TEST_LOADS, CAL_LOADS)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = healthy_referenced(twin, real, fn, ref_loads, test_loads, seed=seed)
            rows.append(f"  {name}, reference loads {ref_loads[0]}-{ref_loads[-1]} %, scored {test_loads[0]}-"
                        f"{test_loads[-1]} %: {r['accuracy']:.3f} [{r['accuracy_low']:.3f}, {r['accuracy_high']:.3f}] "
                        f"(within the recordings {r['reference']:.3f})")
        for test_loads in (TEST_LOADS, CAL_LOADS):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = first_windows_referenced(twin, real, fn, test_loads, seed=seed)
            rows.append(f"  {name}, reference the first 5 healthy windows at each load, scored {test_loads[0]}-"
                        f"{test_loads[-1]} %: {r['accuracy']:.3f} [{r['accuracy_low']:.3f}, {r['accuracy_high']:.3f}]")
    for family in ("harmonics", "scale_free"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            accs = [severity_pipeline_referenced(twin, real, family, t) for t in (TEST_LOADS, CAL_LOADS)]
        rows.append(f"  severity pipeline (logreg, projection='reference'), {family}, reference the first 5 healthy "
                    f"windows at each load: scored 50-90 % {accs[0]:.3f}, scored 0-40 % {accs[1]:.3f}")
    print("severity classifier trained on the plain twin, each domain referenced to its healthy state at the "
          "reference loads (balanced accuracy on the recordings, interval over windows):")
    print("\n".join(rows))


def _candidates(spec, effects, in_model):
    """The candidate effects named by ``--candidates`` (None: diagnose_gap's default, all of them)."""
    if spec == "all":
        return None
    library = {**effects, **in_model}
    names = []
    for name in (n.strip() for n in spec.split(",") if n.strip()):
        if name == "in-model":
            names += sorted(in_model)
        elif name in library:
            names.append(name)
        else:
            sys.exit(f"--candidates: unknown effect {name!r}; choose from {sorted(library)}, 'in-model' or 'all'.")
    return [library[n]() for n in dict.fromkeys(names)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", help="folder that holds gfd/ (default: GEARPIPE_DATA or ../shared/data)")
    parser.add_argument("--out", default=str(ROOT / "runs" / "gfd_gap"), help="report folder (replaced)")
    parser.add_argument("--repetitions", type=int, default=3, help="twin signals per class and load")
    parser.add_argument("--budget", type=int, default=40)
    parser.add_argument("--n-boot", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--candidates", default="all",
                        help="comma-separated effect names, 'in-model' for every in-model candidate, or 'all'")
    parser.add_argument("--classifier-only", action="store_true",
                        help="only the classifier rows (plain twin and healthy-referenced), no diagnosis")
    args = parser.parse_args(argv)

    from gearpipe.gap import EFFECTS, IN_MODEL_EFFECTS, diagnose_gap, gap_feature_settings, gap_features
    from gearpipe.gap._report import write_report
    from gearpipe.io import read_gfd
    from gearpipe.simulate import simulate_gfd_twin

    effects = _candidates(args.candidates, EFFECTS, IN_MODEL_EFFECTS)
    t0 = time.perf_counter()
    real = read_gfd(_data_root(args.data), fs=None, channels=("a1",), window=4300)
    twin = simulate_gfd_twin(repetitions=args.repetitions, seed=args.seed)
    print(f"recordings: {real.n_signals} windows; twin: {twin.n_signals} signals ({time.perf_counter() - t0:.0f} s)")
    if args.classifier_only:
        # the diagnosis's features (its settings['features'] for the calibration loads)
        feature_fn = functools.partial(gap_features, **gap_feature_settings(_subset(twin, CAL_LOADS),
                                                                            _subset(real, CAL_LOADS)))
        plain = _accuracy(twin, _subset(real, TEST_LOADS), feature_fn)
        print(f"severity classifier on recordings at loads 50-90 % (balanced accuracy): plain twin {plain:.3f}")
        _print_referenced(twin, real, feature_fn, args.seed)
        print(f"({time.perf_counter() - t0:.0f} s)")
        return 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        d = diagnose_gap(_subset(twin, CAL_LOADS), _subset(real, CAL_LOADS), effects=effects, budget=args.budget,
                         n_boot=args.n_boot, random_state=args.seed)
    out = write_report(d, args.out, overwrite=True, title="GFD 32:80 twin against the recordings (a1, loads 0-40 %)")
    print(d.summary())
    print(d.ranking[["effect", "shrinkage", "shrinkage_low", "shrinkage_high", "shrinkage_auc", "significant"]]
          .to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print(f"report: {out / 'report.md'} ({time.perf_counter() - t0:.0f} s)")

    chosen = d.effects
    if not chosen:
        # unexplained: what a greedy combination reaches when no significance is demanded (exploratory only)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            free = diagnose_gap(_subset(twin, CAL_LOADS), _subset(real, CAL_LOADS), effects=effects,
                                budget=args.budget,
                                n_boot=args.n_boot, min_shrinkage=0.0, min_step_shrinkage=0.0,
                                random_state=args.seed)
        print("exploratory combination (no significance demanded):")
        print(free.combination[["step", "effect", "step_shrinkage", "step_low", "total_shrinkage", "accepted"]]
              .to_string(index=False, float_format=lambda v: f"{v:.3f}"))
        print(free.measures.round(3).to_string())
        chosen = free.effects
    augmented = twin
    library = {**EFFECTS, **IN_MODEL_EFFECTS}  # an in-model effect re-simulates the twin at every load
    for e in chosen:
        augmented = library[e["name"]](**e["params"]).apply(augmented, random_state=e["seed"])
    feature_fn = functools.partial(gap_features, **d.settings["features"])
    test = _subset(real, TEST_LOADS)
    plain = _accuracy(twin, test, feature_fn)
    with_effects = _accuracy(augmented, test, feature_fn)
    names = " + ".join(e["name"] for e in chosen)
    print(f"severity classifier on recordings at loads 50-90 % (balanced accuracy): plain twin {plain:.3f}, "
          f"twin + {names} {with_effects:.3f}")
    _print_referenced(twin, real, feature_fn, args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
