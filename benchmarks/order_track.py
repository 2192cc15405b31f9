"""Order tracking of a batch at its signals' own speeds: one spline solve for all rows against one per row.

Usage::

    python benchmarks/order_track.py                    # 36 signals of 4096 samples, 5 repeats
    python benchmarks/order_track.py --n 144 --repeats 3

The gap features and the mesh demodulation resample every simulated signal
at its own speed (the simulator scatters the speed a little per signal), so
every row has its own angle. The baseline is what they did before: one
:func:`gearpipe.order.order_track` call per row. The tracking under test is
``gearpipe.order._resample.track_rows`` (the rows' cubic splines solved in
one call, the decimation filter designed once per ratio). Both run in this
process on the same signals; the script checks that every value is equal to
the last bit, and prints the CPU time of each and their ratio (CPU time, not
wall time: the machine may be shared).

Second, the gap features track each signal and its envelope: the baseline
is two ``track_rows`` calls (the signals, then the envelopes), against one
call holding both, where each envelope row shares its signal's angles and
so its spline evaluation and decimation.
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def signals(n, n_times, seed=0):
    """``n`` gear-like signals at 29-31 Hz (20 teeth, 3 harmonics and noise), their input samples per revolution."""
    rng = np.random.default_rng(seed)
    fs = 20480.0
    speed = rng.uniform(29.0, 31.0, n)
    t = np.arange(n_times) / fs
    theta = speed[:, None] * t
    x = sum(a * np.cos(2 * np.pi * h * 20 * theta) for h, a in enumerate((1.0, 0.5, 0.3), start=1))
    return x + 0.3 * rng.standard_normal(x.shape), fs / speed


def row_by_row(x, spr_in, samples_per_rev):
    from gearpipe.order import order_track

    return [order_track(x[i], None, samples_per_rev_in=float(spr_in[i]), samples_per_rev=samples_per_rev)[0]
            for i in range(x.shape[0])]


def together(x, spr_in, samples_per_rev):
    from gearpipe.order._resample import track_rows

    angles = np.arange(x.shape[-1]) / spr_in[:, None]
    return [xa for xa, _ in track_rows(x, angles, samples_per_rev)]


def envelope_apart(x, spr_in, samples_per_rev):
    from scipy.signal import hilbert

    env = np.abs(hilbert(x, axis=-1))
    return together(x, spr_in, samples_per_rev) + together(env, spr_in, samples_per_rev)


def envelope_together(x, spr_in, samples_per_rev):
    from scipy.signal import hilbert

    env = np.abs(hilbert(x, axis=-1))
    return together(np.concatenate([x, env]), np.concatenate([spr_in, spr_in]), samples_per_rev)


def cpu(fn, *args, repeats):
    """Median CPU seconds of ``repeats`` calls, and the last result."""
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn(*args)
        times.append(time.process_time() - t0)
    return float(np.median(times)), out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=36, help="signals (default: 36, the gap benchmark's 36 a side)")
    p.add_argument("--n-times", type=int, default=4096, help="samples per signal (default: 4096)")
    p.add_argument("--samples-per-rev", type=int, default=256, help="output samples per revolution (default: 256)")
    p.add_argument("--repeats", type=int, default=5, help="timed calls of each, the median kept (default: 5)")
    args = p.parse_args(argv)
    x, spr_in = signals(args.n, args.n_times)
    together(x[:2], spr_in[:2], args.samples_per_rev)  # imports and the filter cache, outside the timing
    t_base, base = cpu(row_by_row, x, spr_in, args.samples_per_rev, repeats=args.repeats)
    t_new, new = cpu(together, x, spr_in, args.samples_per_rev, repeats=args.repeats)
    equal = all(np.array_equal(a, b) for a, b in zip(base, new))
    print(f"{args.n} signals x {args.n_times} samples at their own speeds, {args.samples_per_rev} samples/rev")
    print(f"  baseline, order_track row by row: {t_base * 1e3:8.1f} ms CPU")
    print(f"  track_rows (one spline solve):    {t_new * 1e3:8.1f} ms CPU")
    print(f"  ratio track_rows / baseline: {t_new / t_base:.3f} ({t_base / t_new:.2f}x faster); "
          f"values equal to the last bit: {equal}")
    t_apart, apart = cpu(envelope_apart, x, spr_in, args.samples_per_rev, repeats=args.repeats)
    t_both, both = cpu(envelope_together, x, spr_in, args.samples_per_rev, repeats=args.repeats)
    equal_env = all(np.array_equal(a, b) for a, b in zip(apart, both))
    print("the signals and their envelopes (the gap features)")
    print(f"  baseline, two track_rows calls:   {t_apart * 1e3:8.1f} ms CPU")
    print(f"  one call holding both:            {t_both * 1e3:8.1f} ms CPU")
    print(f"  ratio one call / baseline: {t_both / t_apart:.3f} ({t_apart / t_both:.2f}x faster); "
          f"values equal to the last bit: {equal_env}")
    return 0 if equal and equal_env else 1


if __name__ == "__main__":
    raise SystemExit(main())
