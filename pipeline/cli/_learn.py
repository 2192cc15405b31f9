"""``gearpipe train``, ``evaluate``, ``transfer`` and ``predict``: the learning half, tracked in MLflow."""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from .._validation import ParameterError
from ..io._validate import check_labels
from ._common import (
    add_allow_constant,
    Input,
    add_input_args,
    add_label,
    add_label_arg,
    add_model_args,
    add_tracking_args,
    add_window_args,
    check_columns,
    check_output_file,
    condition_values,
    filter_rows,
    label_columns,
    parse_list,
    positive_int,
    projection_of,
    tracker,
)

_TRACKING_NOTE = """\
Every run is logged to MLflow: parameters, metrics, figures, tables and (train)
the fitted pipeline as a model that mlflow.pyfunc.load_model loads. The default
store is sqlite:///mlflow.db in the working directory; browse it with
  .venv/bin/mlflow ui --backend-store-uri sqlite:///mlflow.db
A run that fails ends FAILED."""


def _pipeline_factory(args):
    from ..models import make_severity_pipeline

    return lambda: make_severity_pipeline(args.model, projection=projection_of(args), conditions=args.conditions,
                                          select=args.select, random_state=args.seed)


def _model_params(args):
    return {"model": args.model, "projection": projection_of(args), "conditions": args.conditions,
            "select": args.select, "seed": args.seed}


def _log_params(params):
    import mlflow

    from ..tracking import flatten_params

    mlflow.log_params(flatten_params(params))


