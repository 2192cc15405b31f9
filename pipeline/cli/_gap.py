"""``gearpipe gap ...``: sim-to-real gap sub-commands (``gap diagnose``, ``gap benchmark``).

Each sub-command of the group is one ``add_<name>(gap_subparsers)`` function
that builds its parser with :func:`add_gap_subcommand` and sets ``func``;
listing it in ``_SUBCOMMANDS`` adds it to ``gearpipe gap``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ._common import add_tracking_args, parse_list, positive_int, tracker

_GAP_DESCRIPTION = """\
Diagnose the gap between a simulated and a recorded dataset: where they differ
(features, order and frequency bands, conditions, classes), which candidate
effect of the effect library explains it with its calibrated parameters, how
much of the gap it removes, or that the gap is unexplained."""

_DIAGNOSE_EPILOG = """\
The report folder holds report.md (verdict, tables, figures), diagnosis.json,
tables/*.csv and figures/*.png; it is written atomically and an existing one
is replaced only with --overwrite. Unless --no-tracking, the same files, the
settings and the gap metrics go to one MLflow run (default store
sqlite:///mlflow.db in the working directory). Both datasets need meta
columns for the class (--label) and the operating condition (--condition)."""


def add_gap_subcommand(gap_subparsers, name, help, *, description=None, epilog=None):
    """A parser for ``gearpipe gap NAME``; the caller adds its arguments and ``set_defaults(func=...)``."""
    return gap_subparsers.add_parser(name, help=help, description=description or help, epilog=epilog,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)


# --- gap diagnose ---------------------------------------------------------------

def add_diagnose(gap_subparsers):
    p = add_gap_subcommand(
        gap_subparsers, "diagnose",
        help="diagnose the gap between a simulated and a recorded dataset and write a report",
        description="Compare a simulated dataset with a recording on level-free order-domain features,\n"
        "localise the gap, calibrate and rank the candidate effects, combine the best greedily,\n"
        "write a report folder and log it to MLflow.",
        epilog=_DIAGNOSE_EPILOG,
    )
    p.add_argument("--sim", required=True, metavar="DIR", help="the simulated dataset directory")
    p.add_argument("--real", required=True, metavar="DIR", help="the recorded dataset directory")
    p.add_argument("--out", required=True, metavar="REPORT_DIR", help="the report folder to write")
    p.add_argument("--effects", metavar="NAME,...",
                   help="candidate effects, comma-separated names of the effect library (default: all)")
    p.add_argument("--budget", type=positive_int, default=30, metavar="N",
                   help="objective evaluations per calibration (default: 30)")
    p.add_argument("--n-boot", type=positive_int, default=100, metavar="N",
                   help="bootstrap replicates of every interval, at least 10 (default: 100)")
    p.add_argument("--measure", choices=("mmd", "auc"), default="mmd",
                   help="gap measure the effects are calibrated on (default: mmd; both are reported)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default: 0)")
    p.add_argument("--label", default="severity", help="class column of both metas (default: severity)")
    p.add_argument("--condition", default="condition",
                   help="operating-condition column of both metas (default: condition)")
    p.add_argument("--harmonics", default=3, type=_harmonics,
                   help="mesh harmonics with features of their own: a number, or 'usable' for every one up to the "
                        "usable order (default: 3; the band localisation covers every usable one either way)")
    _add_second_look(p)
    p.add_argument("--title", help="first heading of report.md")
    p.add_argument("--overwrite", action="store_true", help="replace an existing report folder")
    p.add_argument("--no-tracking", action="store_true", help="do not log to MLflow")
    add_tracking_args(p)
    p.set_defaults(func=run_diagnose)
    return p


def _harmonics(text):
    """--harmonics: 'usable' or a positive integer."""
    return "usable" if text == "usable" else positive_int(text)


def _effect_names(text):
    """The names of --effects, checked against the effect library (None: all)."""
    from .._validation import ParameterError, check_option
    from ..gap import EFFECTS, IN_MODEL_EFFECTS

    names = parse_list(text)
    if names is None:
        return None
    library = sorted(EFFECTS) + sorted(IN_MODEL_EFFECTS)
    if not names:
        raise ParameterError(f"--effects {text!r} names no effect; the library has {library}.")
    for name in names:
        check_option("--effects", name, library)
    return names


def run_diagnose(args):
    from ..gap import diagnose_gap
    from ..gap._report import check_report_target, log_report, write_report
    from ..io import load_dataset
    from ..tracking import dataset_hash

    # everything that can fail cheaply fails before the diagnosis
    effects = _effect_names(args.effects)
    check_report_target(args.out, args.overwrite)
    tr = None
    if not args.no_tracking:
        tr = tracker(args)
        tr.client()
    sim, real = load_dataset(args.sim), load_dataset(args.real)
    t0 = time.perf_counter()
    def show(line):  # one line per calibrated candidate: a diagnosis takes minutes
        print(f"[{time.perf_counter() - t0:5.0f} s] {line}", file=sys.stderr, flush=True)

    diagnosis = diagnose_gap(sim, real, effects=effects, measure=args.measure, budget=args.budget,
                             n_boot=args.n_boot, label=args.label, condition=args.condition, progress=show,
                             n_harmonics=args.harmonics, second_look=args.second_look,
                             random_state=args.seed)
    seconds = time.perf_counter() - t0
    out = write_report(diagnosis, args.out, overwrite=args.overwrite, title=args.title)
    print(diagnosis.summary())
    print(f"\nreport {Path(out) / 'report.md'} ({seconds:.0f} s diagnosis)")
    if tr is not None:
        params = {"sim": str(args.sim), "real": str(args.real), "out": str(args.out),
                  "effects": effects if effects is not None else "all"}
        tags = {"gearpipe.sim_hash": dataset_hash(args.sim), "gearpipe.real_hash": dataset_hash(args.real)}
        run_id = log_report(diagnosis, tr, params=params, tags=tags, metrics={"seconds_diagnose": seconds},
                            report_dir=out)
        print(f"MLflow run {run_id} (experiment {args.experiment!r}, store {tr.uri})")
    return 0


# --- gap benchmark ----------------------------------------------------------------
def add_benchmark(gap_subparsers):
    p = add_gap_subcommand(
        gap_subparsers, "benchmark",
        help="check the diagnosis on simulated 'recordings' with one hidden effect",
        description="Every effect of the library (or --effects) is hidden, with random parameters at each "
                    "--strengths and --seeds, in an independent simulation; the diagnosis, not told which, must "
                    "name it, and with it left out of the candidates must answer 'unexplained'. Then the controls "
                    "(--controls): 'recordings' with no gap (null) or with a difference no library effect "
                    "represents, at every --control-sizes; none may name an effect (the false-named rate). "
                    "Prints the tables and the totals against the targets, and logs them to MLflow.",
    )
    p.add_argument("--effects", help="comma-separated effects to hide (default: all with benchmark ranges)")
    p.add_argument("--strengths", default="1,2,3", help="comma-separated strengths 1-3 (default: 1,2,3)")
    p.add_argument("--seeds", default="0,1", help="comma-separated seeds (default: 0,1)")
    p.add_argument("--repetitions", type=positive_int, default=12,
                   help="simulated signals per class on each side (default: 12)")
    p.add_argument("--measure", default="mmd", choices=("mmd", "auc", "wasserstein"),
                   help="measure the effects are calibrated on (default: mmd)")
    p.add_argument("--budget", type=positive_int, default=40, help="evaluations per calibration (default: 40)")
    p.add_argument("--n-boot", type=positive_int, default=30, help="bootstrap replicates (default: 30)")
    p.add_argument("--jobs", type=positive_int, default=1,
                   help="cases run in this many processes at once (default: 1; the results do not depend on it)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="run the cases on the Dask cluster of this scheduler address, e.g. tcp://host:8786 "
                        "(--jobs is then ignored; the results are the same)")
    p.add_argument("--no-hidden", action="store_true", help="skip the hidden-effect cases (run the controls only)")
    p.add_argument("--controls", default="null,square_law,notch,tip_relief,model_6dof",
                   help="comma-separated control cases (null, square_law, notch, foreign_line, random_am: no "
                        "effect may be named) and in-model cases (tip_relief, tip_relief_small, model_6dof, "
                        "tooth_errors: the in-model candidate must be named), or 'none' "
                        "(default: null,square_law,notch,tip_relief,model_6dof)")
    p.add_argument("--candidates", default="all", choices=("all", "library"),
                   help="candidates of every diagnosis: the library and the in-model effects (all), or the "
                        "post-processing library alone (library; much faster: nothing is re-simulated)")
    _add_second_look(p)
    p.add_argument("--control-sizes", default="36,72,144", metavar="N,...",
                   help="signals a side of the controls (default: 36,72,144)")
    p.add_argument("--control-seeds", default="0", metavar="S,...",
                   help="comma-separated seeds of the controls: each gives every control case and size its own "
                        "independent simulation and 'recording' (default: 0)")
    p.add_argument("--out", help="also write the table of cases to this CSV file (the controls to *-controls.csv)")
    p.add_argument("--no-tracking", action="store_true", help="do not log to MLflow")
    add_tracking_args(p)
    p.set_defaults(func=run_benchmark)
    return p


def _add_second_look(p):
    """The --second-look option of ``gap diagnose`` and ``gap benchmark``."""
    # gap._calibrate.SECOND_LOOKS written out: importing the gap package here would slow every command's start
    p.add_argument("--second-look", choices=("all", "leader", "none"), default="all",
                   help="which tip relief gets one more search from a scan of its mesh lines: every one whatever "
                        "its rank (default; about 90 s), only a leading one that removes half of the gap, "
                        "or none")


def _control_names(text):
    """The names of --controls, checked against the control cases ([] for 'none')."""
    from .._validation import check_option
    from ..gap._benchmark import CONTROL_CASES, IN_MODEL_CASES

    names = parse_list(text) or []
    if names == ["none"]:
        return []
    for name in names:
        check_option("--controls", name, list(CONTROL_CASES) + list(IN_MODEL_CASES))
    return names


def _control_seeds(text):
    """The seeds of --control-seeds: distinct integers >= 0."""
    from .._validation import ParameterError

    message = f"--control-seeds must be comma-separated distinct integers >= 0 (e.g. 0,1,2), got {text!r}."
    try:
        seeds = parse_list(text, int) or []
    except ParameterError:
        raise ParameterError(message) from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) < len(seeds):
        raise ParameterError(message)
    return seeds


def run_benchmark(args):
    from .._parallel import connect
    from ..gap._benchmark import BENCHMARK_CONFIG

    effects = _effect_names(args.effects)
    controls = _control_names(args.controls)
    sizes = parse_list(args.control_sizes, int)
    out_controls = Path(args.out).with_name(Path(args.out).stem + "-controls.csv") if args.out else None
    for path in (args.out, out_controls):
        if path and Path(path).exists():
            raise FileExistsError(f"{path} exists; choose another --out file (the benchmark does not overwrite).")
    strengths = [int(s) for s in parse_list(args.strengths)]
    seeds = [int(s) for s in parse_list(args.seeds)]
    control_seeds = _control_seeds(args.control_seeds)
    tr = None
    if not args.no_tracking:
        tr = tracker(args)
        tr.client()
    config = dict(BENCHMARK_CONFIG, repetitions=args.repetitions)
    client, owned = (None, False) if args.scheduler is None else connect(args.scheduler)  # one client for both parts
    try:
        return _benchmark_parts(args, tr, config, effects, controls, sizes, strengths, seeds, out_controls, client,
                                control_seeds)
    finally:
        if owned:
            client.close()


def _benchmark_parts(args, tr, config, effects, controls, sizes, strengths, seeds, out_controls, client,
                     control_seeds=(0,)):
    """The hidden-effect cases, then the controls: print, write, log (``run_benchmark``'s work)."""
    from ..gap import EFFECTS
    from ..gap._benchmark import (benchmark_batches, control_benchmark, format_benchmark, format_controls,
                                  gap_benchmark, log_benchmark, summarise_benchmark, summarise_controls)
    from ..io import write_table

    candidates = list(EFFECTS) if args.candidates == "library" else None
    cases = ctrl = None
    if not args.no_hidden:
        sim, real_base = benchmark_batches(config)

        def show(row):
            print(f"{row['effect']:>20s} strength {row['strength']} seed {row['seed']}: verdict {row['verdict']}, "
                  f"MMD shrinkage {row['shrinkage_mmd']:.2f}, leave-one-out {row['loo_verdict']} "
                  f"({row['seconds']:.0f} s)", flush=True)

        cases = gap_benchmark(sim, real_base, effects=effects, strengths=strengths, seeds=seeds,
                              measure=args.measure, budget=args.budget, n_boot=args.n_boot, progress=show,
                              n_jobs=args.jobs, client=client, candidates=candidates, second_look=args.second_look)
        if args.out:  # written first: a failure while printing loses nothing
            write_table(cases.assign(hidden_params=cases["hidden_params"].map(str)), args.out)
        print()
        print(format_benchmark(cases))
        if args.out:
            print(f"cases written to {args.out}")
    if controls:
        def show_control(row):
            print(f"{'control ' + row['case']:>20s} {row['n_side']} a side, seed {row['seed']}: {row['status']} "
                  f"({row['verdict']}), MMD p {row['pvalue_baseline']:.3f}, best {row['best'] or '-'} "
                  f"[{row['best_low']:.2f}] ({row['seconds']:.0f} s)", flush=True)

        ctrl = control_benchmark(sizes=sizes, cases=controls, seeds=control_seeds, measure=args.measure,
                                 budget=args.budget, n_boot=args.n_boot, n_jobs=args.jobs, progress=show_control,
                                 client=client, effects=candidates, second_look=args.second_look)
        if out_controls:
            write_table(ctrl, out_controls)
        print()
        print(format_controls(ctrl))
        if out_controls:
            print(f"controls written to {out_controls}")
    if cases is not None and ctrl is not None:
        fn = summarise_controls(ctrl)
        print(f"\ntop-1 {summarise_benchmark(cases)[0]['top1_rate']:.3f}; false-named rate "
              + ", ".join(f"{n}: {r['false_named_rate']:.3f}" for n, r in fn.iterrows()))
    if tr is not None:
        params = {"effects": effects if effects is not None else "all", "strengths": strengths, "seeds": seeds,
                  "measure": args.measure, "budget": args.budget, "n_boot": args.n_boot, "config": config,
                  "jobs": args.jobs, "scheduler": args.scheduler, "controls": controls, "control_sizes": sizes,
                  "control_seeds": control_seeds,
                  "candidates": args.candidates, "second_look": args.second_look}
        run_id = log_benchmark(cases, tr, params=params, controls=ctrl)
        print(f"MLflow run {run_id} (experiment {args.experiment!r}, store {tr.uri})")
    return 0


# --- the group ------------------------------------------------------------------

_SUBCOMMANDS = (add_diagnose, add_benchmark)


def add_parser(subparsers):
    p = subparsers.add_parser("gap", help="sim-to-real gap: diagnose where a simulation differs from a recording",
                              description=_GAP_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    gap_sub = p.add_subparsers(dest="gap_command", metavar="GAP_COMMAND")
    gap_sub.required = True
    for add in _SUBCOMMANDS:
        add(gap_sub)
    return p
