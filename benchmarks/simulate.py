"""Benchmark: batched RK4 integrator against solve_ivp, and the default dataset serial vs on N cores.

Part 1 prints signals per second of the batched integrator and of a
per-signal solve_ivp loop, their ratio (target >= 30) and the relative RMS
difference of the acceleration (target < 1e-3). The solve_ivp loop runs on
the first ``--n-ref`` signals of the batch (it is slow); its rate is per
signal, so the ratio compares like with like.

Part 2 generates the default dataset (``gearpipe simulate``'s grid, 72 x
8192 samples; ``--grid-samples`` shortens the signals) serially and with
``n_jobs=--jobs``, in one run, and prints wall and CPU time, the other load
on the machine during each run, the speed-up (target >= 1.8 with 2 jobs),
whether the signals are identical, and whether the parallel run is under
25 s (the target for the default dataset).

    .venv/bin/python benchmarks/simulate.py [--n-signals 64] [--n-samples 512] [--n-ref 4]
    .venv/bin/python benchmarks/simulate.py --family [--n-signals 32]   # signals/s of every model
    .venv/bin/python benchmarks/simulate.py --skip-reference --jobs 2
    .venv/bin/python benchmarks/simulate.py --resimulate   # re-simulations with the stiffness cache vs without

``--resimulate`` times what an in-model calibration does, a batch re-simulated
with one tip relief after another (the gap benchmark's 1-DOF grid, 2 and 16
signals, 12 reliefs): with the tooth-pair stiffness cache
(``_pair_curve``) against the baseline of the same calls with the cache
cleared before each, in the same run, and checks the signals are identical.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from gearpipe.simulate import MODELS, Case, GearPair, Ramp, make_fault, simulate_gear_vibration, simulate_reference


def cases(n, pair, fs, n_samples, rng):
    out = []
    kinds = ["healthy", "crack", "spall", "chip"]
    for i in range(n):
        kind = kinds[i % 4]
        fault = None if kind == "healthy" else make_fault(kind, pair, float(rng.uniform(0.2, 0.7)))
        mean = float(rng.uniform(20, 40))
        # a run-up under way before t = 0, or a constant speed
        speed = Ramp(mean - 5, mean + 5, t_end=n_samples / fs, t_start=-0.02) if i % 2 else mean
        out.append(Case(speed=speed, load=float(rng.uniform(10, 50)), fault=fault, phase=float(rng.uniform(0, 6.28))))
    return out


def model_family(n_signals, n_samples, fs=20480.0, repeat=3):
    """Signals/s of every model of the family on the same batch, relative to the 1-DOF.

    The best of ``repeat`` runs (the machine is shared: the best is the least disturbed).

    Each model with the step from its own highest natural frequency and raw samples
    (oversample 1, as the comparison above), and the 8-DOF again with Coulomb and Xu et al.
    friction and with film damping.
    """
    pair = GearPair()
    batch = cases(n_signals, pair, fs, n_samples, np.random.default_rng(0))
    runs = [(m, {}) for m in MODELS] + [("8dof", {"friction": 0.05}), ("8dof", {"friction": "xu2007"}),
                                         ("8dof", {"damping": "film"})]
    print(f"model family: {n_signals} signals x {n_samples} samples at {fs:g} Hz (+0.01 s warm-up, oversample 1), "
          f"best of {repeat}")
    print(f"{'model':14s} {'options':22s} {'DOF':>4s} {'steps/sample':>12s} {'signals/s':>10s} {'vs 1dof':>8s}")
    # a first, untimed call (imports, caches)
    simulate_gear_vibration(pair, batch[:2], fs=fs, n_samples=64, model="1dof", warmup=0.001, oversample=1)
    base = None
    for model, extra in runs:
        best = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = simulate_gear_vibration(pair, batch, fs=fs, n_samples=n_samples, model=model, warmup=0.01,
                                          oversample=1, **extra)
            best = min(best, time.perf_counter() - t0)
        rate = n_signals / best
        base = rate if base is None else base
        opts = ", ".join(f"{k}={v}" for k, v in extra.items()) or "-"
        n_dof = len(res.info["state_names"]) // 2
        print(f"{model:14s} {opts:22s} {n_dof:4d} {res.info['substeps'] * res.info['oversample']:12d} "
              f"{rate:10.2f} {rate / base:8.2f}")


def resimulations(n_reliefs=12):
    """Re-simulating a batch with one relief after another: the stiffness cache against none, same run."""
    from gearpipe.gap import MeshTipRelief
    from gearpipe.gap._benchmark import BENCHMARK_CONFIG
    from gearpipe.simulate import default_config, generate_batch
    from gearpipe.simulate._mesh_stiffness import _pair_curve

    cfg = default_config()
    cfg.update(BENCHMARK_CONFIG, repetitions=8)
    batch = generate_batch(cfg, progress=False)
    amounts = np.geomspace(1.0, 30.0, n_reliefs)
    print(f"re-simulation with {n_reliefs} tip reliefs in turn (1-DOF, {cfg['n_samples']} samples, "
          f"{os.cpu_count()} CPU(s))")
    print(f"  {'signals':>8s} {'cached s':>9s} {'uncached s':>11s} {'ratio':>6s}  identical")
    for n in (2, 16):
        rows = batch.subset(np.linspace(0, batch.n_signals - 1, n).round().astype(int))
        MeshTipRelief(amount_um=5.0).apply(rows)  # compile and warm the cache
        times, outs = {}, {}
        for mode in ("uncached", "cached"):
            t0, out = time.perf_counter(), []
            for a in amounts:
                if mode == "uncached":
                    _pair_curve.cache_clear()
                out.append(MeshTipRelief(amount_um=float(a), length_fraction=0.4).apply(rows).signals)
            times[mode], outs[mode] = time.perf_counter() - t0, np.stack(out)
        same = np.array_equal(outs["cached"], outs["uncached"])
        print(f"  {n:8d} {times['cached']:9.2f} {times['uncached']:11.2f} {times['cached'] / times['uncached']:6.3f}  {same}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-signals", type=int, default=64)
    ap.add_argument("--n-samples", type=int, default=512)
    ap.add_argument("--n-ref", type=int, default=4)
    ap.add_argument("--model", default="6dof", choices=MODELS)
    ap.add_argument("--family", action="store_true", help="signals/s of every model instead")
    ap.add_argument("--resimulate", action="store_true", help="re-simulations with the stiffness cache vs without")
    ap.add_argument("--skip-reference", action="store_true", help="skip part 1 (batched RK4 vs solve_ivp)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes of part 2 (default: 2)")
    ap.add_argument("--grid-samples", type=int, default=None,
                    help="samples per signal in part 2 (default: the default dataset's 8192)")
    args = ap.parse_args()
    if args.family:
        model_family(args.n_signals, args.n_samples)
        return
    if args.resimulate:
        resimulations()
        return
    if not args.skip_reference:
        integrator_vs_reference(args)
    serial_vs_jobs(args)


def serial_vs_jobs(args):
    """The default grid serially and on ``args.jobs`` processes, side by side."""
    from features import OTHERS, timed

    from gearpipe.simulate import default_config, generate_batch

    cfg = default_config()
    if args.grid_samples:
        cfg["n_samples"] = args.grid_samples
    t_s, c_s, serial = timed(generate_batch, cfg, progress=False, n_jobs=1)
    k0 = os.times()
    t_p, c_p, par = timed(generate_batch, cfg, progress=False, n_jobs=args.jobs)
    k1 = os.times()
    c_kids = (k1.children_user + k1.children_system) - (k0.children_user + k0.children_system)
    n = serial.n_signals
    print(f"default grid: {n} signals x {cfg['n_samples']} samples, model {cfg['model']}, "
          f"{os.cpu_count()} CPU(s)")
    print(f"  {'':<24s} {'wall s':>8s} {'CPU s (parent)':>15s} {'other load':>10s}")
    for name, t, c, other in (("serial (n_jobs=1)", t_s, c_s, OTHERS[-2]),
                              (f"n_jobs={args.jobs}", t_p, c_p, OTHERS[-1])):
        load = f"{other:10.2f}" if other is not None else f"{'-':>10s}"
        print(f"  {name:<24s} {t:8.2f} {c:15.2f} {load}")
    same = bool(np.array_equal(serial.signals, par.signals) and np.array_equal(serial.speed, par.speed))
    ok = lambda good: "ok" if good else "MISSED"  # noqa: E731
    print(f"  speed-up serial / n_jobs={args.jobs} = {t_s / t_p:5.2f}  (target >= 1.8: {ok(t_s / t_p >= 1.8)})")
    if c_kids > 0:
        # what the wall-time speed-up would be with a free core per worker (worker CPU split evenly)
        print(f"  worker CPU {c_kids:.1f} s in all; CPU-bound speed-up serial CPU / (worker CPU / {args.jobs} "
              f"+ parent CPU) = {c_s / (c_kids / args.jobs + c_p):5.2f}")
    if not args.grid_samples:
        print(f"  default dataset with n_jobs={args.jobs}: {t_p:.1f} s  (target < 25 s: {ok(t_p < 25)})")
    print(f"  signals identical: {same}")


def integrator_vs_reference(args):
    fs, pair = 20480.0, GearPair()
    batch = cases(args.n_signals, pair, fs, args.n_samples, np.random.default_rng(0))
    kw = dict(fs=fs, n_samples=args.n_samples, model=args.model, warmup=0.01)

    t0 = time.perf_counter()
    # oversample=1: raw samples, as solve_ivp gives them
    res = simulate_gear_vibration(pair, batch, oversample=1, **kw)
    t_batch = time.perf_counter() - t0
    rate_batch = args.n_signals / t_batch

    errors, t_ref = [], 0.0
    for i in range(args.n_ref):
        t0 = time.perf_counter()
        ref = simulate_reference(pair, batch[i], rtol=1e-9, **kw)
        t_ref += time.perf_counter() - t0
        a, b = res.acceleration[i], ref.acceleration[0]
        errors.append(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))
    rate_ref = args.n_ref / t_ref

    print(f"model {args.model}, {args.n_signals} signals x {args.n_samples} samples at {fs:g} Hz "
          f"(+{kw['warmup']} s warm-up), {res.info['substeps']} RK4 steps per sample")
    print(f"{'integrator':28s} {'signals/s':>10s} {'s/signal':>10s}")
    print(f"{'batched RK4 (gearpipe)':28s} {rate_batch:10.3f} {1 / rate_batch:10.3f}")
    print(f"{'solve_ivp DOP853 rtol 1e-9':28s} {rate_ref:10.4f} {1 / rate_ref:10.3f}")
    print(f"ratio batched / solve_ivp: {rate_batch / rate_ref:.1f}x (target >= 30)")
    print(f"relative RMS difference of acceleration over {args.n_ref} signals: "
          f"max {max(errors):.2e}, median {np.median(errors):.2e} (target < 1e-3)")


if __name__ == "__main__":
    main()