def _log_evaluation(tr, prefix, result, label):
    """Log metrics, per-condition accuracy and the confusion-matrix figure of an evaluation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..evaluate import plot_confusion_matrix

    tr.log_metrics({f"{prefix}accuracy": result["accuracy"], f"{prefix}macro_f1": result["macro_f1"]})
    per = result.get("per_condition")
    if per is not None and len(per):
        tr.log_table(per.reset_index(), f"{prefix}accuracy_per_condition.csv")
    tr.log_table(result["confusion_matrix"].reset_index(), f"{prefix}confusion_matrix.csv")
    fig = plot_confusion_matrix(result["confusion_matrix"])
    fig = getattr(fig, "figure", fig)
    fig.suptitle(f"{label}: accuracy {result['accuracy']:.3f}")
    tr.log_figure(fig, f"{prefix}confusion_matrix.png")
    plt.close(fig)


# --- train ----------------------------------------------------------------------

def add_train(sub):
    p = sub.add_parser("train", help="train a severity classifier on a feature table or dataset",
                       description="Fit the severity pipeline (scaled features, working-condition projection, "
                       "appended condition, classifier), report accuracy cross-validated by recording, and log "
                       "the fitted pipeline to MLflow.",
                       epilog=_TRACKING_NOTE, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input_args(p)
    add_model_args(p)
    add_label_arg(p)
    p.add_argument("--train-conditions", help="comma-separated values of --by to train on (default: all)")
    p.add_argument("--by", default="condition", help="condition column (default: condition)")
    p.add_argument("--cv", type=int, default=5, help="folds, grouped by recording (default: 5)")
    p.add_argument("--register", metavar="NAME", help="also register the model under NAME in the model registry")
    p.add_argument("--alias", default="current", help="alias of the registered version (default: current)")
    add_tracking_args(p)
    p.set_defaults(func=run_train)


def _log_training_table(table, source, label):
    """The training table as the run's input dataset (MLflow's Datasets), with its digest."""
    import mlflow

    ds = mlflow.data.from_pandas(table, source=str(source), name=Path(source).name, targets=label)
    mlflow.log_input(ds, context="training")


def run_train(args):
    from ..evaluate import cross_validate_by_recording
    from ..transfer import fit_pipeline
    from ..tracking import log_severity_model

    tr = tracker(args)
    tr.client()
    inp = Input(args)  # everything cheap is checked before the features are extracted
    label_columns(inp.meta, args.label)
    check_columns(inp.meta, by=args.by)
    train_values = condition_values(inp.meta, args.by, args.train_conditions, "--train-conditions")
    if args.register is not None and not args.register.strip():
        raise ParameterError("--register needs a model name, e.g. --register gear-severity.")
    table, info, h, feat_cfg = inp.load()
    label = add_label(table, args.label)
    if train_values:
        table = filter_rows(table, args.by, train_values, "--train-conditions")
        check_labels(table[label], f"{args.data} with --train-conditions {args.train_conditions}")
    table = table.reset_index(drop=True)
    make = _pipeline_factory(args)
    y = table[label].to_numpy()
    groups = table["recording_id"].astype(str).to_numpy()
    with tr.run("train", params={**info, **_model_params(args), "cv": args.cv, "label": label},
                tags={"gearpipe.dataset_hash": h, "gearpipe.command": "train"}) as run:
        # a fold whose training part lacks a test class is flagged, not scored as 0
        cv = cross_validate_by_recording(table, make, n_splits=args.cv, label=label, by=args.by,
                                         random_state=args.seed)
        tr.log_metrics({"cv_folds": cv["n_splits"], "cv_scored_fraction": cv["n_scored"] / cv["n_rows"]})
        if cv["overall"] is not None:
            _log_evaluation(tr, "cv_", cv["overall"], "cross-validated by recording")
        pipe = fit_pipeline(make(), table, label=label)
        tr.log_metrics({"train_accuracy": float(np.mean(pipe.predict(table) == y))})
        feats = pipe.named_steps["features"]
        tr.log_pickle(feats.feature_scaler_, "feature_scaler.pkl")
        if hasattr(feats.projection_, "projection_"):
            tr.log_array(feats.projection_.projection_, "projection_matrix.npy")
        _log_training_table(table, inp.path, label)
        required = list(feats.feature_columns_) + list(feats.condition_columns_)
        uri = log_severity_model(pipe, feat_cfg, required, name=f"severity-{args.model}", label=label,
                                 example_table=table, register=args.register, alias=args.alias)
    print(f"run {run.info.run_id} (experiment {args.experiment!r}, store {tr.uri})")
    print(f"model {uri}")
    window = (f"windows of {feat_cfg['window_revs']} revolutions" if feat_cfg.get("window_revs")
              else f"windows of {feat_cfg['window']}" if feat_cfg.get("window") else "signals")
    print(f"{len(table)} {window}, {len(np.unique(groups))} recordings, "
          f"classes of {label!r}: {sorted(np.unique(y).tolist())}")
    print(cv["summary"])
    return 0


# --- evaluate -------------------------------------------------------------------

def add_evaluate(sub):
    p = sub.add_parser("evaluate", help="evaluate on new operating conditions (or sim -> real)",
                       description="Evaluation protocols, always split by recording or condition: leave one "
                       "condition out (loco), train on some conditions and test on others (split), or train on "
                       "simulation and test on recordings (sim2real, with --real).",
                       epilog=_TRACKING_NOTE, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input_args(p)
    add_model_args(p)
    add_label_arg(p)
    p.add_argument("--protocol", default="loco", choices=("loco", "split", "sim2real"))
    p.add_argument("--by", default="condition", help="condition column: condition, speed_hz or load (default: condition)")
    p.add_argument("--train-conditions", help="split: values of --by to train on")
    p.add_argument("--test-conditions", help="split: values of --by to test on")
    p.add_argument("--real", help="sim2real: the recorded feature table or dataset")
    add_tracking_args(p)
    p.set_defaults(func=run_evaluate)


def run_evaluate(args):
    from ..evaluate import leave_one_condition_out_eval, sim_to_real_eval, train_test_by_condition

    tr = tracker(args)
    tr.client()
    inp = Input(args)  # everything cheap is checked before the features are extracted
    label_columns(inp.meta, args.label)
    check_columns(inp.meta, by=args.by)
    train = test = real_inp = None
    if args.protocol == "split":
        for option, text in (("--train-conditions", args.train_conditions), ("--test-conditions", args.test_conditions)):
            if not text:
                raise ParameterError(f"--protocol split needs {option}.")
        train = condition_values(inp.meta, args.by, args.train_conditions, "--train-conditions")
        test = condition_values(inp.meta, args.by, args.test_conditions, "--test-conditions")
    elif args.protocol == "sim2real":
        if not args.real:
            raise ParameterError("--protocol sim2real needs --real (the recorded feature table or dataset).")
        real_inp = Input(args, data=args.real)
        label_columns(real_inp.meta, args.label)
        check_columns(real_inp.meta, by=args.by)
    table, info, h, _ = inp.load()
    label = add_label(table, args.label)
    make = _pipeline_factory(args)
    params = {**info, **_model_params(args), "protocol": args.protocol, "by": args.by, "label": label}
    with tr.run(f"evaluate-{args.protocol}", params=params,
                tags={"gearpipe.dataset_hash": h, "gearpipe.command": "evaluate"}) as run:
        if args.protocol == "loco":
            res = leave_one_condition_out_eval(table, make, by=args.by, label=label)
            for _, fold in res["folds"].iterrows():
                with tr.run(f"held-out {fold['held_out']}", nested=True,
                            params={"held_out": str(fold["held_out"])}):
                    tr.log_metrics({"accuracy": fold["accuracy"], "macro_f1": fold["macro_f1"],
                                    "n_test": fold["n_test"]})
            tr.log_table(res["folds"], "folds.csv")
            tr.log_metrics({"mean_accuracy": res["mean_accuracy"], "std_accuracy": res["std_accuracy"]})
            overall = res["overall"]
            print(res["folds"][["held_out", "n_train", "n_test", "accuracy", "macro_f1"]].to_string(index=False))
            print(f"mean accuracy over held-out conditions {res['mean_accuracy']:.3f} ± {res['std_accuracy']:.3f}")
        elif args.protocol == "split":
            res = train_test_by_condition(table, train, test, make, by=args.by, label=label)
            overall = res
            print(f"train {train} -> test {test}: accuracy {res['accuracy']:.3f}, macro-F1 {res['macro_f1']:.3f}")
        else:
            real, _, h_real, _ = real_inp.load()
            add_label(real, args.label)
            _log_params({"real_data": args.real, "real_dataset_hash": h_real})
            res = sim_to_real_eval(table, real, make, by=args.by, label=label)
            overall = res
            print(f"train on simulation -> test on recordings: accuracy {res['accuracy']:.3f}, "
                  f"macro-F1 {res['macro_f1']:.3f}")
        _log_evaluation(tr, "", overall, f"evaluate {args.protocol}")
    print(f"run {run.info.run_id} (store {tr.uri})")
    return 0


# --- transfer -------------------------------------------------------------------

def _filter(meta, text, option):
    """'col=val,col2=val2' -> {column: [value]} with each value in its column's type (checked against ``meta``)."""
    if not text:
        return None
    out = {}
    for item in text.split(","):
        if "=" not in item:
            raise ParameterError(f"{option}: expected COLUMN=VALUE pairs separated by commas, got {item!r}.")
        k, v = (part.strip() for part in item.split("=", 1))
        check_columns(meta, **{option.lstrip("-"): k})
        out.setdefault(k, []).extend(condition_values(meta, k, v, option))
    return out


