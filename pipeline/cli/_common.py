"""Options and input handling shared by the learning sub-commands."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from .._validation import ParameterError

FEATURE_METHODS = ("emd", "eemd", "ceemdan", "lmd", "wpt")


def int_at_least(minimum, what=None):
    """An argparse type: an integer >= ``minimum`` (``what`` names it in the message)."""
    what = what or f"an integer >= {minimum}"

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


#: An argparse type: an integer >= 1.
positive_int = int_at_least(1, "a positive integer")
#: An argparse type: an integer >= 0.
non_negative_int = int_at_least(0)


def add_window_args(p):
    """Windows and feature families, shared by ``features`` and the learning commands."""
    from ..features import DEFAULT_FEATURES, FEATURE_FAMILIES, DECOMPOSE_INPUTS
    from ..order import LEVEL_DRIFT

    d = DEFAULT_FEATURES
    p.add_argument("--features", default=None, choices=FEATURE_FAMILIES,
                   help="feature family: the paper's 20 decomposition features, the gear condition indicators of "
                   "the time-synchronous average, their mean sideband ratios alone, the sideband ratios of each "
                   "mesh harmonic (sideband_pattern), the mesh-harmonic levels alone (harmonics), all of them, or "
                   "all but the sideband pattern without the features that grow with the signal's level "
                   "(scale_free) "
                   f"(default: {d['features']} with windows in revolutions, paper with --window)")
    p.add_argument("--window-revs", type=positive_int, metavar="R",
                   help=f"windows of R input-shaft revolutions after order tracking (default: {d['window_revs']} "
                   "unless --window is given)")
    p.add_argument("--hop-revs", type=positive_int, metavar="R", help="hop in revolutions (default: --window-revs)")
    p.add_argument("--window", type=int, metavar="N",
                   help="windows of N samples in time instead (paper features only; 0 = whole signals)")
    p.add_argument("--hop", type=positive_int, metavar="N", help="hop in samples (default: --window)")
    p.add_argument("--samples-per-rev", type=positive_int, default=d["samples_per_rev"], metavar="S",
                   help=f"angle-domain samples per revolution (default: {d['samples_per_rev']})")
    p.add_argument("--gear-teeth", type=positive_int, metavar="Z",
                   help="teeth of the input-shaft gear (default: meta z1 or the simulator's configuration)")
    p.add_argument("--decompose-input", default="signal", choices=DECOMPOSE_INPUTS,
                   help="what the paper features decompose: the window, or its TSA residual/difference signal")
    p.add_argument("--level-drift", default="keep", choices=LEVEL_DRIFT,
                   help="windows in revolutions: 'remove' divides each record by its RMS over the surrounding "
                   "revolution before cutting it, so a run-up's rising level does not read as shaft sidebands "
                   "(default: keep)")


def window_settings(args, method=None, seed=None):
    """The keyword arguments of :func:`gearpipe.features.feature_table` from the window options."""
    from ..features import DEFAULT_FEATURES

    if args.window is not None and args.window < 0:
        raise ParameterError(f"--window must be a positive number of samples or 0 (whole signals), got {args.window}.")
    revs = args.window_revs if args.window is None and args.window_revs is not None else None
    if args.window is None and args.window_revs is None:
        revs = DEFAULT_FEATURES["window_revs"]
    if args.window is not None and args.window_revs is not None:
        raise ParameterError("Give --window (samples) or --window-revs (revolutions), not both.")
    features = args.features or ("paper" if args.window is not None else DEFAULT_FEATURES["features"])
    return {"features": features, "method": method or getattr(args, "method", "emd"),
            "n_components": getattr(args, "n_components", 4), "random_state": seed if seed is not None else args.seed,
            "window": args.window or None, "hop": args.hop, "window_revs": revs, "hop_revs": args.hop_revs,
            "samples_per_rev": args.samples_per_rev, "gear_teeth": args.gear_teeth,
            "decompose_input": args.decompose_input, "level_drift": args.level_drift}


def add_input_args(p):
    p.add_argument("data", help="a feature table (.parquet/.csv from 'gearpipe features') or a dataset directory")
    p.add_argument("--method", default="emd", choices=FEATURE_METHODS,
                   help="decomposition of the paper features when DATA is a dataset (default: emd)")
    add_window_args(p)
    p.add_argument("--channel", help="channel name or index of a multichannel dataset")
    p.add_argument("--jobs", type=int, default=2, help="worker processes for feature extraction (default: 2)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    add_allow_constant(p)


def add_allow_constant(p):
    p.add_argument("--allow-constant", action="store_true",
                   help="keep constant or near-zero windows (a dead sensor) instead of refusing them")


def add_label_arg(p):
    p.add_argument("--label", default="severity", metavar="COLUMN[,COLUMN...]",
                   help="the class column of the metadata, or several joined into one class "
                        "(e.g. fault_type,severity; default: severity)")


def add_model_args(p):
    from ..models import DEFAULT_SEVERITY, PROJECTIONS

    d = DEFAULT_SEVERITY
    p.add_argument("--model", default=d["classifier"], choices=("elm", "mlp", "logreg", "svm", "rf"),
                   help=f"classifier (default: {d['classifier']}, the winner of benchmarks/new_conditions.py)")
    p.add_argument("--projection", default=d["projection"], choices=PROJECTIONS,
                   help="working-condition correction: nuisance-attribute projection, linear regression on speed "
                   "and load, healthy reference windows per condition (a 'reference' column), or none "
                   f"(default: {d['projection']})")
    p.add_argument("--no-projection", action="store_true", help="the same as --projection none")
    p.add_argument("--select", default=d["select"], choices=("none", "stable"),
                   help="'stable' keeps the features that the training recordings of one class (other conditions, "
                   f"other repetitions) move less than {d['max_condition_ratio']} times their class differences "
                   f"(at least {d['min_features']}); 'none' keeps every feature (default: {d['select']})")
    cond = p.add_mutually_exclusive_group()
    cond.add_argument("--conditions", dest="conditions", action="store_true", default=d["conditions"],
                      help="append speed and load (scaled by a physical range) as features"
                      + (" (default)" if d["conditions"] else ""))
    cond.add_argument("--no-conditions", dest="conditions", action="store_false",
                      help="do not append speed and load" + ("" if d["conditions"] else " (default)"))


def projection_of(args):
    return "none" if args.no_projection else args.projection


def add_tracking_args(p):
    p.add_argument("--tracking-uri", help="MLflow tracking URI (default: sqlite:///mlflow.db in the working directory)")
    p.add_argument("--experiment", default="gearpipe", help="MLflow experiment (default: gearpipe)")


def tracker(args):
    from ..tracking import Tracker

    return Tracker(args.tracking_uri, args.experiment)


class Input:
    """The DATA of a learning command, opened cheaply: its metadata now, its features on demand.

    ``meta`` has the columns and values of the feature table to come (for a
    dataset, its signal metadata), so options are checked before any
    feature is extracted.
    """

    def __init__(self, args, data=None):
        from ..features import feature_columns, feature_settings
        from ..io import load_dataset, read_table
        from ..io._validate import check_live_signals, validate_table

        self.args = args
        self.path = Path(args.data if data is None else data)
        if self.path.is_dir():
            self.batch = load_dataset(self.path)
            self.table = None
            self.meta = self.batch.meta
            self.settings = window_settings(args)
            window = self.settings["window"]
            if window and window > self.batch.n_samples:
                raise ParameterError(f"--window {window} is longer than the signals of {self.path} "
                                     f"({self.batch.n_samples} samples); give a shorter one, or 0 for whole signals.")
            _check_table(self.meta, self.path, args)
            check_live_signals(self.batch.signals, str(self.path),
                               allow_constant=getattr(args, "allow_constant", False), ids=self.meta["signal_id"])
        else:
            self.batch = None
            table = read_table(self.path)
            self.table = validate_table(table, str(self.path), features=feature_columns(table))
            _check_table(self.table, self.path, args)
            self.meta = self.table
            self.settings = feature_settings(self.table)
            if args.window is not None and (args.window or None) != self.settings["window"]:
                raise ParameterError(
                    f"--window {args.window}: the feature table {self.path} was made from "
                    + (f"windows of {self.settings['window']} samples" if self.settings["window"]
                       else "other windows (or does not record them)")
                    + "; drop --window, or pass the dataset directory to cut other windows.")

    def load(self):
        """(table, info, data hash, feature settings): features extracted now if DATA is a dataset."""
        from ..features import feature_table
        from ..tracking import dataset_hash

        args = self.args
        if self.batch is not None:
            table = feature_table(self.batch, n_jobs=args.jobs, progress=not args.no_progress, channel=args.channel,
                                  **self.settings)
            recorded = table.attrs["features"]
            info = {"data": str(self.path), "data_kind": "dataset",
                    **{k: v for k, v in recorded.items() if v is not None and k != "feature_names"}}
            return table, info, dataset_hash(self.path), recorded
        info = {"data": str(self.path), "data_kind": "feature_table",
                **{k: v for k, v in self.settings.items()
                   if v is not None and k not in ("feature_names", "decomposition")}}
        return self.table, info, _file_hash(self.path), self.settings


def load_features(args):
    """The feature table of ``args.data``, extracting features first if it is a dataset.

    Returns the table, a dict describing its provenance (for logging), the
    data hash, and the whole feature-settings dict (``attrs['features']``, which
    :func:`gearpipe.features.features_from_settings` repeats).
    """
    return Input(args).load()


def _check_table(table, path, args):
    """The table-level rules every learning command shares: the --by column exists, two classes at least."""
    from ..io._validate import check_column, check_labels

    if getattr(args, "by", None) is not None:
        check_column(table, args.by, "--by", path)
    check_labels(table["severity"], str(path), what=f"'{getattr(args, 'command', 'train')}'")


def _file_hash(path):
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def check_columns(meta, **options):
    """Raise ParameterError unless each option's column is in ``meta``; ``options`` maps '--by' style names."""
    from .._validation import check_option

    for option, column in options.items():
        if column is not None and column not in meta.columns:
            check_option(f"--{option.replace('_', '-')} (a column of the data)", column, list(meta.columns))


