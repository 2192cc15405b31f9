"""``gearpipe run``: the main job end to end on the embedded default.

simulate (data/default_simulation.json) -> windows of whole revolutions ->
both feature families -> hold out each speed and each load in turn (new
operating conditions) and score the default, the seed paper's chain and the
plain baseline -> transfer with k labelled target windows per class at the
target speed -> everything logged to MLflow -> a summary table.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import time
from pathlib import Path


_EPILOG = """\
The runs go to the MLflow store (default sqlite:///mlflow.db in the working
directory); generated data to WORKDIR. About 2-4 minutes on 2 cores."""


def add_parser(subparsers):
    p = subparsers.add_parser(
        "run",
        help="run the main job end to end on the embedded default",
        description="Simulate the default dataset, extract features, train the severity pipeline on two input "
        "speeds, evaluate it on the third, adapt to it with few labelled windows, log everything to MLflow "
        "and print a summary.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--workdir", default="runs", help="folder for generated data (default: runs)")
    p.add_argument("--target-speed", type=float, default=40.0, help="input speed (Hz) held out as the new condition")
    p.add_argument("--ks", default="0,1,5,10", help="labelled target windows per class (default: 0,1,5,10)")
    p.add_argument("--seeds", default="0,1,2", help="seeds of the transfer curve (default: 0,1,2)")
    p.add_argument("--tracking-uri", help="MLflow tracking URI (default: sqlite:///mlflow.db here)")
    p.add_argument("--experiment", default="gearpipe", help="MLflow experiment (default: gearpipe)")
    p.add_argument("--config", help="simulation configuration over the default (JSON)")
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    p.set_defaults(func=run)
    return p


def _configurations():
    """The default, the seed paper's chain, and the plain baseline: name -> pipeline keywords or 'baseline'."""
    from ..features import DEFAULT_FEATURES
    from ..models import DEFAULT_SEVERITY

    return {
        "default": dict(DEFAULT_SEVERITY, family=DEFAULT_FEATURES["features"]),
        "paper chain (EMD features, NAP, conditions, ELM)": dict(classifier="elm", projection="nap",
                                                                 conditions=True, family="paper", select="none"),
        "paper chain, MLP": dict(classifier="mlp", projection="nap", conditions=True, family="paper",
                                 select="none"),
        "baseline: logreg on 7 raw statistics": "baseline",
    }


def _factory(kw, families):
    from ..models import make_raw_baseline, make_severity_pipeline

    if kw == "baseline":
        return make_raw_baseline
    kw = dict(kw)
    cols = families[kw.pop("family")]
    return lambda: make_severity_pipeline(random_state=0, feature_columns=cols, **kw)


def _process_age():
    """Seconds since this process started (Linux ``/proc``), or None elsewhere."""
    try:
        with open("/proc/self/stat") as fh:
            start = int(fh.read().rsplit(")", 1)[1].split()[19]) / os.sysconf("SC_CLK_TCK")
        with open("/proc/uptime") as fh:
            return float(fh.read().split()[0]) - start
    except (OSError, ValueError, IndexError):
        return None


