"""Simulated datasets: a grid of fault type x severity x speed x load x repetitions.

The whole configuration (gear pair, drive train, model, grid, scatter, seed)
goes into the dataset manifest, so that :func:`generate_dataset` run on it
again gives the same signals bit for bit.
"""
from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import __version__
from .._validation import ParameterError, check_option, check_range, ensure_int
from ..io import SignalBatch, write_dataset
from ._corrections import correction_classes, correction_units, validate_corrections
from ._dynamics import MODELS, Case, _check_friction, DriveTrain, highest_natural_frequency, required_substeps, simulate_gear_vibration
from ._faults import FAULT_TYPES, TipRelief, make_fault
from ._geometry import GearPair
from ._profiles import profile_from_dict
from ._tooth_errors import ToothErrors
from ._tribology import Lubricant

__all__ = ["default_config", "load_config", "generate_batch", "generate_dataset", "DEFAULT_CONFIG_PATH"]

DEFAULT_CONFIG_PATH = Path(__file__).with_name("default_simulation.json")
_SCATTER_KEYS = ("phase", "stiffness", "damping_ratio", "speed", "load")
_UNITS = {"crack": "mm (crack depth)", "spall": "mm^2 (spall area)", "chip": "mm (lost contact length)"}


def default_config() -> dict[str, Any]:
    """The default configuration (a copy of ``default_simulation.json``)."""
    return json.loads(DEFAULT_CONFIG_PATH.read_text())


def load_config(path: str | Path | None = None, **overrides) -> dict[str, Any]:
    """Read a JSON configuration over the defaults and apply ``overrides``.

    Unknown keys raise, so that a misspelt option is never silently ignored.

    Parameters
    ----------
    path : str, Path or None, default=None
        A JSON file of configuration keys; None takes the defaults alone.
    **overrides
        Keys that replace those of the file (same names as in the file).

    Returns
    -------
    dict
        The complete configuration (:func:`default_config` updated).
    """
    config = default_config()
    if path is not None:
        path = Path(path)
        try:
            user = json.loads(path.read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"Configuration file {path} does not exist.") from None
        except json.JSONDecodeError as err:
            raise ParameterError(f"{path}: not valid JSON ({err}).") from None
        config.update(user)
    config.update({k: v for k, v in overrides.items() if v is not None})
    return validate_config(config)


