"""Benchmark of feature extraction with EMD and EEMD: PyEMD against gearpipe's back ends.

Usage::

    python benchmarks/features.py                      # 1000 signals of 1024 samples
    python benchmarks/features.py --n 200 --n-eemd 10  # a quicker run

Prints, in one run, milliseconds per signal for

* a bare loop over PyEMD's ``EMD`` with gearpipe's fixed configuration
  (``gearpipe.decompose.EMD_CONFIG``, the signal divided by its standard
  deviation, ``max_imf = n_components - 1``): the decomposition alone;
* ``extract_features(..., n_jobs=1)`` with ``backend='pyemd'`` and with
  ``backend='numba'`` (the default): decomposition + validation + the 20
  features, serially;
* ``--repeats`` interleaved rounds (the machine is shared) of the
  serial-against-parallel comparison on ``--n-parallel`` signals (numba):
  ``extract_features(..., n_jobs=1)``, ``extract_features(..., n_jobs=JOBS)``
  (worker start-up included, as a user pays it), and the **machine's
  ceiling** measured beside them: the same CPU-bound work in 1 and in JOBS
  forked processes at once, no pool, no data moved, for a dependent numba
  arithmetic chain (latency-bound), a numba dot product in L1 (SIMD
  throughput-bound), the compiled EMD of one in-cache signal, and the whole
  extraction (EMD + 20 features) of 8 in-cache signals; and the serial
  extraction cut into JOBS static parts in JOBS forked processes (the pool's
  reference: what forking alone gives on these signals). Each ceiling is
  ``JOBS x t(1 process) / t(JOBS processes)``; per-process CPU inflation
  ``cpu(JOBS processes) / cpu(1 process)`` shows hardware sharing (SMT
  siblings, a shared core's caches) that no scheduling in gearpipe changes.
  The medians over the rounds are printed, with the ratio of the parallel
  speed-up to the extraction kernel's ceiling;
* EEMD with 50 trials: a bare loop over PyEMD's ``EEMD`` (serial, as
  gearpipe runs it) against ``decompose(x, 'eemd', backend='numba')``, on
  ``--n-eemd`` signals;

and the ratios against the targets: numba serial CPU <= 0.2 x the bare
PyEMD loop, parallel >= 1.8 x faster than serial (2 workers; printed with
the machine's ceiling, since no implementation beats it), compiled
EEMD-50 <= 0.2 x PyEMD's. CPU time is less disturbed than wall time by other
processes on a shared machine; the 'other load' column is the number of
CPUs other processes kept busy during each run. It also checks that the
parallel features equal the serial ones exactly and how far the two back
ends' features are apart.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

SERIAL_TARGET = 0.2
SPEEDUP_TARGET = 1.8
EEMD_TARGET = 0.2


def gear_like_signals(n, n_times, seed=0, period=None, dtype=np.float64):
    """Mesh harmonics with amplitude modulation, a shaft tone and noise; random phases and speeds.

    The frequencies are 60-120 mesh cycles per ``period`` samples (default: the signal).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_times) / (period or n_times)
    out = np.empty((n, n_times), dtype=dtype)
    for i in range(n):
        fm = rng.uniform(60, 120)
        fr = fm / 20
        mod = 1 + 0.3 * rng.uniform() * np.cos(2 * np.pi * fr * t + rng.uniform(0, 2 * np.pi))
        x = sum(
            a * mod * np.sin(2 * np.pi * k * fm * t + rng.uniform(0, 2 * np.pi))
            for k, a in ((1, 1.0), (2, 0.5), (3, 0.25))
        )
        x += 0.3 * np.sin(2 * np.pi * fr * t) + 0.4 * rng.standard_normal(n_times)
        out[i] = x
    return out


def bare_emd_loop(signals, n_components):
    """The decomposition only: PyEMD EMD with gearpipe's configuration, one signal at a time."""
    from PyEMD import EMD

    from gearpipe.decompose import EMD_CONFIG

    for x in signals:
        emd = EMD(**EMD_CONFIG)
        emd.emd(x / np.std(x), max_imf=n_components - 1)
        emd.get_imfs_and_residue()


