"""The diagnosis checked on 'recordings' whose effect is withheld from it.

For every effect of the library, at three strengths and a few seeds, the
'recording' is a second, independent simulation (another seed of the same
grid, so its scatter differs) plus one hidden effect drawn with
:meth:`Effect.random_instance`; :func:`diagnose_gap` is run with the whole
library as candidates, not told which effect was added.  Then
*leave-one-out*: the true effect is taken out of the candidates, and the
diagnosis must answer 'unexplained' instead of naming another effect with
confidence, while its localisation still points at the part of the features
that the hidden effect moves.

The leave-one-out verdict reuses the calibrations of the full run: each
candidate is calibrated on its own (its own seed, no dependence on the other
candidates), so removing the true effect leaves the other rows of the
ranking as a run without it would give them, up to their random seeds.

Targets (the issue's): top-1 identification >= 90 %, median shrinkage of
the MMD and of the domain AUC's excess over 0.5 >= 70 %, leave-one-out
correctly flagged >= 80 %.
"""
from __future__ import annotations

import time
import warnings

import numpy as np
import pandas as pd

from .._validation import ParameterError, check_option, ensure_int, validate_type
from ._calibrate import SECOND_LOOKS
from ._diagnose import diagnose_gap
from ._effects import EFFECTS
from ._features import gap_features
from ._localise import localise_gap
from ._space import param_space

__all__ = ["BENCHMARK_CONFIG", "benchmark_batches", "gap_benchmark", "summarise_benchmark", "format_benchmark",
           "TARGETS", "CONTROL_CASES", "CONTROL_SIZES", "IN_MODEL_CASES", "IN_MODEL_TRUTH", "control_benchmark",
           "summarise_controls", "format_controls"]

#: Overrides of the default simulation for the benchmark's two datasets.
BENCHMARK_CONFIG = {"n_samples": 4096, "speeds": [30.0], "loads": [30.0], "repetitions": 12,
                    "severities": [0.0, 0.5], "model": "1dof", "warmup": 0.005}
#: The targets (top-1: 95 % of the withheld library effects).
TARGETS = {"top1_rate": 0.95, "median_shrinkage_mmd": 0.7, "median_shrinkage_auc": 0.7, "loo_flagged_rate": 0.8}


def benchmark_batches(config=None, *, seed=0):
    """The plain simulation and an independent one to become the 'recording'.

    Parameters
    ----------
    config : dict, optional
        Overrides of the default simulation; by default :data:`BENCHMARK_CONFIG`.
    seed : int, default=0
        Seed of the simulation; the 'recording' uses ``seed + 1``.

    Returns
    -------
    sim, real_base : SignalBatch
    """
    from ..simulate import default_config, generate_batch

    seed = ensure_int("seed", seed, minimum=0)
    cfg = default_config()
    cfg.update(BENCHMARK_CONFIG if config is None else config)
    sim = generate_batch(dict(cfg, seed=seed), progress=False)
    real = generate_batch(dict(cfg, seed=seed + 1), progress=False)
    return sim, real


def _param_error(cls, fitted, true, fs):
    """Mean absolute distance, in the unit box of the calibrator, over the benchmark's parameters."""
    names = [k for k in cls.benchmark_ranges if k in (getattr(cls, "fit_params", None) or cls.bounds)]
    if not names:
        return np.nan
    space = param_space(cls(**{k: true[k] for k in names}), names, fs=fs)
    err = [abs(c.position(fitted[c.name]) - c.position(true[c.name])) for c in space]
    return float(np.mean(err))