def validate_config(config):
    """Check every field of a configuration; return a normalised copy."""
    config = copy.deepcopy(config)
    known = set(default_config())
    unknown = sorted(set(config) - known)
    if unknown:
        raise ParameterError(f"Unknown configuration key(s) {unknown}; allowed are {sorted(known)}.")
    ensure_int("seed", config["seed"], minimum=0)
    check_range("fs", config["fs"], 0, None, low_inclusive=False, unit="Hz")
    ensure_int("n_samples", config["n_samples"], minimum=64)
    check_option("model", config["model"], MODELS)
    # keys added with the model family: a configuration written before them stays valid
    config.setdefault("friction", None)
    config.setdefault("lubricant", {})
    config.setdefault("tooth_errors", None)
    _check_friction(config["friction"])
    Lubricant(**config["lubricant"])
    ensure_int("repetitions", config["repetitions"], minimum=1)
    ensure_int("batch_size", config["batch_size"], minimum=1)
    ensure_int("oversample", config["oversample"], minimum=1)
    check_range("damping_ratio", config["damping_ratio"], 0, 0.5)
    for ft in config["fault_types"]:
        check_option("fault_types", ft, tuple(t for t in FAULT_TYPES if t != "healthy"))
    n_levels = _check_severities(config)
    if not config["speeds"] or not config["loads"]:
        raise ParameterError("'speeds' and 'loads' must each list at least one profile.")
    duration = config["n_samples"] / config["fs"]
    for key in ("speeds", "loads"):
        for prof in config[key]:
            # a ramp without an end time spans the whole signal
            if isinstance(prof, dict) and prof.get("kind") == "ramp" and prof.get("t_end") is None:
                prof["t_end"] = duration
    for key in ("fault_types", "speeds", "loads"):
        seen = [json.dumps(v, sort_keys=True) for v in config[key]]
        dup = sorted({v for v in seen if seen.count(v) > 1})
        if dup:
            raise ParameterError(f"'{key}' lists {', '.join(dup)} more than once; each grid point would repeat.")
    for i, sp in enumerate(config["speeds"]):
        profile_from_dict(sp).check_positive(f"speeds[{i}]", duration)
    for i, ld in enumerate(config["loads"]):
        # no torque, no mesh force: the signals would be all zero, a dead sensor for every class
        prof = profile_from_dict(ld).check_positive(f"loads[{i}]", duration)
        peak = float(np.max(prof.value(np.linspace(0.0, duration, 2049))))
        if peak > _MAX_LOAD:
            raise ParameterError(f"loads[{i}] reaches {peak:g} N m, beyond the {_MAX_LOAD:g} N m the gear-pair "
                                 "model is meant for (tooth stresses far past yield).")
    n_signals = (len(config["fault_types"]) * n_levels * len(config["speeds"]) * len(config["loads"])
                 * config["repetitions"])
    size = n_signals * config["n_samples"] * 4 * 2  # signals and speed, float32
    if config["n_samples"] > _MAX_SAMPLES or size > _memory_bytes() / 2:
        raise ParameterError(
            f"'n_samples'={config['n_samples']} for {n_signals} signals needs about {size / 2**30:.3g} GiB; the "
            f"bound is {_MAX_SAMPLES} samples per signal and half the memory ({_memory_bytes() / 2**31:.3g} GiB)."
        )
    scatter = config["scatter"]
    bad = sorted(set(scatter) - set(_SCATTER_KEYS))
    if bad:
        raise ParameterError(f"Unknown scatter key(s) {bad}; allowed are {list(_SCATTER_KEYS)}.")
    for k in ("stiffness", "damping_ratio", "speed", "load"):
        check_range(f"scatter.{k}", scatter.get(k, 0.0), 0, 0.2)
    pair = GearPair.from_dict(config["pair"])
    ToothErrors.from_config(config["tooth_errors"], pair)
    config["corrections"] = validate_corrections(config.get("corrections"), pair, config.get("relief"))
    DriveTrain(**config["drive"])
    for i, sp in enumerate(config["speeds"]):
        top = float(np.max(profile_from_dict(sp).value(np.linspace(0.0, duration, 2049))))
        if top * pair.z1 >= config["fs"] / 2:
            raise ParameterError(
                f"speeds[{i}] reaches {top:g} Hz: the mesh frequency {top * pair.z1:g} Hz (z1={pair.z1}) is above "
                f"the Nyquist frequency {config['fs'] / 2:g} Hz of fs={config['fs']:g} Hz. Lower the speed or "
                "raise --fs."
            )
    return config


_MAX_LOAD = 1e5  # N m
_MAX_SAMPLES = 2 ** 24


def _memory_bytes():
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 16 * 2 ** 30


def _check_severities(config):
    """One list for every fault type, or one list per fault type (the same number of levels each); the count."""
    spec = config["severities"]
    per_type = spec if isinstance(spec, dict) else {ft: spec for ft in config["fault_types"]}
    if isinstance(spec, dict) and set(spec) != set(config["fault_types"]):
        raise ParameterError(f"'severities' given per fault type must name exactly the fault_types "
                             f"{sorted(config['fault_types'])}, got {sorted(spec)}.")
    for ft, levels in per_type.items():
        name = f"severities[{ft!r}]" if isinstance(spec, dict) else "severities"
        sev = [check_range(name, s, 0, 1) for s in levels]
        if not sev or sev[0] != 0 or any(b <= a for a, b in zip(sev, sev[1:])):
            raise ParameterError(f"'{name}' must start at 0 (healthy) and increase strictly within [0, 1], got {sev}.")
    counts = {len(v) for v in per_type.values()}
    if len(counts) > 1:
        raise ParameterError(f"'severities' per fault type must have the same number of levels, got "
                             f"{ {ft: len(v) for ft, v in per_type.items()} }.")
    return len(spec) if not isinstance(spec, dict) else counts.pop()


def _severity_levels(config, fault_type):
    spec = config["severities"]
    return spec[fault_type] if isinstance(spec, dict) else spec


