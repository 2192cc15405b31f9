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
* ``extract_features(..., n_jobs=JOBS)`` (numba) in JOBS worker processes,
  twice (worker start-up is included in each call), against the serial run
  on the same ``--n-parallel`` signals; with the workers' CPU time and the
  speed-up that CPU time gives with a free core per worker;
* EEMD with 50 trials: a bare loop over PyEMD's ``EEMD`` (serial, as
  gearpipe runs it) against ``decompose(x, 'eemd', backend='numba')``, on
  ``--n-eemd`` signals;

and the ratios against the targets: numba serial CPU <= 0.2 x the bare
PyEMD loop, parallel >= 1.8 x faster than serial (2 workers), compiled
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
    p_sig = gear_like_signals(args.n_parallel, args.n_times, seed=1)
    n_p = len(p_sig)
    t, c, serial_p = timed(extract_features, p_sig, n_jobs=1, **kw)
    rows.append((f"gearpipe serial, numba, {n_p} signals", n_p, t, c))
    k0 = _children_cpu()
    t_cold, c_cold, parallel = timed(extract_features, p_sig, n_jobs=args.jobs, **kw)
    k1 = _children_cpu()
    rows.append((f"gearpipe numba n_jobs={args.jobs}, 1st call", n_p, t_cold, None))
    t_warm, c_warm, parallel2 = timed(extract_features, p_sig, n_jobs=args.jobs, **kw)
    k2 = _children_cpu()
    rows.append((f"gearpipe numba n_jobs={args.jobs}, 2nd call", n_p, t_warm, None))
    # CPU of the workers (the pool is joined at the end of each call) and of the parent
    workers_cpu = [(k1 - k0, c_cold), (k2 - k1, c_warm)]
    eemd_sig = signals[:m]
    rows.append((f"bare PyEMD EEMD-{args.trials} loop", m)
                + timed(bare_eemd_loop, eemd_sig, args.n_components, args.trials)[:2])
    rows.append((f"gearpipe EEMD-{args.trials}, backend=numba", m)
                + timed(compiled_eemd_loop, eemd_sig, args.n_components, args.trials)[:2])

    identical = serial_p.equals(parallel) and serial_p.equals(parallel2)
    f_fast, f_ref = serial.to_numpy(), serial_py.to_numpy()
    rel = np.abs(f_fast - f_ref) / np.maximum(np.abs(f_ref), 1e-12)
    print(f"  first call in this process (compile or load the cache): {t_first:.2f} s")
    print(f"  {'':<38s} {'wall ms/signal':>15s} {'CPU ms/signal':>14s} {'wall total':>11s} "
          f"{'other load':>10s}")
    for (name, count, t, c), other in zip(rows, OTHERS[-len(rows):]):
        cpu = f"{1e3 * c / count:14.2f}" if c is not None else f"{'-':>14s}"
        load = f"{other:10.2f}" if other is not None else f"{'-':>10s}"
        print(f"  {name:<38s} {1e3 * t / count:15.2f} {cpu} {t:10.2f}s {load}")
    bare, py, fast, fast_p, cold, warm, e_py, e_fast = rows
    r_cpu, r_wall = fast[3] / bare[3], fast[2] / bare[2]
    s_cold, s_best = fast_p[2] / cold[2], fast_p[2] / min(cold[2], warm[2])
    r_eemd_cpu = e_fast[3] / e_py[3]
    ok = lambda good: "ok" if good else "MISSED"  # noqa: E731
    print(f"  numba serial / bare PyEMD (CPU)   = {r_cpu:5.3f}  (target <= {SERIAL_TARGET}: {ok(r_cpu <= SERIAL_TARGET)}); "
          f"wall {r_wall:5.3f}; {bare[3] / fast[3]:.1f}x faster")
    print(f"  pyemd serial / bare PyEMD (CPU)   = {py[3] / bare[3]:5.3f}")
    print(f"  numba serial / parallel, 1st call = {s_cold:5.2f}  (target >= {SPEEDUP_TARGET}: {ok(s_cold >= SPEEDUP_TARGET)})")
    print(f"  numba serial / parallel, best of 2 = {s_best:5.2f}  (target >= {SPEEDUP_TARGET}: {ok(s_best >= SPEEDUP_TARGET)})")
    for call, (kids, parent) in zip(("1st", "2nd"), workers_cpu):
        if kids > 0:
            # the wall-time speed-up two free cores would give: serial CPU over the workers' CPU split evenly
            print(f"  parallel {call} call: workers' CPU {kids:.2f} s + parent {parent:.2f} s (serial {fast_p[3]:.2f} s); "
                  f"CPU-bound speed-up serial / (workers / {args.jobs} + parent) = "
                  f"{fast_p[3] / (kids / args.jobs + parent):5.2f}")
    print(f"  numba EEMD / PyEMD EEMD (CPU)     = {r_eemd_cpu:5.3f}  (target <= {EEMD_TARGET}: "
          f"{ok(r_eemd_cpu <= EEMD_TARGET)}); {e_py[3] / e_fast[3]:.1f}x faster")
    print(f"  parallel features identical to serial: {identical}")
    print(f"  numba vs pyemd features: max relative difference {rel.max():.1e} "
          f"({np.mean(rel > 1e-3) * 100:.2f} % of values above 1e-3)")
    if any(o is not None and o > 0.1 for o in OTHERS[-len(rows):]):
        print("  note: 'other load' is the number of CPUs other processes kept busy during a run; "
              "above ~0.1 the timings (the parallel ones most) are disturbed: compare the ratios of one run.")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
