"""``gearpipe simulate``: a grid of faults x severities x speeds x loads -> a dataset."""
from __future__ import annotations

import argparse

# gearpipe.simulate._dynamics.MODELS, spelt out so that the CLI starts without importing the simulator
MODELS = ("1dof", "2dof-torsion", "4dof", "6dof", "8dof")
from ._features import _jobs


_EPILOG = """\
examples:
  gearpipe simulate --out runs/sim                      # the default grid
  gearpipe simulate --out runs/sim --jobs 2             # on two cores (same signals)
  gearpipe simulate --out runs/sim --scheduler tcp://10.0.0.5:8786   # on a Dask cluster
  gearpipe simulate --out runs/sim --speeds 15,25 --loads 20 --repetitions 4
  gearpipe simulate --out runs/ramp --speeds ramp:10:40 --n-samples 16384
  gearpipe simulate --out runs/sim --config my.json --fault-types crack,chip
  gearpipe simulate --out runs/demo --demo              # the method paper's eq. (4) signals
  gearpipe simulate --out runs/twin --twin gfd --loads 0,10,20,30,40   # the GFD gearbox's twin

--twin gfd: the simulated twin of the GFD gearbox (32:80, 30 Hz input,
  healthy and a broken pinion tooth; pipeline/simulate/gfd_twin.json), with
  the metadata of 'gearpipe import --gfd' so 'gearpipe gap diagnose' compares
  the two; --loads are then GFD loads in % (0-90), --repetitions signals per
  state and load (default 3), --n-samples per signal (default 4300, about ten
  input revolutions); --fs, --model and --backlash override its configuration.

speeds: Hz numbers, or ramp:START:END (over the whole signal),
  or sine:MEAN:AMPLITUDE:FREQUENCY (speed ripple); comma-separated.
loads: output torque in N m, the same forms.
severities: fault size as a fraction of the largest the model supports
  (crack tip at the tooth centreline, spall over the full face width, whole
  active profile lost), starting with 0 (healthy); level i is severity i.
  A configuration file (--config) may give one list per fault type instead
  ({"crack": [0, 0.5, 1], "chip": [0, 0.1, 0.3]}: the same number of levels).
The full configuration goes into manifest.json; the same configuration and
seed give the same dataset bit for bit. Nothing is written if generation
fails or is interrupted.
"""


def _float_list(text):
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _profiles(text):
    out = []
    for item in (v.strip() for v in text.split(",") if v.strip()):
        parts = item.split(":")
        try:
            if len(parts) == 1:
                out.append(float(parts[0]))
            elif parts[0] == "ramp" and len(parts) == 3:
                out.append({"kind": "ramp", "start": float(parts[1]), "end": float(parts[2]), "t_end": None})
            elif parts[0] == "sine" and len(parts) == 4:
                out.append({"kind": "sine", "mean": float(parts[1]), "amplitude": float(parts[2]),
                            "frequency": float(parts[3])})
            else:
                raise ValueError
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected NUMBER, ramp:START:END or sine:MEAN:AMP:FREQ, got {item!r}"
            ) from None
    return out


def add_parser(subparsers):
    p = subparsers.add_parser(
        "simulate",
        help="simulate a dataset of gear vibration",
        description="Simulate gear-pair vibration over a grid of fault type x severity x speed x load "
        "x repetitions and write a gearpipe dataset.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, help="dataset directory to write")
    p.add_argument("--config", help="JSON configuration over the defaults (see data/default_simulation.json)")
    p.add_argument("--fault-types", type=lambda s: [v for v in s.split(",") if v],
                   help="comma-separated among crack, spall, chip (default: crack)")
    p.add_argument("--severities", type=_float_list, help="size fractions, starting at 0 (default: 0,0.25,0.5,0.75)")
    p.add_argument("--speeds", type=_profiles, help="input-shaft speeds in Hz or profiles (default: 20,30,40)")
    p.add_argument("--loads", type=_profiles, help="output torques in N m or profiles (default: 10,30,50)")
    p.add_argument("--repetitions", type=int, help="signals per grid point (default: 2)")
    p.add_argument("--fs", type=float, help="sampling rate in Hz (default: 20480)")
    p.add_argument("--n-samples", type=int, help="samples per signal (default: 8192)")
    p.add_argument("--model", choices=MODELS, help="dynamic model (default: 6dof; README: the model family)")
    p.add_argument("--backlash", type=float, help="backlash in m (default: none, linear contact)")
    p.add_argument("--seed", type=int, help="random seed (default: 0)")
    p.add_argument("--jobs", type=_jobs, default=1, metavar="N",
                   help="worker processes on this machine, -1 for all cores; the signals do not "
                        "depend on it (default: 1)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="run on the Dask cluster of this scheduler address, e.g. tcp://host:8786 "
                        "(--jobs is then ignored)")
    p.add_argument("--demo", action="store_true", help="write the seed paper's demonstration signals instead")
    p.add_argument("--twin", choices=("gfd",), help="simulate the twin of a recorded gearbox instead (see below)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --out")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=run)
    return p