def _cases(config, pair):
    """The grid as a list of (Case, meta row)."""
    seed = config["seed"]
    scatter = config["scatter"]
    speeds = [profile_from_dict(s) for s in config["speeds"]]
    loads = [profile_from_dict(s) for s in config["loads"]]
    relief = TipRelief(**config["relief"]).check(pair) if config.get("relief") else None
    classes = [("healthy", 0, 0.0)]
    for ft in config["fault_types"]:
        classes += [(ft, level, frac) for level, frac in enumerate(_severity_levels(config, ft)) if level > 0]
    corrections = correction_classes(config["corrections"], pair, relief)
    errors = ToothErrors.from_config(config.get("tooth_errors"), pair)
    hunting = 1 if errors is None else errors.revolutions(pair)
    grid = [(c, s, l, r, k) for c in classes for k in range(len(corrections)) for s in range(len(speeds))
            for l in range(len(loads)) for r in range(config["repetitions"])]
    children = np.random.SeedSequence(seed).spawn(len(grid))
    duration = config["n_samples"] / config["fs"]
    out = []
    for i, ((ft, level, frac), si, li, rep, ki) in enumerate(grid):
        rng = np.random.default_rng(children[i])
        draw = rng.standard_normal(4)
        speed = speeds[si].scaled(1 + scatter.get("speed", 0.0) * draw[0])
        load = loads[li].scaled(1 + scatter.get("load", 0.0) * draw[1])
        phase = float(rng.uniform(0, 2 * np.pi)) if scatter.get("phase", True) else 0.0
        if hunting > 1 and scatter.get("phase", True):
            # where in the hunting period the signal starts (drawn last: the other draws stay as they were)
            phase += 2 * np.pi * int(rng.integers(hunting))
        fault = make_fault(ft, pair, frac, **config["fault_options"].get(ft, {})) if ft != "healthy" else None
        case = Case(
            speed=speed,
            load=load,
            fault=fault,
            relief=corrections[ki][0],
            phase=phase,
            stiffness_scale=float(np.clip(1 + scatter.get("stiffness", 0.0) * draw[2], 0.5, 1.5)),
            damping_ratio=float(np.clip(config["damping_ratio"] * (1 + scatter.get("damping_ratio", 0.0) * draw[3]), 0.0, 0.5)),
            tooth_errors=errors,
        )
        speed_hz = speed.average(duration)
        row = {
            "signal_id": f"sim-{i:05d}",
            "recording_id": f"sim-{i:05d}",
            "fault_type": ft,
            "severity": level,
            "severity_value": 0.0 if fault is None else fault.severity_value,
            "speed_hz": speed_hz,
            "load": load.average(duration),
            "mesh_hz": speed_hz * pair.z1,
            "condition": f"speed{speeds[si].label()}hz_load{loads[li].label()}",
            "speed_profile": speeds[si].kind,
            "repetition": rep,
            "phase": phase,
            "stiffness_scale": case.stiffness_scale,
            "damping_ratio": case.damping_ratio,
            **corrections[ki][1],
        }
        out.append((case, row))
    return out


def generate_batch(config: dict[str, Any] | None = None, *, progress: bool = True, n_jobs: int = 1,
                   client: Any = None) -> SignalBatch:
    """Simulate the grid of ``config`` and return it as a :class:`SignalBatch`.

    Parameters
    ----------
    config : dict or None
        A configuration as in ``default_simulation.json``; None for the default.
    progress : bool, default=True
        Show a progress bar counting simulated signals.
    n_jobs : int, default=1
        Worker processes (-1: one per core). The signals are the same bit for
        bit for any value: one integration step size serves the whole grid
        and a signal does not depend on the others in its batch.
    client : distributed.Client, str or None, default=None
        Run on this Dask cluster (a client or a scheduler address such as
        ``'tcp://host:8786'``) instead; ``n_jobs`` is then ignored.

    Returns
    -------
    batch : SignalBatch
        Signals (n_signals, n_samples) in m/s^2, float32, with speed, tach,
        meta and the full configuration in ``info['generator']``.
    """

    config = validate_config(default_config() if config is None else config)
    pair = GearPair.from_dict(config["pair"])
    drive = DriveTrain(**config["drive"])
    # the manifest records the full geometry, material and drive train, not just overrides
    config["pair"], config["drive"] = pair.to_dict(), drive.to_dict()
    items = _cases(config, pair)
    cases = [c for c, _ in items]
    fs = float(config["fs"])
    acc, speed, tach, substeps = simulate_cases(pair, drive, cases, config, progress=progress,
                                                n_jobs=n_jobs, client=client)
    meta = pd.DataFrame([row for _, row in items])
    units = {"signals": "m/s^2", "load": "N m (output torque)", "speed": "Hz (input shaft)",
             "severity_value": {ft: _UNITS[ft] for ft in config["fault_types"]},
             **correction_units(config["corrections"])}
    return SignalBatch(
        signals=acc,
        fs=fs,
        meta=meta,
        speed=speed,
        tach=tach,
        channels=[sensor_channel(config)],
        units=units,
        info={"kind": "simulated", "generator": config, "substeps": substeps, "gearpipe_version": __version__},
    )


