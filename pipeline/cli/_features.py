"""``gearpipe features``: a dataset -> windows -> the raw features of each window, with metadata."""
from __future__ import annotations

import argparse
from ..io._tables import check_table_target, write_table
from ..io._validate import check_live_signals
from .._validation import ParameterError
from ._common import add_allow_constant, add_window_args, int_at_least, window_settings
from ._common import positive_int as _positive_int


_EPILOG = """\
examples:
  gearpipe features datasets/sim --out features/sim.parquet          # 1024-sample windows
  gearpipe features datasets/sim --window 2048 --hop 1024 --out features/sim2k.parquet
  gearpipe features datasets/sim --window 0 --out features/whole.parquet   # whole signals
  gearpipe features datasets/sim --method eemd --seed 3 --jobs 2 --out features/sim_eemd.parquet
  gearpipe features datasets/gfd --channel a1 --out features/gfd.csv
  gearpipe features datasets/sim --features paper --window 1024 --out features/sim_1024.parquet
  gearpipe features datasets/sim --scheduler tcp://10.0.0.5:8786 --out features/sim.parquet

windows: by default every signal is order-tracked (speed profile, tach, or
  the nominal speed) and cut into windows of whole input-shaft revolutions
  (--window-revs); --window N cuts N samples in time instead.
output: one row per window; the raw (unscaled) feature columns of the chosen
  family: 'paper', the 20 decomposition features c1_mean ... energy_entropy;
  'indicators', ind_fm0 ... ind_si (FM0, FM4, M6A, M8A, NA4, NB4, energy ratio,
  sideband level factor, sideband index of the time-synchronous average) and
  ind_log_sbr_mean_s1..3, ind_log_sbr_mean (log sideband-to-mesh ratios,
  averaged over the mesh harmonics); 'sideband_pattern', ind_log_sbr_h1_s1..
  (the same ratios at each mesh harmonic apart); 'harmonics',
  ind_mesh_level_h1.. (each mesh harmonic's level relative to the RMS of the
  time-synchronous average); 'all', all of them; 'scale_free', all but the
  sideband pattern, without the columns that grow with the signal's level. Then speed_hz, load and the
  other metadata columns.
  The format follows the extension of --out: .parquet / .pq or .csv. A Parquet
  file also stores the configuration (method, components, seed) in its
  metadata; a CSV file keeps it beside it in FILE.attrs.json (with the CSV's
  hash), so 'gearpipe train' accepts both. The file is written to a temporary sibling and renamed into place,
  so an interrupted run never leaves a partial file.
  No step needs the sampling rate: datasets with an unknown fs work as is.
"""


def _jobs(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer (N processes, -1 for all cores), got {text!r}") from None
    if value == 0:
        raise argparse.ArgumentTypeError("expected N >= 1 processes, or -1 for all cores; got 0")
    return value


_seed = int_at_least(0, "a non-negative integer seed")


def add_parser(subparsers):
    """Register the ``features`` sub-command."""
    from ..features import METHODS

    p = subparsers.add_parser(
        "features",
        help="cut a dataset into windows and write the features of each",
        description="Cut every signal of a gearpipe dataset into windows (of whole revolutions by default) and "
                    "write the raw features of each window with the dataset's metadata, as Parquet or CSV.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dataset", metavar="DATASET", help="a dataset directory (gearpipe simulate / import)")
    p.add_argument("--out", required=True, metavar="FILE", help="output file, .parquet/.pq or .csv")
    p.add_argument("--method", default="emd", choices=METHODS, help="decomposition method (default: emd)")
    p.add_argument("--n-components", type=_positive_int, default=4, metavar="K",
                   help="components per decomposition, at least 2 (default: 4)")
    p.add_argument("--channel", metavar="C",
                   help="channel to use, by name or index; required for multichannel datasets")
    p.add_argument("--jobs", type=_jobs, default=1, metavar="N",
                   help="worker processes on this machine, -1 for all cores (default: 1)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="run on the Dask cluster of this scheduler address, e.g. tcp://host:8786 "
                        "(--jobs is then ignored)")
    p.add_argument("--seed", type=_seed, default=0, metavar="S",
                   help="seed of the noise-assisted methods eemd/ceemdan (default: 0)")
    add_window_args(p)
    p.add_argument("--no-progress", action="store_true", help="do not show a progress bar")
    p.add_argument("--overwrite", action="store_true", help="replace an existing FILE")
    add_allow_constant(p)
    p.set_defaults(func=run_features)
    return p


def _channel(text, channels):
    """A --channel value as a channel name if it is one, else as an index."""
    if text is None or text in channels:
        return text
    try:
        return int(text)
    except ValueError:
        return text  # extract_features names the allowed channels


def run_features(args):
    """Handler of ``gearpipe features``; returns the exit status."""
    from ..features import feature_table
    from ..io import load_dataset

    out = check_table_target(args.out, args.overwrite)  # fail before the long work
    if args.n_components < 2:
        raise ParameterError(f"--n-components must be at least 2 (components 1 and 2 are used), got {args.n_components}.")
    settings = window_settings(args)
    batch = load_dataset(args.dataset)
    check_live_signals(batch.signals, str(args.dataset), allow_constant=args.allow_constant,
                       ids=batch.meta["signal_id"])
    df = feature_table(batch, n_jobs=args.jobs, client=args.scheduler, progress=not args.no_progress,
                       channel=_channel(args.channel, list(batch.channels)), **settings)
    df.attrs["features"]["dataset"] = str(args.dataset)
    write_table(df, out, overwrite=args.overwrite)
    what = f"{settings['window_revs']}-revolution windows" if settings["window_revs"] else "windows in samples"
    print(f"wrote {len(df)} row(s) x {df.shape[1]} column(s) ({settings['features']} features, {what}) -> {out}")
    return 0