def run(args):
    from ..io import check_dataset_target, write_dataset
    from ..simulate import demo_signals, generate_batch, load_config

    check_dataset_target(args.out, args.overwrite)  # before the long work
    if args.demo:
        batch = demo_signals(random_state=0 if args.seed is None else args.seed)
    elif args.twin:
        batch = _twin(args)
    else:
        config = load_config(
            args.config,
            fault_types=args.fault_types,
            severities=args.severities,
            speeds=args.speeds,
            loads=args.loads,
            repetitions=args.repetitions,
            fs=args.fs,
            n_samples=args.n_samples,
            model=args.model,
            backlash=args.backlash,
            seed=args.seed,
        )
        batch = generate_batch(config, progress=not args.no_progress, n_jobs=args.jobs,
                               client=args.scheduler)
    path = write_dataset(batch, args.out, overwrite=args.overwrite)
    print(summarise(batch, path))
    return 0


def _twin(args):
    """The GFD twin from the options that make sense for it; the others are refused by name."""
    from .._validation import ParameterError
    from ..simulate import simulate_gfd_twin
    from ..simulate._twin import GFD_TWIN_LOADS

    refused = [opt for opt, value in (("--config", args.config), ("--fault-types", args.fault_types),
                                      ("--severities", args.severities), ("--speeds", args.speeds)) if value]
    if refused:
        raise ParameterError(f"--twin gfd fixes the gear pair, faults and speed; drop {', '.join(refused)}.")
    loads = GFD_TWIN_LOADS
    if args.loads:
        if any(isinstance(v, dict) for v in args.loads):
            raise ParameterError("--twin gfd: --loads are GFD load levels in %, e.g. 0,10,20 (no profiles).")
        loads = tuple(int(v) if float(v).is_integer() else v for v in args.loads)
    config = {k: v for k, v in (("fs", args.fs), ("model", args.model), ("backlash", args.backlash)) if v is not None}
    kwargs = {"repetitions": args.repetitions} if args.repetitions is not None else {}
    if args.n_samples is not None:
        kwargs["n_samples"] = args.n_samples
    return simulate_gfd_twin(loads=loads, seed=0 if args.seed is None else args.seed, config=config or None,
                             progress=not args.no_progress, **kwargs)


def summarise(batch, path=None):
    """A short text summary of a dataset: sizes and RMS per severity and condition."""
    import numpy as np

    meta = batch.meta.copy()
    sig = np.asarray(batch.signals, dtype=np.float64)
    meta["rms"] = np.sqrt(np.mean(sig.reshape(len(meta), -1) ** 2, axis=1))
    lines = []
    if path is not None:
        lines.append(f"wrote {path}")
    fs = "unknown" if batch.fs is None else f"{batch.fs:g} Hz"
    lines.append(f"{batch.n_signals} signals x {batch.n_samples} samples, fs {fs}, channels {list(batch.channels)}")
    table = meta.pivot_table(index=["fault_type", "severity"], columns="condition", values="rms", aggfunc="mean")
    lines.append("RMS acceleration by class (rows) and condition (columns):")
    lines.append(table.to_string(float_format=lambda v: f"{v:.3g}"))
    return "\n".join(lines)