def simulate_cases(pair, drive, cases, config, *, progress=False, desc="simulate", n_jobs=1, client=None):
    """Simulate ``cases`` with the solver settings of a validated ``config``, in batches.

    Returns ``(acceleration, speed, tach, substeps)``: float32 arrays of shape
    (n_cases, n_samples), the list of tach-pulse arrays and the RK4 substeps.
    One step size serves the whole list, so batching never changes a signal
    and the result is the same for any ``n_jobs`` or cluster. Serially the
    cases run in batches of ``config['batch_size']`` and the progress bar
    advances signal by signal as a batch integrates; with W workers in
    batches of at most ``ceil(n_cases / W)`` (the integrator's cost per step
    is mostly per batch, so each worker gets one batch where it can) and
    the bar advances by a batch when one finishes.
    """
    from joblib import effective_n_jobs

    from .._parallel import connect, progress_bar, run_dask, run_pool, start_pool

    cases = list(cases)
    n = len(cases)
    omega = highest_natural_frequency(pair, cases, model=config["model"], drive=drive)
    substeps = required_substeps(omega, float(config["fs"]) * config["oversample"])
    args = (pair, drive, config, substeps)
    owned, pool = False, None
    if client is not None:
        client, owned = connect(client)
    try:
        if client is not None:
            workers = max(sum(client.nthreads().values()), 1)
        else:
            workers = effective_n_jobs(ensure_int("n_jobs", n_jobs))
        size = config["batch_size"] if workers == 1 else min(config["batch_size"], -(-n // workers))
        chunks = [(a, min(a + size, n)) for a in range(0, n, max(size, 1))]

        def get(a, b):
            return cases[a:b]

        if client is None and workers > 1:
            pool = start_pool(workers)
        with progress_bar(progress, total=n, unit="signal", desc=desc, dynamic_ncols=True) as bar:
            if client is not None:
                parts = run_dask(_simulate_chunk, get, chunks, args, client, bar)
            elif pool is not None:
                parts = run_pool(_simulate_chunk, get, chunks, args, pool, workers, bar)
            else:
                parts = []
                for a, b in chunks:
                    # the bar advances by whole signals as the batch's integration proceeds
                    done = [0]

                    def advance(fraction, a=a, b=b, done=done):
                        step = int(fraction * (b - a)) - done[0]
                        if step > 0:
                            bar.update(step)
                            done[0] += step

                    parts.append(_simulate_chunk(get(a, b), a, *args, progress=advance))
                    advance(1.0)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if owned:
            client.close()
    n_samples = int(config["n_samples"])
    acc = np.empty((n, n_samples), np.float32)
    speed = np.empty((n, n_samples), np.float32)
    tach = []
    for (a, b), (part_acc, part_speed, part_tach) in zip(chunks, parts):
        acc[a:b] = part_acc
        speed[a:b] = part_speed
        tach.extend(part_tach)
    return acc, speed, tach, substeps


def sensor_channel(config):
    """Channel name of the simulated acceleration: the bearing models' sensor, else the line of action."""
    if config["model"] in ("6dof", "8dof"):
        return f"acc_{config['sensor']}_bearing"
    return "acc_line_of_action"


def _simulate_chunk(cases, start, pair, drive, config, substeps, progress=None):
    """Simulate one batch of cases (module level: runs in worker processes and on Dask)."""
    res = simulate_gear_vibration(
        pair, cases, fs=float(config["fs"]), n_samples=int(config["n_samples"]), model=config["model"],
        drive=drive, damping=config["damping"], backlash=config["backlash"], sensor=config["sensor"],
        warmup=config["warmup"], substeps=substeps, oversample=config["oversample"], progress=progress,
        friction=config.get("friction"), lubricant=Lubricant(**config.get("lubricant", {})),
    )
    return res.acceleration.astype(np.float32), res.speed_hz.astype(np.float32), res.tach


def generate_dataset(out: str | Path, config: dict[str, Any] | None = None, *, overwrite: bool = False,
                     progress: bool = True) -> Path:
    """Simulate ``config`` and write the dataset to ``out`` atomically; return its path.

    Parameters
    ----------
    out : str or Path
        Dataset folder to write (see :func:`gearpipe.io.write_dataset`).
    config : dict or None, default=None
        Configuration as from :func:`load_config`; None takes the defaults.
    overwrite : bool, default=False
        Replace an existing dataset at ``out``.
    progress : bool, default=True
        Show a progress bar.

    Returns
    -------
    Path
        The dataset folder.
    """
    batch = generate_batch(config, progress=progress)
    return write_dataset(batch, out, overwrite=overwrite)