def _footprint(real_base, real, settings, seed):
    """The feature the hidden effect moves most: the 'recording' before against after it."""
    F0 = gap_features(real_base, **settings)
    F1 = gap_features(real, **settings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        table = localise_gap(F0, F1, n_boot=0, n_repeats=1, random_state=seed)["features"]
    return str(table["feature"].iloc[0])


def gap_benchmark(sim_batch, real_base, *, effects=None, strengths=(1, 2, 3), seeds=(0, 1), measure="mmd",
                  budget=30, n_boot=30, random_state=0, progress=None, n_jobs=1, client=None, candidates=None,
                  second_look="all"):
    """Run the diagnosis on every (hidden effect, strength, seed) and score it.

    Parameters
    ----------
    sim_batch : SignalBatch
        The plain simulation.
    real_base : SignalBatch
        An independent simulation of the same grid, the 'recording' before
        the hidden effect (see :func:`benchmark_batches`).
    effects : sequence of str, optional
        Effects to hide (names in :data:`~gearpipe.gap.EFFECTS` with
        ``benchmark_ranges``); by default all of them.  The candidates of
        every diagnosis are ``candidates``, whatever is hidden.
    strengths : sequence of {1, 2, 3}, default=(1, 2, 3)
    seeds : sequence of int, default=(0, 1)
    measure : str, default='mmd'
    budget, n_boot : int
        Passed to :func:`diagnose_gap`.
    random_state : int, default=0
        Offsets every case's seed.
    progress : callable, optional
        Called with each finished case's row (a dict), e.g. to print it.
    n_jobs : int, default=1
        Cases run in this many forked processes (one BLAS thread each); the
        table is the same as a serial run's (every case has its own seed),
        in the same order; ``progress`` sees the rows as they finish.
    client : None, distributed.Client or str, default=None
        Run the cases on a Dask cluster instead (a connected client or a
        scheduler address, as :func:`gearpipe.features.extract_features`);
        ``n_jobs`` is then ignored and the table is again the serial one.
    candidates : sequence, optional
        The candidates of every diagnosis; by default :func:`diagnose_gap`'s
        (the library and the in-model effects); ``list(EFFECTS)`` for the
        post-processing library alone.
    second_look : {'all', 'leader', 'none'}, default='all'
        Passed to :func:`diagnose_gap`.

    Returns
    -------
    pandas.DataFrame
        One row per case: ``effect``, ``strength``, ``seed``,
        ``hidden_params``, ``verdict``, ``named`` (the verdict's first
        effect is the hidden one), ``top_ranked`` (the ranking's first row
        is), ``true_shrinkage`` and ``true_low`` (the hidden effect's own
        calibrated MMD shrinkage and the lower end of its interval),
        ``true_shrinkage_auc``, ``true_auc_agrees`` and ``true_new_gaps``
        (its shrinkage of the domain AUC's excess, whether the domain
        classifier agrees with it, and the features it opens a new gap in,
        comma-separated: why a well-calibrated hidden effect was refused),
        ``best_other`` and ``best_other_low`` (the best other candidate and
        its lower end: what leave-one-out sees), ``shrinkage_mmd``, ``shrinkage_auc`` (of the verdict's
        effects; 0 when unexplained), ``baseline_mmd``, ``baseline_auc``,
        ``param_error`` (mean absolute error of the hidden effect's own
        calibration, in unit-box coordinates: 0 exact, 1 the whole range),
        ``loo_verdict``, ``loo_flagged``, ``located`` (the feature the hidden
        effect moves most is among the three top-localised ones) and
        ``seconds``.

    Raises
    ------
    ParameterError
        If an effect is unknown or has no ``benchmark_ranges``, or a strength
        is not 1, 2 or 3.
    """
    from ..io import SignalBatch

    validate_type("sim_batch", sim_batch, SignalBatch)
    validate_type("real_base", real_base, SignalBatch)
    names = [n for n, c in EFFECTS.items() if c.benchmark_ranges] if effects is None else list(effects)
    for n in names:
        if n not in EFFECTS or not EFFECTS[n].benchmark_ranges:
            raise ParameterError(
                f"Effect {n!r} cannot be hidden: it is not in EFFECTS or has no benchmark_ranges "
                f"(effects with ranges: {[k for k, c in EFFECTS.items() if c.benchmark_ranges]})."
            )
    for s in strengths:
        if s not in (1, 2, 3):
            raise ParameterError(f"'strengths' must hold 1, 2 or 3, got {s!r}.")
    seeds = [ensure_int("seeds", s, minimum=0) for s in seeds]
    n_jobs = ensure_int("n_jobs", n_jobs, minimum=1)
    check_option("second_look", second_look, SECOND_LOOKS)
    specs = [(name, strength, seed, sim_batch, real_base, measure, budget, n_boot, int(random_state), candidates,
              second_look) for name in names for strength in strengths for seed in seeds]
    return pd.DataFrame(_run_cases(_run_case, specs, n_jobs, progress, client))


def _one_case(spec, index, run):
    """``run(*spec)``: one case as a chunk of :mod:`gearpipe._parallel` (module level: it is pickled)."""
    return run(*spec)


def _run_cases(run, specs, n_jobs, progress, client=None):
    """``run(*spec)`` for every spec: serially, in forked processes or on a Dask cluster; rows in spec order."""
    from .._parallel import NoBar, connect, run_dask, run_pool, start_pool

    chunks = [(i, i + 1) for i in range(len(specs))]
    done = None if progress is None else (lambda k, row: progress(row))
    if client is not None:
        client, owned = connect(client)
        try:
            return run_dask(_one_case, lambda a, b: specs[a], chunks, (run,), client, NoBar(), on_result=done)
        finally:
            if owned:
                client.close()
    workers = min(n_jobs, len(specs))
    if workers < 2:
        rows = []
        for spec in specs:
            rows.append(run(*spec))
            if done is not None:
                done(len(rows) - 1, rows[-1])
        return rows
    pool = start_pool(workers)
    try:
        return run_pool(_one_case, lambda a, b: specs[a], chunks, (run,), pool, workers, NoBar(), on_result=done)
    finally:
        pool.shutdown(cancel_futures=True)


def _run_case(name, strength, seed, sim_batch, real_base, measure, budget, n_boot, random_state, candidates=None,
              second_look="all"):
    """One benchmark case: hide the effect, diagnose, score (a row of gap_benchmark's table)."""
    cls = EFFECTS[name]
    # the seed of a case depends on the effect's place in the library, not in 'effects'
    case_seed = random_state * 1000 + seed * 10 + strength + 97 * list(EFFECTS).index(name)
    t0 = time.perf_counter()
    hidden = cls.random_instance(strength, random_state=case_seed)
    real = hidden.apply(real_base, random_state=case_seed + 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        d = diagnose_gap(sim_batch, real, effects=candidates, measure=measure, budget=budget, n_boot=n_boot,
                         second_look=second_look, random_state=case_seed)
    ranking = d.ranking.set_index("effect")
    rest = d.ranking[d.ranking["effect"] != name]
    loo = str(rest.iloc[0]["effect"]) if len(rest) and bool(rest.iloc[0]["significant"]) else "unexplained"
    top3 = d.localisation["features"]["feature"].head(3).tolist()
    return {
        "effect": name,
        "strength": strength,
        "seed": seed,
        "hidden_params": {k: hidden.get_params()[k] for k in cls.benchmark_ranges},
        "verdict": d.verdict,
        "named": bool(d.effects) and d.effects[0]["name"] == name,
        "top_ranked": str(d.ranking.iloc[0]["effect"]) == name,
        "true_shrinkage": float(ranking.loc[name, "shrinkage"]),
        "true_low": float(ranking.loc[name, "shrinkage_low"]),
        "true_shrinkage_auc": float(ranking.loc[name, "shrinkage_auc"]),
        "true_auc_agrees": bool(ranking.loc[name, "auc_agrees"]),
        "true_new_gaps": ",".join(map(str, ranking.loc[name, "new_gaps"] or [])),
        "best_other": str(rest.iloc[0]["effect"]) if len(rest) else "",
        "best_other_low": float(rest.iloc[0]["shrinkage_low"]) if len(rest) else np.nan,
        "shrinkage_mmd": float(d.measures.loc["mmd", "shrinkage"]),
        "shrinkage_auc": float(d.measures.loc["auc", "shrinkage"]),
        "baseline_mmd": float(d.measures.loc["mmd", "baseline"]),
        "baseline_auc": float(d.measures.loc["auc", "baseline"]),
        "param_error": _param_error(cls, ranking.loc[name, "params"], hidden.get_params(), sim_batch.fs),
        "loo_verdict": loo,
        "loo_flagged": loo == "unexplained",
        "located": _footprint(real_base, real, d.settings["features"], case_seed) in top3,
        "seconds": time.perf_counter() - t0,
    }


def summarise_benchmark(cases):
    """Rates and medians of :func:`gap_benchmark`'s table, overall and per effect, against :data:`TARGETS`.

    Returns
    -------
    summary : dict
        ``top1_rate``, ``median_shrinkage_mmd``, ``median_shrinkage_auc``,
        ``loo_flagged_rate``, ``located_rate``, ``median_param_error``,
        ``n_cases`` and ``passed`` (target name -> bool).
    per_effect : pandas.DataFrame
        The same rates per hidden effect.
    """
    def rates(df):
        return {
            "top1_rate": float(df["named"].mean()),
            "median_shrinkage_mmd": float(df["shrinkage_mmd"].median()),
            "median_shrinkage_auc": float(df["shrinkage_auc"].median()),
            "loo_flagged_rate": float(df["loo_flagged"].mean()),
            "located_rate": float(df["located"].mean()),
            "median_param_error": float(df["param_error"].median()),
            "n_cases": int(len(df)),
        }

    summary = rates(cases)
    summary["passed"] = {k: bool(summary[k] >= v) for k, v in TARGETS.items()}
    per_effect = pd.DataFrame({name: rates(df) for name, df in cases.groupby("effect", sort=False)}).T
    return summary, per_effect


def format_benchmark(cases):
    """The benchmark as plain-text tables: per case, per effect, and the totals against the targets."""
    cols = ["effect", "strength", "seed", "verdict", "named", "true_shrinkage", "shrinkage_mmd", "shrinkage_auc",
            "param_error", "loo_verdict", "located"]
    summary, per_effect = summarise_benchmark(cases)
    lines = [cases[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"), "",
             per_effect.to_string(float_format=lambda v: f"{v:.3f}"), ""]
    for k, target in TARGETS.items():
        lines.append(f"{k}: {summary[k]:.3f} (target >= {target:g}) {'PASS' if summary['passed'][k] else 'FAIL'}")
    lines.append(f"located_rate: {summary['located_rate']:.3f}; median_param_error: "
                 f"{summary['median_param_error']:.3f} (unit box); cases: {summary['n_cases']}")
    return "\n".join(lines)


def log_benchmark(cases, tracker, *, run_name="gap-benchmark", params=None, controls=None):
    """Log the benchmark to MLflow in one run: the totals as metrics, the tables and the text; return the run id.

    Parameters
    ----------
    cases : pandas.DataFrame or None
        :func:`gap_benchmark`'s table (None when only the controls ran).
    tracker : Tracker
        Where the run goes.
    run_name : str, default='gap-benchmark'
    params : dict, optional
        Settings to log (budget, strengths, seeds, ...).
    controls : pandas.DataFrame, optional
        :func:`control_benchmark`'s table: the false-named rate per size is
        logged as ``false_named_rate_<n>`` (and ``false_named_rate``).
    """
    import mlflow

    with tracker.run(run_name, params=params, tags={"gearpipe.stage": "gap-benchmark"}) as run:
        if cases is not None:
            summary, per_effect = summarise_benchmark(cases)
            table = cases.assign(hidden_params=cases["hidden_params"].map(str))
            tracker.log_metrics({k: v for k, v in summary.items() if isinstance(v, (int, float))})
            tracker.log_metrics({f"passed_{k}": float(v) for k, v in summary["passed"].items()})
            tracker.log_table(table, "benchmark_cases.csv")
            tracker.log_table(per_effect.reset_index(names="effect"), "benchmark_per_effect.csv")
            mlflow.log_text(format_benchmark(cases), "benchmark.txt")
        if controls is not None:
            rates = summarise_controls(controls)
            tracker.log_metrics({("false_named_rate" if n == "all" else f"false_named_rate_{n}"):
                                 float(r["false_named_rate"]) for n, r in rates.iterrows()})
            tracker.log_table(controls, "benchmark_controls.csv")
            mlflow.log_text(format_controls(controls), "benchmark_controls.txt")
        return run.info.run_id


# ----------------------------------------------------------------------------- controls: no gap, or no library effect
#: The control cases: a 'recording' with no gap, or with a difference no effect of the library represents.
CONTROL_CASES = {
    "null": "another seed of the same design (no gap)",
    "square_law": "a square-law sensor nonlinearity, x + 0.3 x^2 / rms(x) (even harmonics, skewness)",
    "notch": "a transmission anti-resonance: a notch of Q 3 at 3.62 times the mesh frequency",
    "foreign_line": "another machine on the drive (a belt-driven pump, 3 vanes at 1.79 x the input speed): "
                    "lines at order 5.37 of the input shaft and its 2nd and 3rd harmonics, 0.2, 0.1 and 0.05 "
                    "of the signal RMS, random phases",
    "random_am": "a random load: the signal times 1 + 0.3 g(t), g a unit-RMS Gaussian process low-passed at "
                 "8 shaft orders, drawn afresh for every signal (no period of any shaft)",
}
#: Each case's index in its seeds (``_run_control``, ``_control_recording``): fixed, so a new case leaves the others' seeds.
_CASE_SEED_ORDER = {"null": 0, "square_law": 1, "notch": 2, "tip_relief": 3, "model_6dof": 4, "tooth_errors": 5,
                    "foreign_line": 6, "random_am": 7,
                    "tip_relief_small": 6}  # measured with this index; sharing it with another case's seed is harmless
#: Hidden in-mesh differences that an in-model candidate represents: case -> (description, the effect to name).
IN_MODEL_CASES = {
    "tip_relief": ("the simulator's linear tip relief, 10 um over 3 mm, on both gears (far above the static "
                   "mesh deflection)", "MeshTipRelief"),
    "model_6dof": ("the 6-DOF model (bearing sensor) against a 1-DOF simulation", "DynamicModel"),
    "tooth_errors": ("per-tooth pitch errors of 5 um RMS on both wheels (the candidate's pattern, seed 0)",
                     "MeshToothErrors"),
    "tip_relief_small": ("a linear tip relief of 2 um over 3 mm on both gears, of the order of the static mesh "
                         "deflection (1.39 um at 30 N m) as designers choose it: amount and length identifiable",
                         "MeshTipRelief"),
}
#: What the in-model cases hide, as the named effect's parameters should give it back (the relief cases'
#: 'recordings' are simulated with these values).
IN_MODEL_TRUTH = {"tip_relief": {"amount_um": 10.0, "length_mm": 3.0}, "model_6dof": {"model_index": 3},
                  "tooth_errors": {"pitch_rms_um": 5.0}, "tip_relief_small": {"amount_um": 2.0, "length_mm": 3.0}}
#: Signals a side of the controls (the issue's sizes).
CONTROL_SIZES = (36, 72, 144)
#: The issue's target for the controls: at most this share names an effect, at every size.
FALSE_NAMED_TARGET = 0.05


def _control_recording(case, real_base, cfg, seed):
    """The control 'recording' of ``case`` (see :data:`CONTROL_CASES`)."""
    import dataclasses

    from scipy import signal as sps

    from ..simulate import generate_batch

    if case == "null":
        return real_base
    if _is_relief(case):
        truth = IN_MODEL_TRUTH[case]
        relief = {"amount": truth["amount_um"] * 1e-6, "length": truth["length_mm"] * 1e-3}
        return generate_batch(dict(cfg, seed=seed + 1, relief=relief), progress=False)
    if case == "model_6dof":
        return generate_batch(dict(cfg, seed=seed + 1, model="6dof"), progress=False)
    if case == "tooth_errors":
        return generate_batch(dict(cfg, seed=seed + 1, tooth_errors={"pitch_rms_um": 5.0, "seed": 0}), progress=False)
    x = np.asarray(real_base.signals, dtype=float)
    rng = np.random.default_rng([seed, _CASE_SEED_ORDER[case]])  # the random draws of this case and seed
    if case == "square_law":
        rms = np.sqrt(np.mean(x**2, axis=-1, keepdims=True))
        y = x + 0.3 * x**2 / rms
    elif case == "foreign_line":
        y = x + _foreign_lines(x, real_base, rng)
    elif case == "random_am":
        y = x * (1 + 0.3 * _random_load(x, real_base, rng))
    else:
        f0 = 3.62 * float(real_base.meta["mesh_hz"].median())
        b, a = sps.iirnotch(f0, 3.0, fs=float(real_base.fs))
        y = sps.filtfilt(b, a, x, axis=-1)
    return dataclasses.replace(real_base, signals=y.astype(real_base.signals.dtype))


def _foreign_lines(x, batch, rng, *, order=5.37, amplitudes=(0.2, 0.1, 0.05)):
    """Lines locked to the input shaft at ``order`` and its harmonics, peak ``amplitudes`` times the RMS of ``x``.

    A source no effect of the library holds: a steady line series at a
    non-integer order (the bearing tone's are impacts ringing a resonance,
    the mains lines are fixed in Hz at 40-70 Hz, the rest sit at integer
    orders).  Every harmonic has a random phase per signal.
    """
    from ._effects import _per_signal, _rms, _shaft_angle

    theta, _ = _shaft_angle(batch, "foreign_line")
    rms = _rms(x)
    out = np.zeros_like(x)
    for h, amp in enumerate(amplitudes, start=1):
        phase = rng.uniform(0, 2 * np.pi, size=(len(x), 1))
        out += amp * rms * _per_signal(np.cos(h * order * theta + phase), x)
    return out


def _random_load(x, batch, rng, *, cutoff_orders=8.0):
    """A unit-RMS Gaussian process per signal, low-passed at ``cutoff_orders`` times the shaft speed.

    Multiplied onto a signal it is an amplitude modulation with no period of
    any shaft (the library's modulations, shaft modulation and tooth errors,
    repeat every revolution).
    """
    from scipy import signal as sps

    from ._effects import _per_signal, _shaft_angle

    _, speed = _shaft_angle(batch, "random_am")
    fs = float(batch.fs)
    g = np.empty(x.shape[:1] + x.shape[-1:])
    for i, f_shaft in enumerate(speed):  # a 4th-order Butterworth, forwards and backwards (zero phase)
        sos = sps.butter(4, cutoff_orders * f_shaft, fs=fs, output="sos")
        g[i] = sps.sosfiltfilt(sos, rng.standard_normal(x.shape[-1]))
    g -= g.mean(axis=-1, keepdims=True)
    return _per_signal(g / np.sqrt(np.mean(g**2, axis=-1, keepdims=True)), x)


def control_benchmark(*, sizes=CONTROL_SIZES, cases=tuple(CONTROL_CASES), seeds=(0,), measure="mmd", budget=40,
                      n_boot=30, n_jobs=1, progress=None, config=None, client=None, effects=None,
                      second_look="all"):
    """The false-named rate: diagnoses of 'recordings' with no gap, or a gap no library effect represents.

    For every size (signals a side), seed and case of :data:`CONTROL_CASES`,
    the plain simulation (seed ``2 * seed``) and a 'recording' built on an
    independent one (seed ``2 * seed + 1``) are diagnosed with the whole
    library as candidates.  A null case should answer 'no significant gap';
    no case should name an effect (the library holds none of their causes).
    The in-model cases of :data:`IN_MODEL_CASES` (a hidden tip relief, a
    6-DOF 'recording', hidden tooth errors) should name their in-model candidate instead, with
    the hidden parameters given back.

    Parameters
    ----------
    sizes : sequence of int, default=(36, 72, 144)
        Signals a side, multiples of the simulation's (condition, class)
        groups (2 in :data:`BENCHMARK_CONFIG`).
    cases : sequence of str
        Names in :data:`CONTROL_CASES` and :data:`IN_MODEL_CASES`.
    seeds : sequence of int, default=(0,)
        One row per case, size and seed.  Every seed has its own simulation
        and 'recording' base, independent of the other seeds' (their grids
        are seeded ``2 * seed`` and ``2 * seed + 1``), as are the random
        draws of a case (``foreign_line``'s phases, ``random_am``'s process)
        and the seed of its diagnosis; within one seed, the cases share the
        two batches, and the sizes are nested (the first repetitions of a
        larger size are those of a smaller one).
    measure, budget, n_boot
        Passed to :func:`diagnose_gap`.
    n_jobs : int, default=1
        Diagnoses run in this many processes (the table does not depend on it).
    progress : callable, optional
        Called with each finished row (a dict).
    config : dict, optional
        The simulation, by default :data:`BENCHMARK_CONFIG` (its repetitions set from the size).
    client : None, distributed.Client or str, default=None
        Run the diagnoses on a Dask cluster instead (as :func:`gap_benchmark`).
    effects : sequence, optional
        The candidates of every diagnosis; by default :func:`diagnose_gap`'s
        (the library and the in-model effects).
    second_look : {'all', 'leader', 'none'}, default='all'
        Passed to :func:`diagnose_gap`.

    Returns
    -------
    pandas.DataFrame
        One row per diagnosis: ``case``, ``n_side``, ``seed``, ``status``,
        ``verdict``, ``named`` (an effect was named: a false naming),
        ``no_gap`` (the answer was 'no significant gap'), ``pvalue_baseline``,
        ``auc_baseline``, ``best`` and ``best_low`` (the top-ranked candidate
        and the lower end of its shrinkage interval), ``best_refused`` (the
        tests of the decision rule the top-ranked candidate failed, in words:
        the MMD lower end, a new gap, the domain AUC's agreement; '' when
        named or not calibrated), ``expected`` (the
        in-model effect an in-model case should name, '' for a control),
        ``correct`` (an in-model case named it first), ``expected_low`` and
        ``expected_errors`` (that effect's lower end and the signed relative
        errors of its fitted parameters against :data:`IN_MODEL_TRUTH`, named
        or not; for a relief ``length_mm`` and ``out_of_load``, the length
        r (1 - delta/S)), ``param_error`` (the named one's
        largest relative parameter error against :data:`IN_MODEL_TRUTH`),
        ``ridge_error`` (tip relief: the relative error of the length out of
        load r (1 - delta/S), what the vibration sees along the ridge),
        ``unidentified`` (the named effect's parameters marked not identified),
        ``headline``, ``seconds``.
    """
    from ..simulate import default_config, generate_batch

    unknown = [c for c in cases if c not in CONTROL_CASES and c not in IN_MODEL_CASES]
    if unknown:
        raise ParameterError(f"Unknown control cases {unknown}; choose from {list(CONTROL_CASES) + list(IN_MODEL_CASES)}.")
    cfg = default_config()
    cfg.update(BENCHMARK_CONFIG if config is None else config)
    levels = cfg["severities"]  # one list, or one list per fault type (the same number of levels)
    n_levels = len(next(iter(levels.values()))) if isinstance(levels, dict) else len(levels)
    n_groups = (1 + (n_levels - 1) * len(cfg["fault_types"])) * len(cfg["speeds"]) * len(cfg["loads"])
    sizes = [ensure_int("sizes", n, minimum=8) for n in sizes]
    bad = [n for n in sizes if n % n_groups]
    if bad:
        raise ParameterError(f"'sizes' must be multiples of the {n_groups} (condition, class) groups of the "
                             f"simulation, got {bad}.")
    n_jobs = ensure_int("n_jobs", n_jobs, minimum=1)
    check_option("second_look", second_look, SECOND_LOOKS)
    specs = []
    for n in sizes:
        cfg["repetitions"] = n // n_groups
        for seed in seeds:
            sim = generate_batch(dict(cfg, seed=2 * seed), progress=False)
            base = generate_batch(dict(cfg, seed=2 * seed + 1), progress=False)
            for case in cases:
                real = _control_recording(case, base, cfg, 2 * seed)
                specs.append((case, n, seed, sim, real, measure, budget, n_boot, effects, second_look))
    return pd.DataFrame(_run_cases(_run_control, specs, n_jobs, progress, client))


def _is_relief(case):
    """Whether ``case`` is an in-model case with a hidden tip relief (its truth an amount and a length)."""
    return case in IN_MODEL_CASES and IN_MODEL_CASES[case][1] == "MeshTipRelief"


def _in_model_errors(case, params, sim):
    """Signed relative errors of an in-model fit's parameters against :data:`IN_MODEL_TRUTH` (the model: 0 or 1).

    ``params``: the fitted effect's parameters; the relief's length fraction is turned into ``length_mm``.
    """
    from ._inmodel import _active_half

    truth = IN_MODEL_TRUTH[case]
    if _is_relief(case):
        length_mm = params["length_fraction"] * _active_half(sim.info["generator"]) * 1e3
        return {"amount_um": params["amount_um"] / truth["amount_um"] - 1,
                "length_mm": length_mm / truth["length_mm"] - 1}
    if case == "tooth_errors":
        return {"pitch_rms_um": params["pitch_rms_um"] / truth["pitch_rms_um"] - 1}
    return {"model_index": float(params["model_index"] != truth["model_index"])}


def _in_model_error(case, named, sim):
    """Largest relative error of the named in-model effect's parameters against :data:`IN_MODEL_TRUTH`."""
    return max(abs(v) for v in _in_model_errors(case, named["params"], sim).values())


def _out_of_load_error(case, params, sim):
    """Signed relative error of a relief fit's length out of load r (1 - delta/S) (NaN where it has none)."""
    from ._inmodel import _active_half, _effective_length, _static_deflection

    if not _is_relief(case):
        return np.nan
    gen, truth = sim.info["generator"], IN_MODEL_TRUTH[case]
    delta = _static_deflection(gen, sim.meta)
    if delta is None or min(params["amount_um"], truth["amount_um"]) * 1e-6 <= delta:
        return np.nan
    fitted = _effective_length(params["length_fraction"] * _active_half(gen), params["amount_um"], delta)
    return fitted / _effective_length(truth["length_mm"] * 1e-3, truth["amount_um"], delta) - 1


def _in_model_ridge_error(case, named, sim):
    """Relative error of the tip relief's length out of load r (1 - delta/S) (NaN where it has none)."""
    return abs(_out_of_load_error(case, named["params"], sim))


def _rounded(errors):
    """Finite errors to 4 decimals (a readable table cell); NaN ones left out."""
    return {k: round(float(v), 4) for k, v in errors.items() if np.isfinite(v)}


def _refusal(ranking, min_shrinkage):
    """The tests of the decision rule the top-ranked candidate failed, in words ('' when it passed or none ran).

    The three of :func:`~gearpipe.gap.rank_effects`' ``significant``: the lower end of the MMD shrinkage above
    ``min_shrinkage``, no new gap, the domain AUC agreeing (:func:`~gearpipe.gap.auc_agrees`).
    """
    if not len(ranking) or bool(ranking.iloc[0]["significant"]):
        return ""
    top, out = ranking.iloc[0], []
    if not (np.isfinite(top["shrinkage_low"]) and top["shrinkage_low"] > min_shrinkage):
        out.append(f"MMD lower end {top['shrinkage_low']:.2f} <= {min_shrinkage:g}")
    if len(top["new_gaps"]):
        out.append(f"opens new gaps in {list(top['new_gaps'])}")
    if not bool(top["auc_agrees"]):
        out.append(f"the domain AUC disagrees ({top['auc_before']:.3f} -> {top['auc_after']:.3f}: "
                   f"{top['shrinkage_auc']:.0%} of its excess over 0.5 removed)")
    return "; ".join(out)


def _run_control(case, n, seed, sim, real, measure, budget, n_boot, effects=None, second_look="all"):
    t0 = time.perf_counter()
    case_seed = 7919 * seed + 31 * n + _CASE_SEED_ORDER[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        d = diagnose_gap(sim, real, effects=effects, measure=measure, budget=budget, n_boot=n_boot,
                         second_look=second_look, random_state=case_seed)
    top = d.ranking.iloc[0] if len(d.ranking) else None
    expected = IN_MODEL_CASES[case][1] if case in IN_MODEL_CASES else ""
    correct = bool(expected) and bool(d.effects) and d.effects[0]["name"] == expected
    own = d.ranking[d.ranking["effect"] == expected] if expected else d.ranking.iloc[:0]
    own = own.iloc[0] if len(own) and np.isfinite(own.iloc[0]["shrinkage"]) else None
    return {
        "expected_low": np.nan if own is None else float(own["shrinkage_low"]),
        "expected_errors": {} if own is None else _rounded(dict(
            _in_model_errors(case, own["params"], sim), out_of_load=_out_of_load_error(case, own["params"], sim))),
        "expected": expected, "correct": correct,
        "param_error": _in_model_error(case, d.effects[0], sim) if correct else np.nan,
        "ridge_error": _in_model_ridge_error(case, d.effects[0], sim) if correct else np.nan,
        "unidentified": ",".join(d.effects[0].get("unidentified", [])) if correct else "",
        "headline": d.headline,
        "case": case, "n_side": int(n), "seed": int(seed), "status": d.status, "verdict": d.verdict,
        "named": bool(d.effects), "no_gap": d.status == "no significant gap",
        "pvalue_baseline": float(d.measures.loc["mmd", "pvalue_baseline"]),
        "auc_baseline": float(d.measures.loc["auc", "baseline"]),
        "best": "" if top is None else str(top["effect"]),
        "best_low": np.nan if top is None else float(top["shrinkage_low"]),
        "best_refused": _refusal(d.ranking, d.settings["min_shrinkage"]),
        "seconds": time.perf_counter() - t0,
    }


def _upper_bound(k, n, confidence=0.95):
    """Exact (Clopper-Pearson) one-sided upper confidence bound of a rate of ``k`` in ``n``."""
    from scipy import stats

    return 1.0 if k >= n else float(stats.beta.ppf(confidence, k + 1, n - k))


def summarise_controls(controls):
    """False-named rate per size (and in all), and the share of null cases answered 'no significant gap'.

    Returns
    -------
    pandas.DataFrame
        Index: the sizes and ``'all'``; columns ``false_named_rate``,
        ``false_named`` (how many named an effect), ``n_cases``,
        ``false_named_upper`` (the exact one-sided 95 % upper confidence
        bound of the rate, Clopper-Pearson), ``null_no_gap_rate`` (NaN
        without null cases), ``passed`` (false-named rate <=
        :data:`FALSE_NAMED_TARGET`) and ``shown`` (the upper bound is: the
        cases are enough to show the target; with no false naming that
        takes 59 cases).
    """
    if "expected" in controls.columns:  # the in-model cases should name an effect: not controls
        controls = controls[controls["expected"].fillna("") == ""]

    def rates(df):
        null = df[df["case"] == "null"]
        k, n = int(df["named"].sum()), int(len(df))
        upper = _upper_bound(k, n)
        return {"false_named_rate": k / n, "false_named": k, "n_cases": n, "false_named_upper": upper,
                "null_no_gap_rate": float(null["no_gap"].mean()) if len(null) else np.nan,
                "passed": bool(k / n <= FALSE_NAMED_TARGET), "shown": bool(upper <= FALSE_NAMED_TARGET)}

    columns = ["false_named_rate", "false_named", "n_cases", "false_named_upper", "null_no_gap_rate", "passed",
               "shown"]
    if controls.empty:  # in-model cases only: no rate to give
        return pd.DataFrame(columns=columns)
    table = {int(n): rates(df) for n, df in controls.groupby("n_side")}
    table["all"] = rates(controls)
    return pd.DataFrame(table).T[columns]


def format_controls(controls):
    """The controls as plain text: per diagnosis, then the false-named rate per size."""
    cols = ["case", "n_side", "seed", "status", "verdict", "pvalue_baseline", "auc_baseline", "best", "best_low"]
    cols += [c for c in ("best_refused", "correct", "expected_low", "expected_errors", "param_error", "ridge_error",
                         "unidentified") if c in controls.columns]
    rates = summarise_controls(controls)
    if rates.empty:
        return "\n".join([controls[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"), "",
                          "no control cases (in-model cases only): no false-named rate"])
    return "\n".join([controls[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"), "",
                      f"false-named rate per size (target <= {FALSE_NAMED_TARGET:g} at every size; "
                      "false_named_upper: its exact one-sided 95 % upper bound):",
                      rates.to_string(float_format=lambda v: f"{v:.3f}")])
