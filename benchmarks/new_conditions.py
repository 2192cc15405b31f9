"""Severity recognition at operating conditions never trained on: the cross-condition suite.

Usage::

    python benchmarks/new_conditions.py                  # default + harder simulation + GFD (when present)
    python benchmarks/new_conditions.py --sets default   # one set
    python benchmarks/new_conditions.py --quick          # small grids, for a smoke run
    python benchmarks/new_conditions.py --sets hard --window-revs 8 --hop-revs 2   # longer, overlapping windows
    python benchmarks/new_conditions.py --sets hard --repetitions 8 --configs "select none"   # more recordings

Every task splits whole operating conditions (so whole recordings):

* ``default``: the main job's simulation (``data/default_simulation.json``:
  root crack, 4 severities, 20/30/40 Hz x 3 loads): leave each speed out
  (20 Hz is extrapolation downwards, 40 Hz upwards), each load out, and train
  on the middle condition alone and test on each other one;
* ``hard``: ``data/hard_simulation.json`` (crack, chip and spall at 3
  severities and healthy: 10 classes; the levels of each fault type lose about
  2, 4 and 6 % RMS mesh stiffness; 15, 30, 45 Hz and a 15 -> 45 Hz run-up;
  2 loads; 1.6 s recordings), seen through a transmission-path resonance
  (3 kHz, 5 % damping, gain 5) with measurement noise at 10 dB SNR: the same
  task kinds;
* ``correction``: ``data/correction_simulation.json``, the profile-correction
  severity as the label (no relief, and linear tip relief of 2, 5, 10 um over
  1 or 2.5 mm on both wheels: 7 classes; 20/30/40 Hz x 2 loads): the same task
  kinds, so the unseen speed among them;
* ``gfd``: the GFD recordings, channels a1-a4 (fs unknown, in orders):
  loads 0-40 % -> 50-90 % and back.

For the simulated sets, the ceiling: within each condition, train on one
repetition and test on the other (whole recordings; what the classes allow
where no condition changes).

Every task is scored per window and per recording (one verdict per
recording, the class of most of its windows, as ``gearpipe predict``
reports a measurement).

At every test condition one healthy recording is set aside as the healthy
reference (the 'reference' correction reads it; deployment at a new
condition starts with healthy data) and no configuration is scored on it.

Configurations, all measured in the same run on the same windows: the
default; each working-condition correction (nap, regression, reference,
none); each feature family; each classifier; the condition columns on; no
feature selection; and the plain baseline: logistic regression on
seven raw-window statistics. Feature tables are cached under
``runs/cache/new_conditions/``, named by their settings (the window and hop
among them).

``--window-revs`` / ``--hop-revs`` cut every set's windows longer or
overlapping (default: ``DEFAULT_FEATURES``'s, no overlap). The windows of a
recording stay on its side of every split (each task splits whole
recordings, checked; the healthy references and the ceiling's repetitions
are whole recordings too). A set whose records do not cover a window (plus
the revolution order tracking drops at each end) stops the run before any
table is computed: the main job's 0.4-s records hold 6 usable revolutions at
20 Hz, so longer windows there need ``--n-samples``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
# ------------------------------------------------------------------ data
#: Measurement noise of the harder set, dB SNR.
HARD_SNR_DB = 10.0


def _simulated(name, quick, progress, cache, n_samples=None, snr_db=HARD_SNR_DB, repetitions=None):
    """The simulated set, cached as a dataset keyed by its configuration (``n_samples``: another record length;
    ``snr_db``: the harder set's measurement noise; ``repetitions``: recordings per class and condition)."""
    from gearpipe.gap import AdditiveNoise, TransmissionPath
    from gearpipe.io import load_dataset, write_dataset
    from gearpipe.simulate import generate_batch, load_config

    config = load_config(None if name == "default" else ROOT / "data" / f"{name}_simulation.json")
    if quick:
        config.update(repetitions=1, n_samples=16384 if name == "hard" else 8192)
        if name == "hard":
            config.update(fault_types=["crack"], severities=[0.0, 0.45, 0.9])
        if name == "correction":
            config["corrections"] = {**config["corrections"], "amounts_um": [0.0, 5.0, 10.0], "lengths_um": [2500.0]}
    if n_samples:
        config["n_samples"] = int(n_samples)
    if repetitions:
        config["repetitions"] = int(repetitions)
    key = hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:12]
    path = cache / f"{name}-sim-{key}"
    if path.is_dir():
        batch = load_dataset(path)
    else:
        batch = generate_batch(config, progress=progress)
        write_dataset(batch, path)
    if name == "hard":
        batch = TransmissionPath(frequency=3000.0, damping=0.05, gain=5.0).apply(batch, random_state=1)
        batch = AdditiveNoise(snr_db=snr_db).apply(batch, random_state=2)
        # fault type x severity as one class code, 0 = healthy (the healthy references look for it)
        kind = batch.meta["fault_type"].astype(str) + "-" + batch.meta["severity"].astype(str)
        codes = {k: i for i, k in enumerate(sorted(set(kind) - {"healthy-0"}), start=1)} | {"healthy-0": 0}
        batch.meta["label"] = kind.map(codes).astype(int)
    elif name == "correction":
        batch.meta["label"] = batch.meta["correction"]  # 0 = no relief, one class per amount x length
    else:
        batch.meta["label"] = batch.meta["severity"]
    return batch