def label_columns(meta, text):
    """The columns of ``--label`` (comma-separated), checked against ``meta``."""
    cols = parse_list(text) or []
    if not cols:
        raise ParameterError("--label names no column; give one, e.g. severity, or several: fault_type,severity.")
    for c in cols:
        check_columns(meta, label=c)
    return cols


def add_label(table, text):
    """The name of the class column of ``--label`` in ``table``; several columns are joined into a new one.

    Several columns ``a,b`` become the column ``'a+b'`` with values ``'<a>/<b>'``.
    """
    cols = label_columns(table, text)
    if len(cols) == 1:
        return cols[0]
    name = "+".join(cols)
    table[name] = table[cols].astype(str).agg("/".join, axis=1)
    return name


def condition_values(meta, column, text, option):
    """The values of ``column`` named in ``text`` (comma-separated), in the column's own type.

    The one parser of condition values for every command: numeric columns
    match by number (``0`` is ``0.0``), others by text. Raises
    ParameterError naming the option, the unknown values and the values present.
    """
    values = parse_list(text)
    if values is None:
        return None
    if not values:
        raise ParameterError(f"{option} {text!r} names no value.")
    check_columns(meta, **{"by": column})
    col = meta[column]
    present = pd.unique(col.dropna()).tolist()
    out, unknown = [], []
    numeric = pd.api.types.is_numeric_dtype(col)
    for v in values:
        if numeric:
            try:
                num = float(v)
            except ValueError:
                unknown.append(v)
                continue
            match = [p for p in present if np.isclose(float(p), num)]
        else:
            match = [p for p in present if str(p) == v]
        if match:
            out.append(match[0])
        else:
            unknown.append(v)
    if unknown:
        shown = ", ".join(f"{p:g}" if numeric else str(p) for p in sorted(present))
        raise ParameterError(f"{option}: value(s) {unknown} of {column!r} are not in the data; it has {shown}.")
    return out


def check_output_file(path, option, suffixes=None):
    """Fail before the work if ``path`` cannot be written: missing folder or wrong extension."""
    if path is None:
        return None
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise ParameterError(f"{option} {str(path)!r}: expected a file ending in {', '.join(suffixes)}.")
    if path.is_dir():
        raise ParameterError(f"{option} {str(path)!r} is a directory; give a file name.")
    if not path.parent.is_dir() and str(path.parent) not in ("", "."):
        raise ParameterError(f"{option} {str(path)!r}: the folder {str(path.parent)!r} does not exist.")
    return path


def parse_list(text, kind=str):
    if text is None:
        return None
    try:
        return [kind(v.strip()) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(f"Expected a comma-separated list of {kind.__name__}, got {text!r}.") from None


def filter_rows(table, column, values, what):
    """Rows of ``table`` whose ``column`` is among ``values`` (already parsed by :func:`condition_values`)."""
    return table[table[column].isin(values)]
