"""Benchmark: peak resident memory of ``gearpipe features`` on 100 000 windows against 10 000.

Usage::

    python benchmarks/features_memory.py                       # 100 000 and 10 000 windows of 512 samples
    python benchmarks/features_memory.py --windows 20000 --held  # quicker; also the single pass

Writes two datasets of gear-like signals (mesh harmonics with modulation and
noise, ``benchmarks/features.py``) to a temporary folder, 1000 windows of
``--window`` samples each, ``--windows`` in all over 100 signals: the full one
and its first tenth (10 signals, the baseline). Each runs ``gearpipe features DATASET --features paper
--method emd --window W`` (the 20 EMD features) in a child process of its
own, which reports its peak resident set (``VmHWM`` of ``/proc/self/status``,
file-backed pages of the memory-mapped dataset included), its wall and CPU
time; ``--jobs`` > 1 adds the workers' peak (``ru_maxrss`` of the children).
Prints both peaks, their ratio and difference (streamed: the memory does not
grow with the number of windows beyond the feature rows kept), the target
(below 2 GB) and the other load on the machine during each run. ``--held``
also runs both sizes in a single pass (no streaming, all windows held), for
comparison.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

TARGET_BYTES = 2 * 1024**3
N_SIGNALS = 100

# The child: run the command line in-process, then report its own peak and times.
CHILD = r"""
import json, os, resource, sys, time
t0, c0 = time.perf_counter(), time.process_time()
if sys.argv[1] == "held":
    from gearpipe.features import _table
    _table._STREAM_SAMPLES = 2**62  # one pass: every window held at once
from gearpipe.cli._main import main
status = main(sys.argv[2:])
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
hwm = next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmHWM:"))
kids = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"status": status, "peak": hwm, "children_peak": kids.ru_maxrss * 1024, "wall": wall,
                  "cpu": cpu, "children_cpu": kids.ru_utime + kids.ru_stime}))
"""


def make_dataset(path, n_signals, n_times, period):
    from features import gear_like_signals

    from gearpipe.io import SignalBatch, write_dataset

    import pandas as pd

    signals = np.concatenate([gear_like_signals(1, n_times, seed=i, period=period, dtype=np.float32)
                              for i in range(n_signals)])
    meta = pd.DataFrame({
        "signal_id": [f"s{i:04d}" for i in range(n_signals)], "recording_id": [f"s{i:04d}" for i in range(n_signals)],
        "fault_type": ["healthy"] * n_signals, "severity": 0, "severity_value": 0.0, "speed_hz": 30.0,
        "load": 50.0, "mesh_hz": 600.0, "condition": "c0"})
    return write_dataset(SignalBatch(signals, fs=20480.0, meta=meta), path)


def run_child(mode, dataset, out, window, jobs):
    from features import OTHERS, timed

    cmd = [sys.executable, "-c", CHILD, mode, "features", str(dataset), "--features", "paper", "--method", "emd",
           "--window", str(window), "--out", str(out), "--no-progress", "--jobs", str(jobs), "--overwrite"]
    _, _, proc = timed(subprocess.run, cmd, capture_output=True, text=True)  # gearpipe as this process finds it
    if proc.returncode != 0:
        raise SystemExit(f"the child failed ({proc.returncode}):\n{proc.stderr}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    if result["status"] != 0:
        raise SystemExit(f"gearpipe features failed:\n{proc.stderr}")
    result["other"] = OTHERS[-1]
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--windows", type=int, default=100_000, help="windows of the full run (default: 100000)")
    ap.add_argument("--window", type=int, default=512, help="samples per window (default: 512)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes of gearpipe features (default: 1)")
    ap.add_argument("--held", action="store_true", help="also run both sizes in one pass, every window held")
    args = ap.parse_args(argv)

    n_signals, per_signal = N_SIGNALS, max(1, args.windows // N_SIGNALS)
    n_times = per_signal * args.window
    print(f"gearpipe features memory benchmark: {n_signals} signals x {n_times} samples (float32), windows of "
          f"{args.window} samples, EMD, the 20 paper features, --jobs {args.jobs}; {os.cpu_count()} CPU(s)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        sizes = {"baseline": n_signals // 10, "full": n_signals}
        paths = {k: make_dataset(tmp / k, n, n_times, period=1024) for k, n in sizes.items()}
        print(f"  datasets written in {time.perf_counter() - t0:.1f} s: signals.npy "
              + ", ".join(f"{k} {(p / 'signals.npy').stat().st_size / 2**20:.0f} MiB" for k, p in paths.items()))
        modes = ["streamed"] + (["held"] if args.held else [])
        rows = {}
        for mode in modes:
            for key in ("baseline", "full"):
                rows[mode, key] = run_child(mode, paths[key], tmp / f"{mode}-{key}.parquet", args.window, args.jobs)
                rows[mode, key]["windows"] = sizes[key] * per_signal
        import pandas as pd

        same = all(pd.read_parquet(tmp / f"held-{k}.parquet").equals(pd.read_parquet(tmp / f"streamed-{k}.parquet"))
                   for k in ("baseline", "full")) if args.held else None

    mib = 2**20
    print(f"  {'run':<20s} {'windows':>8s} {'peak RSS MiB':>13s} {'workers MiB':>12s} {'wall s':>8s} "
          f"{'CPU ms/window':>14s} {'other load':>10s}")
    for (mode, key), r in rows.items():
        kids = f"{r['children_peak'] / mib:12.0f}" if args.jobs > 1 else f"{'-':>12s}"
        cpu = (r["cpu"] + r["children_cpu"]) / r["windows"] * 1e3
        other = f"{r['other']:10.2f}" if r["other"] is not None else f"{'-':>10s}"
        print(f"  {mode + ' ' + key:<20s} {r['windows']:8d} {r['peak'] / mib:13.0f} {kids} {r['wall']:8.1f} "
              f"{cpu:14.3f} {other}")
    ok = lambda good: "ok" if good else "MISSED"  # noqa: E731
    for mode in modes:
        base, full = rows[mode, "baseline"], rows[mode, "full"]
        peak = max(full["peak"], full["children_peak"])
        print(f"  {mode}: peak {full['windows']} / {base['windows']} windows = {full['peak'] / base['peak']:.2f} "
              f"(+{(full['peak'] - base['peak']) / mib:.0f} MiB for {full['windows'] - base['windows']} more windows); "
              f"peak {peak / mib:.0f} MiB (target < 2048 MiB: {ok(peak < TARGET_BYTES)})")
    if same is not None:
        print(f"  streamed tables identical to the single pass: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