def _gfd_batches(root, channels):
    from gearpipe.io import read_gfd

    for ch in channels:
        batch = read_gfd(root, fs=None, channels=(ch,))
        batch.meta["label"] = batch.meta["severity"]
        yield ch, batch


#: Bumped when feature_table(features='all') gains columns (2: the mesh-harmonic levels; 3: the sideband pattern).
_TABLE_VERSION = 3


def table_settings(window_revs=None, hop_revs=None, level_drift=None):
    """The feature-table settings of a run: :data:`DEFAULT_FEATURES` without the family, with the window.

    ``window_revs``: window length in revolutions (None: the default's);
    ``hop_revs``: the step between window starts (None, or the window
    itself: no overlap, and then the settings, so the cache key, are the
    default's of that window); ``level_drift``: 'keep' or 'remove'
    (None, or the default's: the default's settings). Every setting names
    the cached table.
    """
    from gearpipe._validation import ensure_int
    from gearpipe.features import DEFAULT_FEATURES

    settings = {k: v for k, v in DEFAULT_FEATURES.items() if k != "features"}
    if window_revs is not None:
        settings["window_revs"] = ensure_int("window_revs", window_revs, minimum=1)
    if hop_revs is not None and ensure_int("hop_revs", hop_revs, minimum=1) != settings["window_revs"]:
        settings["hop_revs"] = int(hop_revs)
    if level_drift is not None and level_drift != settings.get("level_drift", "keep"):
        settings["level_drift"] = level_drift
    return settings


def _table_path(name, batch, settings, cache):
    # the table's version joins the key: a table cached before a feature was added lacks its columns
    key = hashlib.sha256(json.dumps({**settings, "table": _TABLE_VERSION}, sort_keys=True).encode()).hexdigest()[:12]
    return cache / f"{name}-{key}-{batch.n_signals}x{batch.n_samples}.parquet"


def _check_windows(name, batch, settings):
    """Raise a ParameterError naming the set when its records are too short for the run's windows."""
    from gearpipe._validation import ParameterError
    from gearpipe.order import angle_windows

    # the signal covering the fewest revolutions is the one a window must fit (tracking all would cost a set's)
    n = batch.signals.shape[-1]
    if batch.speed is not None and batch.fs is not None:
        revs = np.asarray(batch.speed, dtype=float).sum(axis=-1) / batch.fs
    elif "samples_per_rev" in batch.meta.columns:
        revs = n / batch.meta["samples_per_rev"].to_numpy(dtype=float)
    else:
        revs = np.zeros(batch.n_signals)  # no cheap count: check them all
    some = batch.subset([int(np.argmin(revs))]) if np.any(revs > 0) else batch
    try:
        angle_windows(some, settings["window_revs"], hop=settings.get("hop_revs"),
                      samples_per_rev=settings["samples_per_rev"])
    except ParameterError as err:
        raise ParameterError(f"set {name!r}: {err} (--window-revs {settings['window_revs']}; longer simulated "
                             "records: --n-samples)") from None


def _table(name, batch, settings, cache, jobs, progress):
    """Feature table (all families) plus the seven raw statistics of the same windows, cached."""
    from gearpipe.features import feature_table

    path = _table_path(name, batch, settings, cache)
    if path.exists():
        return pd.read_parquet(path)
    table = feature_table(batch, features="all", n_jobs=jobs, progress=progress, raw_statistics=True, **settings)
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    table.to_parquet(tmp)
    tmp.replace(path)
    return table