def _cpu_seconds():
    """CPU seconds of this process and of its finished children (worker processes)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class _Stages:
    """Wall and CPU time per stage of the main job, summed over its intervals.

    CPU time counts the worker processes too; on a machine that other work
    keeps busy it says what the stage costs better than wall time does.
    """

    def __init__(self):
        self.seconds, self.cpu = {}, {}
        self.t0, self.c0 = time.perf_counter(), _cpu_seconds()

    @contextlib.contextmanager
    def __call__(self, name):
        t0, c0 = time.perf_counter(), _cpu_seconds()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0
            self.cpu[name] = self.cpu.get(name, 0.0) + _cpu_seconds() - c0

    def format(self, start_up, total, cpu_total):
        # the CPU of this process before the job began is the start-up's
        rows = ([("start-up (interpreter, command line)", start_up, self.c0)] if start_up is not None else [])
        rows += [(name, sec, self.cpu.get(name)) for name, sec in self.seconds.items()]
        rows.append(("MLflow runs, metrics, figures and the rest", total - sum(self.seconds.values()),
                     cpu_total - sum(self.cpu.values())))
        width = max(len(name) for name, _, _ in rows)
        lines = [f"  {'stage':<{width}s} {'wall s':>7s} {'CPU s':>7s}"]
        lines += [f"  {name:<{width}s} {sec:7.1f} " + (f"{cpu:7.1f}" if cpu is not None else f"{'-':>7s}")
                  for name, sec, cpu in rows]
        return "\n".join(lines)


def run(args):
    start_up = _process_age()
    stage = _Stages()
    return _main_job(args, stage, stage.t0, start_up)


def _main_job(args, stage, t0, start_up):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from ..evaluate import condition_parts, condition_tasks, reference_mask, score_task
    from ..features import DEFAULT_FEATURES, FEATURE_FAMILIES, family_columns, feature_table
    from ..io import write_dataset, write_table
    from ..models import DEFAULT_SEVERITY, make_severity_pipeline
    from ..models import severity_fit_params
    from ..simulate import generate_batch, load_config
    from ..tracking import Tracker, dataset_hash, log_severity_model
    from ..transfer import fit_pipeline, plot_transfer_curve, summarise_curve, transfer_curve
    from ._common import parse_list
    from ._learn import format_summary
    from ._simulate import summarise

    stage.seconds["imports (MLflow, torch, ...)"] = time.perf_counter() - t0
    stage.cpu["imports (MLflow, torch, ...)"] = _cpu_seconds() - stage.c0
    progress = not args.no_progress
    tr = Tracker(args.tracking_uri, args.experiment)
    tr.client()
    work = Path(args.workdir)
    with stage("simulate (2 processes)"):
        config = load_config(args.config)
        batch = generate_batch(config, progress=progress, n_jobs=2)
        path = write_dataset(batch, work / "default-sim", overwrite=True)
    print(summarise(batch, path))

    settings = {k: v for k, v in DEFAULT_FEATURES.items() if k != "features"} | {"random_state": 0}
    with stage("features (2 processes)"):
        table = feature_table(batch, features="all", n_jobs=2, progress=progress, raw_statistics=True, **settings)
        write_table(table, work / "default-features.parquet", overwrite=True)
    families = {f: family_columns(table, f) for f in FEATURE_FAMILIES}
    parts = condition_parts(table)
    table["speed_label"] = parts["speed_part"]
    target = f"speed{args.target_speed:g}hz"
    if target not in set(table["speed_label"]):
        raise SystemExit(f"--target-speed {args.target_speed:g} is not one of the simulated speeds "
                         f"{sorted(set(table['speed_label']))}.")
    tasks = [t for t in condition_tasks(table) if t[0].startswith("speed out") or t[0].startswith("load out")]
    h = dataset_hash(path)
    rows = []
    with tr.run("main job", params={"dataset": str(path), "n_signals": batch.n_signals, **settings,
                                    "target_speed": target, **{f"default_{k}": v for k, v in DEFAULT_SEVERITY.items()}},
                tags={"gearpipe.dataset_hash": h, "gearpipe.command": "run"}) as parent:
        for name, kw in _configurations().items():
            with tr.run(f"evaluate {name}", nested=True, params={"configuration": name}):
                for task, train, test in tasks:
                    ref = reference_mask(table, test)
                    with stage("evaluate (4 configurations x held-out conditions)"):
                        res = score_task(table, train, test, _factory(kw, families), reference=ref,
                                         fit_params=severity_fit_params)
                    key = task.split(": ")[1]
                    tr.log_metrics({f"accuracy_{key}": res["accuracy"]})
                    rows.append({"configuration": name, "held out": task, "accuracy": res["accuracy"]})
        default_cols = families[DEFAULT_FEATURES["features"]]
        with tr.run("train default (all conditions)", nested=True, params=dict(DEFAULT_SEVERITY)):
            with stage("train the default on all conditions"):
                pipe = fit_pipeline(make_severity_pipeline(random_state=0, feature_columns=default_cols,
                                                           **DEFAULT_SEVERITY), table)
            feats = pipe.named_steps["features"]
            with stage("log the model (MLflow)"):
                tr.log_pickle(feats.feature_scaler_, "feature_scaler.pkl")
                uri = log_severity_model(pipe, dict(table.attrs["features"], features=DEFAULT_FEATURES["features"]),
                                         list(feats.feature_columns_) + list(feats.condition_columns_),
                                         name=f"severity-{DEFAULT_SEVERITY['classifier']}", example_table=table)
        with tr.run("transfer default", nested=True, params={"ks": args.ks, "seeds": args.seeds}):
            pp = {k: v for k, v in DEFAULT_SEVERITY.items() if k != "classifier"}
            with stage("transfer curve"):
                curve = transfer_curve(table, ks=parse_list(args.ks, int), seeds=parse_list(args.seeds, int),
                                       classifier=DEFAULT_SEVERITY["classifier"], by="speed_label",
                                       target_conditions=[target],
                                       pipeline_params=dict(pp, feature_columns=default_cols))
            summary = summarise_curve(curve)
            tr.log_table(summary, "transfer_summary.csv")
            fig = plot_transfer_curve(summary)
            fig = getattr(fig, "figure", fig)
            tr.log_figure(fig, "accuracy_vs_k.png")
            fig.savefig(work / "accuracy_vs_k.png", dpi=110)
            plt.close(fig)
        tr.log_metrics({"seconds_" + name.split(" (")[0].replace(" ", "_"): sec
                        for name, sec in stage.seconds.items()} | {"seconds_total": time.perf_counter() - t0})
    out = pd.DataFrame(rows).pivot(index="configuration", columns="held out", values="accuracy")
    out = out.reindex(list(_configurations()))
    out["mean"] = out.mean(axis=1)
    print()
    n_classes = table["severity"].nunique()
    print(f"features: {len(table)} windows of {settings['window_revs']} revolutions from {batch.n_signals} "
          f"recordings, classes {sorted(table['severity'].unique().tolist())}, chance {1 / n_classes:.2f}")
    print("accuracy on operating conditions never trained on (whole conditions held out; one healthy recording "
          "per test condition set aside as its reference, not scored)")
    pd.set_option("display.width", 200)
    print(out.to_string(float_format=lambda v: f"{v:.3f}"))
    print()
    print(format_summary(summary))
    total = time.perf_counter() - t0
    print(f"\nMLflow run {parent.info.run_id} in {tr.uri} (model {uri}); {total:.1f} s after start-up"
          + (f", {total + start_up:.1f} s with it" if start_up is not None else "") + "; per stage:")
    print(stage.format(start_up, total, _cpu_seconds() - stage.c0))
    return 0