def add_transfer(sub):
    p = sub.add_parser("transfer", help="accuracy against k labelled target samples per class",
                       description="Train on the source rows, adapt with k labelled target samples per class "
                       "(k in --ks), test on the other target recordings; report accuracy against k as mean ± "
                       "std over seeds and target conditions, with a plot. Default: leave one condition out, "
                       "every condition in turn. ks larger than the target can serve are dropped with a warning.",
                       epilog=_TRACKING_NOTE, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input_args(p)
    add_model_args(p)
    add_label_arg(p)
    p.add_argument("--source", help="filter of the source rows, e.g. domain=sim (default: all but the target)")
    p.add_argument("--target", help="filter of the target rows, e.g. domain=real (default: all)")
    p.add_argument("--by", default="condition", help="condition column (default: condition)")
    p.add_argument("--target-conditions", help="values of --by that are targets (default: see description)")
    p.add_argument("--target-split", default="recording", choices=("recording", "within-recording"),
                   help="recording: adaptation and test windows from different recordings (default); "
                        "within-recording: looser, for one recording per class and condition: each target "
                        "recording split in time, adaptation windows first, a gap of --gap windows, test after")
    p.add_argument("--gap", type=int, default=1, help="within-recording: windows left out between (default: 1)")
    p.add_argument("--ks", default="0,1,5,10,20", help="labelled target samples per class (default: 0,1,5,10,20)")
    p.add_argument("--methods", help="adaptation methods (default: all that fit the model)")
    p.add_argument("--seeds", default="0,1,2", help="seeds (default: 0,1,2)")
    p.add_argument("--plot", help="also save the accuracy-against-k figure to this PNG file")
    add_tracking_args(p)
    p.set_defaults(func=run_transfer)


def _int_list(text, option, minimum=0):
    values = parse_list(text, int) if text else None
    if not values:
        raise ParameterError(f"{option} {text!r}: give comma-separated integers, e.g. 0,1,5.")
    bad = [v for v in values if v < minimum]
    if bad or len(set(values)) != len(values):
        raise ParameterError(f"{option} {text!r}: values must be distinct integers >= {minimum}.")
    return values


def run_transfer(args):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..transfer import plot_transfer_curve, summarise_curve, transfer_curve
    from ..transfer._curve import _check_methods

    tr = tracker(args)
    tr.client()
    # every option is checked before the features are extracted
    inp = Input(args)
    label_columns(inp.meta, args.label)
    check_columns(inp.meta, by=args.by)
    ks = _int_list(args.ks, "--ks")
    seeds = _int_list(args.seeds, "--seeds")
    if args.gap < 0:
        raise ParameterError(f"--gap must be >= 0, got {args.gap}.")
    methods = parse_list(args.methods)
    _check_methods(methods, args.model)
    targets = condition_values(inp.meta, args.by, args.target_conditions, "--target-conditions")
    source, target = _filter(inp.meta, args.source, "--source"), _filter(inp.meta, args.target, "--target")
    check_output_file(args.plot, "--plot", (".png",))
    table, info, h, _ = inp.load()
    label = add_label(table, args.label)
    params = {**info, **_model_params(args), "ks": ks, "seeds": seeds, "source": args.source, "target": args.target,
              "by": args.by, "methods": args.methods, "label": label, "target_split": args.target_split}
    with tr.run("transfer", params=params, tags={"gearpipe.dataset_hash": h, "gearpipe.command": "transfer"}) as run:
        curve = transfer_curve(table, source=source, target=target, ks=ks, methods=methods, classifier=args.model,
                               seeds=seeds, target_conditions=targets, by=args.by, label=label,
                               progress=not args.no_progress, split=args.target_split, gap=args.gap,
                               pipeline_params={"projection": projection_of(args),
                                                "conditions": args.conditions, "select": args.select})
        if curve.attrs.get("dropped_ks"):
            _log_params({"dropped_ks": curve.attrs["dropped_ks"]})
        summary = summarise_curve(curve)
        for method, rows in summary.groupby("method", sort=False):
            with tr.run(f"method {method}", nested=True, params={"method": method}):
                for _, r in rows.iterrows():
                    tr.log_metrics({"accuracy_mean": r["accuracy_mean"], "accuracy_std": r["accuracy_std"]},
                                   step=int(r["k"]))
        tr.log_table(curve, "transfer_curve.csv")
        tr.log_table(summary, "transfer_summary.csv")
        fig = plot_transfer_curve(summary)
        fig = getattr(fig, "figure", fig)
        tr.log_figure(fig, "accuracy_vs_k.png")
        if args.plot:
            fig.savefig(args.plot, dpi=110)
        plt.close(fig)
    print(format_summary(summary))
    print(f"run {run.info.run_id} (store {tr.uri})")
    return 0


def format_summary(summary):
    """Accuracy against k, one row per method: 'mean ± std' per k."""
    cells = summary.assign(cell=[f"{m:.3f} ± {s:.3f}" if np.isfinite(s) else f"{m:.3f}"
                                 for m, s in zip(summary["accuracy_mean"], summary["accuracy_std"])])
    table = cells.pivot(index="method", columns="k", values="cell")
    table = table.reindex(summary["method"].drop_duplicates())
    table.columns = [f"k={k}" for k in table.columns]
    return "accuracy on the target (mean ± std over seeds and target conditions)\n" + table.to_string()


# --- predict --------------------------------------------------------------------

def add_predict(sub):
    p = sub.add_parser("predict", help="severity per window of a recording, from a logged model",
                       description="Read a recording (CSV, MAT, NPY/NPZ, WAV, Parquet), cut it into the windows "
                       "the model was trained on, extract features with the model's settings, and print the "
                       "predicted class (or, with --proba, the class probabilities) per window.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recording", help="the recording file")
    p.add_argument("--model-uri", required=True,
                   help="models:/<id>, models:/<name>@<alias> or runs:/<run_id>/<name> (printed by train)")
    p.add_argument("--column", help="column or channel of the recording (name or index)")
    p.add_argument("--variable", help="MATLAB variable (name, glob or re:pattern)")
    p.add_argument("--fs", type=float, help="sampling rate in Hz, if the file does not carry it")
    p.add_argument("--window", type=positive_int, help="window length in samples, for a model trained on windows in samples "
                   "(default: the model's; a different value is refused)")
    p.add_argument("--hop", type=positive_int, help="hop in samples (default: the window length)")
    speed = p.add_mutually_exclusive_group(required=True)
    speed.add_argument("--speed", type=float, help="input-shaft speed in Hz of the recording (constant)")
    speed.add_argument("--speed-column", metavar="COLUMN",
                       help="column or channel of the recording that holds the input-shaft speed in Hz at every "
                       "sample (a run-up, a coast-down): the windows follow the shaft angle it gives (for a model "
                       "trained on windows in revolutions)")
    p.add_argument("--load", type=float, required=True, help="load of the recording, in the training data's unit")
    add_label_arg(p)
    p.set_defaults(label=None)
    p.add_argument("--proba", action="store_true", help="print the class probabilities per window too")
    p.add_argument("--out", help="also write the table to this CSV or Parquet file")
    add_allow_constant(p)
    add_tracking_args(p)
    p.set_defaults(func=run_predict)


def run_predict(args):
    from .._validation import check_range
    from ..evaluate import recording_verdicts
    from ..features import features_from_settings
    from ..io import read_signal, write_table
    from ..io._tables import check_table_target
    from ..io._validate import check_live_signals
    from ..tracking import model_settings, signal_batch
    from ..tracking._model import _settings

    if args.speed is not None:
        check_range("--speed", args.speed, 0, None, low_inclusive=False, unit="Hz")
    check_range("--load", args.load, 0, None)
    if args.out:
        check_table_target(args.out, overwrite=True)  # before the work, not after printing the results
    tr = tracker(args)
    model = tr.load_model(args.model_uri)
    stored = model_settings(model)
    label = stored.get("label", "severity")
    if args.label is not None and args.label != label:
        raise ParameterError(f"--label {args.label!r}: the model {args.model_uri} predicts {label!r}; "
                             "drop --label, or train a model of that label.")
    settings = dict(_settings(stored.get("features") or model.unwrap_python_model().feature_config))
    column = args.column
    if column is not None and column.lstrip("-").isdigit():
        column = int(column)
    data, fs, names = read_signal(args.recording, column=column, variable=args.variable, fs=args.fs)
    x = np.asarray(data, dtype=float)
    if x.ndim == 2:
        if x.shape[0] != 1:
            raise ParameterError(f"{args.recording} has {x.shape[0]} channels {names}; choose one with --column.")
        x = x[0]
    profile = _speed_profile(args, x.size, fs, settings) if args.speed_column is not None else None
    if settings.get("window_revs"):
        if args.window:
            raise ParameterError(f"The model cuts windows of {settings['window_revs']} revolutions; --window "
                                 f"{args.window} (samples) does not apply to it.")
        if not fs:
            raise ParameterError(f"The model cuts windows in shaft revolutions: give the sampling rate of "
                                 f"{args.recording} with --fs.")
    else:
        trained = settings.get("window") or settings.get("n_times")
        if args.window and trained and args.window != trained:
            raise ParameterError(f"--window {args.window}: the model {args.model_uri} was trained on windows of "
                                 f"{trained} samples; its features are not comparable on other windows. Drop --window.")
        settings["window"] = args.window or trained or 1024
        settings["hop"] = args.hop or settings.get("hop") or settings["window"]
        if x.size < settings["window"]:
            raise ParameterError(f"{args.recording}: {x.size} samples, shorter than one window of {settings['window']}.")
    settings["channel"] = None  # the recording's channel is chosen by --column
    check_live_signals(x[None], args.recording, allow_constant=args.allow_constant, ids=["the recording"])
    nominal = args.speed if profile is None else float(profile.mean())
    frame = pd.DataFrame({"signal": [x], "speed_hz": nominal, "load": args.load})
    if fs:
        frame["fs"] = fs
    batch = signal_batch(frame)
    if profile is not None:
        batch = dataclasses.replace(batch, speed=profile[None].astype(np.float32))  # validated again
        settings["speed_source"] = "speed"
    features = features_from_settings(batch, settings)
    where = "start_rev" if "start_rev" in features.columns else "start_sample"
    start = features[where].to_numpy() if where in features.columns else np.zeros(len(features), int)
    out = pd.DataFrame({"window": np.arange(len(features)), where: start})
    if fs and where == "start_sample":
        out["start_s"] = start / fs
    elif where == "start_rev" and profile is None:
        out["start_s"] = start / args.speed
    elif where == "start_rev":  # the time at which the shaft angle reaches each window's start
        revs = np.concatenate([[0.0], np.cumsum((profile[1:] + profile[:-1]) / 2) / fs])
        out["start_s"] = np.interp(start, revs, np.arange(profile.size) / fs)
    out[label] = model.predict(features)
    if args.proba:
        proba = model.predict(features, params={"proba": True})
        for c in proba.columns:
            out[f"p_{c}"] = proba[c].to_numpy()
    print(out.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    counts = out[label].value_counts().sort_index()
    print(f"windows per {label}: " + ", ".join(f"{k}: {v}" for k, v in counts.items()))
    # one verdict for the measurement, as a monitoring report gives it: the class of most windows
    whole = recording_verdicts(out[label].to_numpy(), np.zeros(len(out), int)).iloc[0]
    verdict = whole["verdict"]
    line = f"the recording as a whole: {label} {verdict} ({whole['n_votes']} of {len(out)} windows"
    if args.proba:
        mean = out[[f"p_{c}" for c in proba.columns]].mean()
        line += f"; mean probability {mean[f'p_{verdict}']:.2f}"
    print(line + ")")
    if args.out:
        write_table(out, args.out, overwrite=True)
    return 0


def _speed_profile(args, n, fs, settings):
    """The recording's per-sample speed column (Hz), checked against the signal and the model."""
    from .._validation import DataFormatError
    from ..io import read_signal

    column = int(args.speed_column) if args.speed_column.lstrip("-").isdigit() else args.speed_column
    if not settings.get("window_revs"):
        raise ParameterError(f"--speed-column: the model cuts windows of samples, not revolutions; a speed "
                             "profile does not apply to it. Give its constant speed with --speed.")
    if not fs:
        raise ParameterError(f"--speed-column needs the sampling rate of {args.recording}: give --fs.")
    speed, _, _ = read_signal(args.recording, column=column, variable=args.variable, fs=fs)
    speed = np.asarray(speed, dtype=float)
    if speed.shape != (n,):
        raise DataFormatError(f"--speed-column {args.speed_column!r}: {speed.shape} values for a signal of {n} samples.")
    if not np.all(np.isfinite(speed)) or speed.min() <= 0:
        raise DataFormatError(f"--speed-column {args.speed_column!r} must hold positive speeds in Hz at every sample; "
                              f"it holds values from {np.nanmin(speed):g} to {np.nanmax(speed):g}"
                              f"{' and NaN' if np.isnan(speed).any() else ''}.")
    return speed


def add_parser(subparsers):
    add_train(subparsers)
    add_evaluate(subparsers)
    add_transfer(subparsers)
    add_predict(subparsers)