# ------------------------------------------------------------------ configurations
def configurations(table, default):
    """Name -> (pipeline factory). ``default`` is a dict of make_severity_pipeline keywords."""
    from gearpipe.features import FEATURE_FAMILIES, family_columns
    from gearpipe.models import make_raw_baseline, make_severity_pipeline

    families = {f: family_columns(table, f) for f in FEATURE_FAMILIES}

    def make(**changes):
        kw = {**default, **changes}
        kw["feature_columns"] = families[kw.pop("family")]
        return lambda: make_severity_pipeline(random_state=0, **kw)

    configs = {"default": make()}
    for p in ("nap", "regression", "reference", "none"):
        configs[f"projection {p}"] = make(projection=p)
    for f in FEATURE_FAMILIES:
        configs[f"features {f}"] = make(family=f)
    for c in ("elm", "mlp", "logreg", "rf"):
        configs[f"classifier {c}"] = make(classifier=c, classifier_params=None)
    # the mesh-harmonic levels carry the transmission path, so they are compared through a healthy reference
    configs["features harmonics, projection reference"] = make(family="harmonics", projection="reference")
    # the default of the last version: 'scale_free' before it held the mesh-harmonic levels
    kw = {k: v for k, v in default.items() if k != "family"}
    without = [c for c in families["scale_free"] if c not in families["harmonics"]]
    configs["features scale_free without harmonics"] = (
        lambda: make_severity_pipeline(random_state=0, feature_columns=without, **kw))
    # the per-harmonic sideband ratios beside the default's family, with and without the selection
    pattern = families["scale_free"] + [c for c in families["sideband_pattern"] if c not in families["scale_free"]]
    for sel in ("stable", "none"):
        configs[f"features scale_free + sideband pattern, select {sel}"] = (
            lambda sel=sel: make_severity_pipeline(random_state=0, feature_columns=pattern, **{**kw, "select": sel}))
    configs["conditions appended"] = make(conditions=True)
    configs["select none"] = make(select="none")
    for n in (20, 30):  # the stable selection keeping more of the most stable features
        configs[f"select stable, at least {n}"] = make(min_features=n)
    configs["baseline: logreg on 7 raw statistics"] = make_raw_baseline
    return configs