def bare_eemd_loop(signals, n_components, trials):
    """PyEMD's EEMD as gearpipe's PyEMD back end runs it: serial trials, one signal at a time."""
    from PyEMD import EMD, EEMD

    from gearpipe.decompose import EMD_CONFIG

    for x in signals:
        eemd = EEMD(trials=trials, noise_width=0.05, ext_EMD=EMD(**EMD_CONFIG), parallel=False)
        eemd.noise_seed(0)
        eemd.eemd(x / np.std(x), max_imf=n_components - 1)


def compiled_eemd_loop(signals, n_components, trials):
    from gearpipe.decompose import decompose

    for x in signals:
        decompose(x, "eemd", n_components=n_components, trials=trials, random_state=0)


# --------------------------------------------------------------------------- the machine's ceiling
def cpu_topology():
    """Model, threads per core as the kernel sees them, and the hypervisor flag (Linux ``/proc/cpuinfo``)."""
    try:
        with open("/proc/cpuinfo") as fh:
            info = dict(line.split(":", 1) for line in fh.read().split("\n\n")[0].splitlines() if ":" in line)
    except OSError:
        return "unknown"
    info = {k.strip(): v.strip() for k, v in info.items()}
    threads = int(info.get("siblings", 1)) // max(int(info.get("cpu cores", 1)), 1)
    guest = " hypervisor" in " " + info.get("flags", "")
    return (f"{info.get('model name', '?')}, {threads} thread(s) per core as seen here"
            + ("; a virtual machine: its vCPUs may be hyperthreads of one host core, which this does not show"
               if guest else ""))


def _numba_kernels():
    """Two numba loops: a dependent arithmetic chain (latency-bound) and a dot product in L1 (SIMD)."""
    import numba

    @numba.njit
    def chain(n):
        x, y = 0.5, 0.25
        for _ in range(n):
            x = x * 0.9999999 + 1e-7
            y = y * 1.0000001 - 1e-7 * x
        return x + y

    @numba.njit(fastmath=True)
    def dot(a, b, reps):
        s = 0.0
        for _ in range(reps):
            for i in range(a.size):
                s += a[i] * b[i]
        return s

    return chain, dot


def ceiling_kernels(n_components, seconds):
    """name -> (description, callable of about ``seconds`` CPU seconds) of CPU-bound work on in-cache data."""
    from gearpipe.decompose import decompose
    from gearpipe.features._extract import _features_chunk

    chain, dot = _numba_kernels()
    a, b = np.random.default_rng(0).random((2, 2048))  # 32 kB: in L1/L2
    sig = gear_like_signals(8, 1024, seed=2)

    def emd(reps):
        for _ in range(reps):
            decompose(sig[0], "emd", n_components=n_components)

    def extraction(reps):
        for _ in range(reps):
            _features_chunk(sig, 0, "emd", n_components, 0, {}, 0)

    units = {"arithmetic chain (numba)": (chain, 10_000_000), "dot product in L1 (numba SIMD)": (lambda r: dot(a, b, r), 50_000),
             "compiled EMD, 1 in-cache signal": (emd, 20), "extraction of 8 in-cache signals": (extraction, 2)}
    out = {}
    for name, (fn, unit) in units.items():
        fn(1)  # compile / warm
        t0 = time.process_time()
        fn(unit)
        reps = max(1, int(unit * seconds / max(time.process_time() - t0, 1e-6)))
        out[name] = (lambda fn=fn, reps=reps: fn(reps))
    return out


def in_processes(fns):
    """Wall time of one forked process per callable in ``fns``, all at once, and their CPU seconds each."""
    r, w = os.pipe()
    pids = []
    t0 = time.perf_counter()
    for fn in fns:
        pid = os.fork()
        if pid == 0:  # child: run, report its CPU time, leave without cleanup handlers
            try:
                c0 = time.process_time()
                fn()
                os.write(w, f"{time.process_time() - c0!r}\n".encode())
            finally:
                os._exit(0)
        pids.append(pid)
    for pid in pids:
        os.waitpid(pid, 0)
    wall = time.perf_counter() - t0
    os.close(w)
    with os.fdopen(r) as fh:
        cpu = [float(v) for v in fh.read().split()]
    if len(cpu) != len(fns):
        raise RuntimeError(f"{len(fns) - len(cpu)} of {len(fns)} benchmark processes failed")
    return wall, cpu