def tasks(name, table):
    """(task, train rows, test rows, use a healthy reference) of one set."""
    from gearpipe.evaluate import condition_parts, condition_tasks

    if name.startswith("gfd"):
        low = table["load"].astype(float) <= 40
        return [("loads 0-40 -> 50-90", low.to_numpy(), ~low.to_numpy(), True),
                ("loads 50-90 -> 0-40", ~low.to_numpy(), low.to_numpy(), True)]
    conds = sorted(table["condition"].astype(str).unique())
    parts = condition_parts(table)
    # the one-condition tasks start from the middle constant speed at the lowest load
    speeds = sorted({s for s in parts["speed_part"].unique() if "ramp" not in s},
                    key=lambda s: float("".join(c for c in s if c.isdigit() or c == ".")))
    speed = speeds[len(speeds) // 2]
    start = [c for c in conds if c.startswith(speed + "_")][:1]
    out = [(*task, True) for task in condition_tasks(table, single_from=start)]
    # the ceiling: train on one repetition of a condition, test on the other (whole recordings);
    # no healthy reference is set aside there (each class has one test recording)
    if "repetition" in table and table["repetition"].nunique() > 1:
        cond = table["condition"].astype(str).to_numpy()
        first = (table["repetition"] == table["repetition"].min()).to_numpy()
        for c in conds:
            out.append((f"same condition, other repetition: {c}", (cond == c) & first, (cond == c) & ~first, False))
    return out


#: Configurations every run scores (the summary compares them), whatever ``--configs`` says.
ALWAYS_SCORED = ("default", "projection none", "baseline: logreg on 7 raw statistics")


def run_set(name, table, default, *, label="label", seed=0, only=None):
    """Score every configuration (or those named in ``only`` and :data:`ALWAYS_SCORED`) on every task of a set."""
    from gearpipe.evaluate import reference_mask, score_task
    from gearpipe.models import severity_fit_params

    rows = []
    configs = configurations(table, default)
    if only is not None:
        unknown = sorted(set(only) - set(configs))
        if unknown:
            raise SystemExit(f"new_conditions.py: unknown configuration(s) {unknown}; known: {sorted(configs)}")
        configs = {k: v for k, v in configs.items() if k in set(only) | set(ALWAYS_SCORED)}
    for task, train, test, use_reference in tasks(name, table):
        ref = reference_mask(table, test, label=label, random_state=seed) if use_reference else None
        for cname, factory in configs.items():
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    res = score_task(table, train, test, factory, label=label, reference=ref,
                                     fit_params=severity_fit_params)
                    acc, by_recording = res["accuracy"], res["recording_accuracy"]
                except Exception as err:  # a configuration that cannot run on a task is reported, not hidden
                    acc = by_recording = np.nan
                    print(f"  {task} / {cname}: {type(err).__name__}: {str(err)[:160]}")
            rows.append({"set": name, "task": task, "config": cname, "accuracy": acc,
                         "recording_accuracy": by_recording, "seconds": time.perf_counter() - t0})
        print(f"  {name}: {task} done")
    return pd.DataFrame(rows)


def summarise(df, measure="accuracy"):
    df = df.assign(kind=df["task"].str.split(":").str[0])
    g = df.groupby(["set", "kind", "config"])[measure]
    summary = pd.DataFrame({"mean": g.mean(), "min": g.min(), "n": g.size()}).reset_index()
    return summary


#: Targets already met that a default must keep: (set, task kind, lowest accuracy on every task of it).
KEPT_TARGETS = (("default", "speed out", 0.95), ("default", "load out", 0.95), ("gfd a1", "loads", 0.995))


def rank_configurations(df):
    """The README's rule for the default: the best mean over the sets among the configurations that keep the met targets.

    A set's score is the mean over its cross-condition task kinds (the ceiling
    left out); the GFD channels make one set, the mean of the channels. Returns
    a frame, best first, with each set's score, the mean and whether every
    target of :data:`KEPT_TARGETS` holds.
    """
    df = df.assign(kind=df["task"].str.split(":").str[0])
    cross = df[~df["kind"].str.startswith("same condition")]
    per_set = cross.groupby(["set", "kind", "config"])["accuracy"].mean().groupby(["set", "config"]).mean().unstack(0)
    gfd = [c for c in per_set.columns if c.startswith("gfd")]
    if gfd:
        per_set["gfd"] = per_set[gfd].mean(axis=1)
        per_set = per_set.drop(columns=gfd)
    per_set["mean"] = per_set.mean(axis=1)
    keeps = pd.Series(True, index=per_set.index)
    for name, kind, low in KEPT_TARGETS:
        part = df[(df["set"] == name) & df["kind"].str.startswith(kind)]
        if len(part):
            keeps &= part.groupby("config")["accuracy"].min().reindex(per_set.index) >= low
    per_set["keeps targets"] = keeps
    return per_set.sort_values(["keeps targets", "mean"], ascending=False)


def main(argv=None):
    from gearpipe.order import LEVEL_DRIFT

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", default="default,hard,correction,gfd")
    parser.add_argument("--quick", action="store_true", help="small grids (a smoke run)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--data", help="folder holding gfd/ (default: $GEARPIPE_DATA or ../shared/data)")
    parser.add_argument("--channels", default="a1,a2,a3,a4")
    parser.add_argument("--snr-db", type=float, default=HARD_SNR_DB,
                        help=f"measurement noise of the harder set, dB SNR (default: {HARD_SNR_DB:g})")
    parser.add_argument("--n-samples", type=int, help="record length of the simulated sets, in samples "
                        "(default: each set's own; a longer record averages more revolutions)")
    parser.add_argument("--window-revs", type=int, help="window length in input-shaft revolutions "
                        "(default: DEFAULT_FEATURES's; every record must cover it plus one revolution at each end)")
    parser.add_argument("--hop-revs", type=int, help="step between window starts in revolutions (default: the "
                        "window, no overlap); overlapping windows of a recording stay on its side of every split")
    parser.add_argument("--level-drift", choices=LEVEL_DRIFT, help="what the windows do with a level "
                        "drifting along a record (default: DEFAULT_FEATURES's; see gearpipe.order.remove_level_drift)")
    parser.add_argument("--repetitions", type=int, help="recordings per class and condition of the simulated "
                        "sets (default: each set's own; a learning curve in training recordings)")
    parser.add_argument("--configs", help="';'-separated configurations to score besides "
                        f"{', '.join(ALWAYS_SCORED)} (default: all)")
    parser.add_argument("--out", default=str(ROOT / "runs" / "new_conditions.csv"))
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    from gearpipe.models import DEFAULT_SEVERITY
    from gearpipe.features import DEFAULT_FEATURES

    progress = not args.no_progress
    cache = ROOT / "runs" / "cache" / "new_conditions"
    settings = table_settings(args.window_revs, args.hop_revs, args.level_drift)
    default = {**DEFAULT_SEVERITY, "family": DEFAULT_FEATURES["features"]}
    print(f"windows of {settings['window_revs']} revolutions, hop {settings.get('hop_revs', settings['window_revs'])}, "
          f"level drift {settings.get('level_drift', 'keep')}")
    # every set's data first, and its records checked against the window, so that a set too short for the
    # window stops the run before any table is computed (a set left out would keep its targets vacuously)
    sets = []
    for name in args.sets.split(","):
        if name == "gfd":
            import os

            data = Path(args.data or os.environ.get("GEARPIPE_DATA", ROOT.parent / "shared" / "data"))
            if not (data / "gfd").is_dir():
                print(f"gfd: skipped, no recordings under {data / 'gfd'}")
                continue
            sets += [(f"gfd {ch}", f"gfd-{ch}", batch) for ch, batch in _gfd_batches(data / "gfd",
                                                                                      args.channels.split(","))]
        else:
            batch = _simulated(name, args.quick, progress, cache, args.n_samples, args.snr_db, args.repetitions)
            # the noise is added after the cached simulation: its level names the cached table
            noise = f"-snr{args.snr_db:g}" if name == "hard" and args.snr_db != HARD_SNR_DB else ""
            sets.append((name, f"{name}{'-quick' if args.quick else ''}{noise}", batch))
    from gearpipe._validation import ParameterError

    try:
        for label, name, batch in sets:
            if not _table_path(name, batch, settings, cache).exists():
                _check_windows(label, batch, settings)
    except ParameterError as err:  # a clear line, not a traceback
        raise SystemExit(f"new_conditions.py: {err}") from None
    only = None if args.configs is None else [c.strip() for c in args.configs.split(";") if c.strip()]
    frames = []
    for label, name, batch in sets:
        t0 = time.perf_counter()
        table = _table(name, batch, settings, cache, args.jobs, progress)
        t1 = time.perf_counter()
        frames.append(run_set(label, table, default, only=only))
        print(f"{label}: {time.perf_counter() - t0:.0f} s (table {t1 - t0:.0f} s, {len(table)} windows)")
    df = pd.concat(frames, ignore_index=True)
    df = df.assign(window_revs=settings["window_revs"], hop_revs=settings.get("hop_revs", settings["window_revs"]))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out, index=False)
    summary = summarise(df)
    wide = summary.pivot_table(index="config", columns=["set", "kind"], values="mean")
    worst = summary.pivot_table(index="config", columns=["set", "kind"], values="min")
    pd.set_option("display.width", 250)
    print("\nMean accuracy per task kind (chance: 1 / classes)\n")
    print(wide.round(3).to_string())
    print("\nWorst task per kind\n")
    print(worst.round(3).to_string())
    # what predict reports for a measurement: one verdict per recording, the class of most of its windows
    by_recording = summarise(df, "recording_accuracy").pivot_table(index="config", columns=["set", "kind"],
                                                                   values="mean")
    print("\nOne verdict per recording (the class of most windows): mean accuracy per task kind\n")
    print(by_recording.round(3).to_string())
    per_task = df.pivot_table(index=["set", "task"], columns="config", values="accuracy")
    beat = (per_task["default"] > per_task["baseline: logreg on 7 raw statistics"])
    print(f"\nthe default beats the baseline on {int(beat.sum())} of {len(beat)} tasks"
          + ("" if beat.all() else f"; not on: {list(per_task.index[~beat])}"))
    print("\nThe rule for the default: the best mean over the sets among the configurations that keep "
          f"the met targets {KEPT_TARGETS}\n")
    print(rank_configurations(df).round(3).to_string())
    loss = (per_task["projection none"] - per_task["default"]).max()
    print(f"largest loss of the default against no projection on any task: {100 * loss:.1f} points")
    print(f"\nper-task results: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