def _median(values):
    return float(np.median(values))


def _span(values):
    return f"{_median(values):5.2f} ({min(values):.2f}-{max(values):.2f})"


def _system_busy():
    """CPU seconds all processes of the machine have been busy (Linux ``/proc/stat``), or None."""
    try:
        with open("/proc/stat") as fh:
            v = [int(f) for f in fh.readline().split()[1:]]
    except OSError:
        return None
    return (sum(v) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


def _children_cpu():
    t = os.times()
    return t.children_user + t.children_system


def _own_cpu():
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


OTHERS = []


def timed(fn, *args, **kwargs):
    """Wall time, CPU time of this process, result; records the CPU other processes took meanwhile."""
    b0, o0 = _system_busy(), _own_cpu()
    t0, c0 = time.perf_counter(), time.process_time()
    result = fn(*args, **kwargs)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    b1, o1 = _system_busy(), _own_cpu()
    OTHERS.append(None if b0 is None else max(0.0, (b1 - b0) - (o1 - o0)) / wall)
    return wall, cpu, result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=1000, help="number of signals (default: 1000)")
    parser.add_argument("--n-times", type=int, default=1024, help="samples per signal (default: 1024)")
    parser.add_argument("--n-components", type=int, default=4, help="components (default: 4)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes of the parallel run (default: 2)")
    parser.add_argument("--n-parallel", type=int, default=4000,
                        help="signals of the serial-against-parallel comparison (numba; default: 4000, so that "
                             "the workers' start-up of about 0.05 s each is a few per cent of the run)")
    parser.add_argument("--n-eemd", type=int, default=20, help="signals of the EEMD comparison (default: 20)")
    parser.add_argument("--trials", type=int, default=50, help="EEMD trials (default: 50)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="interleaved rounds of serial, parallel and ceiling runs (default: 3)")
    parser.add_argument("--ceiling-seconds", type=float, default=0.5,
                        help="CPU seconds of each ceiling kernel in one process (default: 0.5)")
    args = parser.parse_args(argv)

    from gearpipe.decompose import decompose
    from gearpipe.features import extract_features

    signals = gear_like_signals(args.n, args.n_times)
    kw = dict(method="emd", n_components=args.n_components, random_state=0, progress=False)
    pyemd = dict(kw, decompose_options={"backend": "pyemd"})
    print(f"gearpipe features benchmark: {args.n} signals x {args.n_times} samples, EMD, "
          f"K={args.n_components}; serial against {args.jobs} workers on {args.n_parallel} signals; "
          f"EEMD-{args.trials} on {args.n_eemd} signals; "
          f"{os.cpu_count()} CPU(s), Python {platform.python_version()}")
    print(f"  CPU: {cpu_topology()}")

    # warm-up: imports and first-call (compilation or cache load) costs out of the timings
    t_first = time.perf_counter()
    decompose(signals[:2], "emd", n_components=args.n_components)
    decompose(signals[:2], "eemd", n_components=args.n_components, trials=2, random_state=0)
    t_first = time.perf_counter() - t_first
    bare_emd_loop(signals[:3], args.n_components)
    extract_features(signals[:3], **kw)
    extract_features(signals[:3], **pyemd)

    n, m = args.n, args.n_eemd
    rows = []
    rows.append(("bare PyEMD EMD loop", n) + timed(bare_emd_loop, signals, args.n_components)[:2])
    t, c, serial_py = timed(extract_features, signals, n_jobs=1, **pyemd)
    rows.append(("gearpipe serial, backend=pyemd", n, t, c))
    t, c, serial = timed(extract_features, signals, n_jobs=1, **kw)
    rows.append(("gearpipe serial, backend=numba", n, t, c))
    eemd_sig = signals[:m]
    rows.append((f"bare PyEMD EEMD-{args.trials} loop", m)
                + timed(bare_eemd_loop, eemd_sig, args.n_components, args.trials)[:2])
    rows.append((f"gearpipe EEMD-{args.trials}, backend=numba", m)
                + timed(compiled_eemd_loop, eemd_sig, args.n_components, args.trials)[:2])
    row_others = OTHERS[-len(rows):]

    # serial against JOBS workers, and the machine's ceiling, interleaved round by round
    jobs = args.jobs
    p_sig = gear_like_signals(args.n_parallel, args.n_times, seed=1)
    n_p = len(p_sig)
    kernels = ceiling_kernels(args.n_components, args.ceiling_seconds)
    parts = np.array_split(np.arange(n_p), jobs)
    static = [lambda idx=idx: extract_features(p_sig[idx], n_jobs=1, **kw) for idx in parts]
    serial_p, identical = None, True
    rounds = []
    for r in range(args.repeats):
        rec = {}

        def run_serial():
            nonlocal serial_p
            t, c, serial_p = timed(extract_features, p_sig, n_jobs=1, **kw)
            rec["serial"] = (t, c, OTHERS[-1])

        def run_parallel():
            k0 = _children_cpu()
            t, c, rec["_par"] = timed(extract_features, p_sig, n_jobs=jobs, **kw)
            rec["parallel"] = (t, c, OTHERS[-1], _children_cpu() - k0)

        def run_static():
            k0 = _children_cpu()
            _, c, (t, _) = timed(in_processes, static)
            rec["static"] = (t, c + _children_cpu() - k0, OTHERS[-1])

        def run_kernels():
            for name, fn in kernels.items():
                t1, c1 = timed(in_processes, [fn])[2]
                o1 = OTHERS[-1]
                tj, cj = timed(in_processes, [fn] * jobs)[2]
                rec[name] = (jobs * t1 / tj, float(np.mean(cj)) / c1[0], (o1 + OTHERS[-1]) / 2)

        order = [run_kernels, run_serial, run_parallel, run_static]
        for step in order if r % 2 == 0 else order[::-1]:
            step()
        identical = identical and serial_p.equals(rec.pop("_par"))
        rounds.append(rec)

    f_fast, f_ref = serial.to_numpy(), serial_py.to_numpy()
    rel = np.abs(f_fast - f_ref) / np.maximum(np.abs(f_ref), 1e-12)
    print(f"  first call in this process (compile or load the cache): {t_first:.2f} s")
    print(f"  {'':<38s} {'wall ms/signal':>15s} {'CPU ms/signal':>14s} {'wall total':>11s} "
          f"{'other load':>10s}")
    for (name, count, t, c), other in zip(rows, row_others):
        cpu = f"{1e3 * c / count:14.2f}" if c is not None else f"{'-':>14s}"
        load = f"{other:10.2f}" if other is not None else f"{'-':>10s}"
        print(f"  {name:<38s} {1e3 * t / count:15.2f} {cpu} {t:10.2f}s {load}")
    bare, py, fast, e_py, e_fast = rows
    r_cpu, r_wall = fast[3] / bare[3], fast[2] / bare[2]
    r_eemd_cpu = e_fast[3] / e_py[3]
    ok = lambda good: "ok" if good else "MISSED"  # noqa: E731
    print(f"  numba serial / bare PyEMD (CPU)   = {r_cpu:5.3f}  (target <= {SERIAL_TARGET}: {ok(r_cpu <= SERIAL_TARGET)}); "
          f"wall {r_wall:5.3f}; {bare[3] / fast[3]:.1f}x faster")
    print(f"  pyemd serial / bare PyEMD (CPU)   = {py[3] / bare[3]:5.3f}")
    print(f"  numba EEMD / PyEMD EEMD (CPU)     = {r_eemd_cpu:5.3f}  (target <= {EEMD_TARGET}: "
          f"{ok(r_eemd_cpu <= EEMD_TARGET)}); {e_py[3] / e_fast[3]:.1f}x faster")

    # the rounds
    ext = "extraction of 8 in-cache signals"
    print(f"\n  serial against {jobs} workers on {n_p} signals, {args.repeats} interleaved round(s) "
          f"(wall s, other load in brackets; speed-ups are serial / parallel):")
    print("  CPU columns: all CPU of the run (workers, parent, start-up) / the serial run's CPU; 'kernel' is the "
          f"in-cache extraction's CPU in {jobs} processes / in 1 (the hardware's share of any inflation)")
    print(f"  {'round':>5s} {'serial':>13s} {'n_jobs=' + str(jobs):>13s} {'speed-up':>8s} {'ceiling':>8s} "
          f"{'ratio':>6s} {'CPU':>6s} {'static fork':>13s} {'speed-up':>8s} {'CPU':>6s} {'kernel':>6s}")
    speedups, ratios, statics, inflation, static_cpu = [], [], [], [], []
    for r, rec in enumerate(rounds):
        (ts, cs, os_), (tp, cp, op, kids), (tf, cf, of) = rec["serial"], rec["parallel"], rec["static"]
        sp, sf, ceil = ts / tp, ts / tf, rec[ext][0]
        speedups.append(sp)
        statics.append(sf)
        ratios.append(sp / ceil)
        inflation.append((kids + cp) / cs)
        static_cpu.append(cf / cs)
        print(f"  {r:5d} {ts:6.2f} ({os_:4.2f}) {tp:6.2f} ({op:4.2f}) {sp:8.2f} {ceil:8.2f} {sp / ceil:6.2f} "
              f"{inflation[-1]:6.2f} {tf:6.2f} ({of:4.2f}) {sf:8.2f} {static_cpu[-1]:6.2f} {rec[ext][1]:6.2f}")
    print(f"  machine's ceiling: {jobs} x t(1 process) / t({jobs} processes) of CPU-bound work, no pool; "
          f"median (range) over the rounds:")
    print(f"  {'kernel':<38s} {'ceiling':>17s} {'CPU inflation':>17s} {'other load':>17s}")
    for name in kernels:
        vals = [rec[name] for rec in rounds]
        print(f"  {name:<38s} {_span([v[0] for v in vals]):>17s} {_span([v[1] for v in vals]):>17s} "
              f"{_span([v[2] for v in vals]):>17s}")
    ceiling = _median([rec[ext][0] for rec in rounds])
    s_med = _median(speedups)
    loads = [rec[k][2] for rec in rounds for k in ("serial", "parallel")]
    print(f"  numba serial / n_jobs={jobs} (median) = {s_med:5.2f}  (target >= {SPEEDUP_TARGET}: "
          f"{ok(s_med >= SPEEDUP_TARGET)}); the machine's ceiling {ceiling:.2f}, parallel / ceiling "
          f"{_median(ratios):.2f}; static fork of the serial code {_median(statics):.2f}; "
          f"CPU / serial CPU {_median(inflation):.2f} (static fork {_median(static_cpu):.2f}, in-cache kernel "
          f"{_median([rec[ext][1] for rec in rounds]):.2f}); other load {_span(loads)}")
    if jobs > 1 and ceiling < SPEEDUP_TARGET:
        quiet = max(loads) <= 0.1
        print(f"  note: the ceiling ({ceiling:.2f}) is below the target, so no implementation reaches "
              f"{SPEEDUP_TARGET} here now: " + ("the machine was quiet, so it is the hardware's: with "
              f"{jobs} processes busy each runs slower (CPU inflation above 1: vCPUs sharing a physical core)."
              if quiet else "other processes kept CPUs busy (the 'other load'), so the ceiling is what "
              "this process's share of the machine gave; on a quiet machine it is the hardware's."))
    print(f"  parallel features identical to serial: {identical}")
    print(f"  numba vs pyemd features: max relative difference {rel.max():.1e} "
          f"({np.mean(rel > 1e-3) * 100:.2f} % of values above 1e-3)")
    if any(o is not None and o > 0.1 for o in row_others + loads):
        print("  note: 'other load' is the number of CPUs other processes kept busy during a run; "
              "above ~0.1 the timings (the parallel ones most) are disturbed: compare the ratios of one round.")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
