"""A simulated twin of the recorded GFD gearbox (SpectraQuest, 32:80 stage, 30 Hz input).

The configuration ``gfd_twin.json`` is an ordinary simulator configuration
(the keys of ``default_simulation.json``); :func:`simulate_gfd_twin` runs it
for the GFD load levels and rewrites the metadata to the conventions of
:func:`gearpipe.io.read_gfd`, so that a simulated and a recorded table can be
compared row for row.  See ``data/cards/gfd.md`` for the recording.
"""
from __future__ import annotations

import copy
import json
import numbers
from collections.abc import Mapping
from pathlib import Path
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .. import __version__
from .._validation import ParameterError
from ..io import SignalBatch
from ._dynamics import DriveTrain
from ._generator import _cases, sensor_channel, simulate_cases, validate_config
from ._geometry import GearPair

__all__ = [
    "simulate_gfd_twin",
    "twin_config",
    "gfd_load_torque",
    "gfd_slip_speed",
    "TWIN_CONFIG_PATH",
    "GFD_TWIN_LOADS",
]

TWIN_CONFIG_PATH = Path(__file__).with_name("gfd_twin.json")
#: The load levels of the recording, % of the brake's full scale.
GFD_TWIN_LOADS = tuple(range(0, 100, 10))
#: Nominal input-shaft speed (Hz), teeth of the input pinion and of the gear.
NOMINAL_SPEED_HZ = 30.0
Z1, Z2 = 32, 80
#: Output (gear-shaft) torque at 100 % load on top of the drag, N m.
FULL_SCALE_TORQUE_NM = 10.0
#: Output torque at 0 % load (brake residual drag, bearings, seals), N m.
DRAG_TORQUE_NM = 1.0
#: Motor slip per N m of output torque (induction motor, linear region).
SLIP_PER_NM = 5.1e-4
# keys that simulate_gfd_twin sets itself; ``config`` may not override them
_RESERVED = ("seed", "n_samples", "repetitions", "speeds", "loads", "fault_types", "severities")
# sub-dicts of the configuration that ``config`` updates key by key
_MERGED = ("pair", "drive", "scatter", "fault_options")
_FAULT_NAMES = {"healthy": ("healthy", 0, "h"), "chip": ("broken_tooth", 1, "b")}


def twin_config():
    """The twin's simulator configuration (a copy of ``gfd_twin.json``)."""
    return json.loads(TWIN_CONFIG_PATH.read_text())


def gfd_load_torque(load):
    """Output torque in N m for a load in % : ``DRAG + FULL_SCALE * load / 100``.

    0 % is 1 N m (drag: the teeth stay loaded), 90 % is 10 N m.
    """
    return DRAG_TORQUE_NM + FULL_SCALE_TORQUE_NM * float(load) / 100.0


def gfd_slip_speed(load):
    """Input-shaft speed in Hz at a load in %: 30 Hz less the motor slip.

    The slip is proportional to the torque, ``s = SLIP_PER_NM * T``: 0.051 %
    at 0 % load (drag only), 0.51 % at 90 %.  At fs = 12900 Hz this gives
    430.22 samples per revolution at 0 % and 432.20 at 90 %, the trend that
    the recording shows (430.2 to 432.1-432.3, ``data/cards/gfd.md``).
    """
    return NOMINAL_SPEED_HZ * (1.0 - SLIP_PER_NM * gfd_load_torque(load))


def _check_loads(loads):
    if isinstance(loads, (str, bytes)) or np.ndim(loads) == 0:
        loads = [loads]
    loads = list(loads)
    if not loads:
        raise ParameterError("'loads' is empty; give at least one load in % (0, 10, ..., 90 as recorded).")
    out = []
    for v in loads:
        ok = isinstance(v, numbers.Real) and not isinstance(v, bool) and np.isfinite(v) and float(v).is_integer()
        if not ok or not 0 <= float(v) <= 100:
            raise ParameterError(
                f"Invalid load {v!r} in 'loads': give whole percentages in 0..100 "
                f"(the recording has {', '.join(map(str, GFD_TWIN_LOADS))})."
            )
        out.append(int(v))
    dup = sorted({v for v in out if out.count(v) > 1})
    if dup:
        raise ParameterError(f"'loads' lists the load(s) {dup} more than once; each load once.")
    return out


def _check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ParameterError(f"{name!r} must be an integer >= {minimum}, got {value!r}.")
    return int(value)


def _load_seed(seed, load):
    """Seed of one load's grid: depends on (seed, load) only, not on the other loads."""
    return int(np.random.SeedSequence([seed, load]).generate_state(1, np.uint32)[0])


def simulate_gfd_twin(*, loads: int | Sequence[int] = GFD_TWIN_LOADS, repetitions: int = 3, n_samples: int = 4300,
                      seed: int = 0, config: dict[str, Any] | None = None, slip: bool = True,
                      progress: bool = False) -> SignalBatch:
    """Simulate the GFD gearbox, healthy and with a broken pinion tooth, at GFD load levels.

    The configuration is ``gfd_twin.json`` (an ordinary generator
    configuration); per load it fixes the output torque and the input speed,
    and the whole set is integrated as one batch by the generator's
    integrator.  The metadata follow :func:`gearpipe.io.read_gfd`.

    Parameters
    ----------
    loads : int or sequence of int, default=(0, 10, ..., 90)
        Loads in % of full scale (whole numbers in 0..100; the recording has
        0..90 in steps of 10).  Torque mapping: :func:`gfd_load_torque`.
    repetitions : int, default=3
        Signals per (state, load), each with the generator's scatter (random
        mesh phase, 2 % mesh stiffness, 10 % damping ratio, 2 % torque,
        0.03 % speed).
    n_samples : int, default=4300
        Samples per signal (4300 at fs = 12900 Hz is about 10 revolutions,
        the ``window=4300`` of a windowed GFD import).
    seed : int, default=0
        Seed; each load's grid gets its own seed from ``(seed, load)``, so a
        load's signals do not depend on the other loads requested.
    config : dict or None
        Keys overriding ``gfd_twin.json`` (e.g. ``{"fs": 25600.0}``,
        ``{"backlash": 5e-5}``, ``{"fault_options": {"chip": {"width_fraction": 0.5}}}``);
        ``pair``, ``drive``, ``scatter`` and ``fault_options`` update key by
        key (``{"pair": {"face_width": 0.02}}`` changes only the face width).
        The keys this function sets (seed, n_samples, repetitions, speeds,
        loads, fault_types, severities) are refused; unknown keys raise as in
        the generator.
    slip : bool, default=True
        Model the motor slip (:func:`gfd_slip_speed`): the input speed falls
        from 29.985 Hz at 0 % to 29.847 Hz at 90 %, so ``samples_per_rev``
        rises from 430.2 to 432.2 as in the recording.  False runs every load
        at 30 Hz exactly (430.0 samples per revolution).
    progress : bool, default=False
        Show a progress bar over integration batches.

    Returns
    -------
    SignalBatch
        Signals (n_signals, n_samples), float32, acceleration in m/s^2 of
        the pinion bearing along the line of action (6-DOF model); ``fs`` 12900 Hz;
        ``speed`` (per sample, Hz) and ``tach`` (once per input revolution).
        Rows are ordered healthy then broken tooth, by load, by repetition.
        Metadata as :func:`read_gfd`: ``signal_id`` = ``recording_id`` like
        ``'twin_h30hz50_r00'`` (one simulated signal = one recording),
        ``fault_type`` 'healthy' / 'broken_tooth', ``severity`` 0 / 1,
        ``severity_value`` (mm of lost contact length: the whole active
        profile, 8.19 mm, for the broken tooth; 0 healthy), ``speed_hz`` 30
        (nominal), ``load`` in %, ``mesh_hz`` 960 (nominal), ``condition``
        ``'load50'``, ``z1`` 32, ``samples_per_rev`` = fs / actual mean speed,
        ``speed_hz_est`` the actual mean speed (fs is known here),
        ``source_file`` 'gfd_twin.json', ``n_samples_file`` = n_samples; then
        the simulator's own columns: ``torque_nm`` (output torque after
        scatter), ``sim_condition`` (the generator's condition name),
        ``speed_profile``, ``repetition``, ``phase`` (rad),
        ``stiffness_scale``, ``damping_ratio``.

    Raises
    ------
    ParameterError
        Naming a bad load, ``repetitions``, ``n_samples``, ``seed``, a
        reserved or unknown ``config`` key, or any invalid configuration value.

    Notes
    -----
    Physics choices (the gearbox's drawings are not in hand; every value is
    a plausible assumption for a bench-top SpectraQuest-class rig, not a
    documented specification):

    * Geometry: standard 20 deg involute spur gears, z1 = 32 (input) and
      z2 = 80, module 1.5875 mm (16 diametral pitch, stock inch gearing of a
      US-built rig) and face width 12.7 mm (1/2 in): pitch diameters 50.8
      and 127 mm, centre distance 88.9 mm, contact ratio 1.75, mean mesh
      stiffness about 2.0e8 N/m (the brief's 1e8-5e8 N/m range).  Bores of
      3/4 in and 1 in.
    * Masses and inertias (steel plates plus hubs and shafts): pinion
      1e-4 kg m^2, gear 2.6e-3 kg m^2; translational masses 0.6 and 1.8 kg
      (gear plus the share of its shaft carried by the bearings); motor
      rotor with coupling 5e-3 kg m^2 (a 1-3 hp four-pole motor); brake side
      5e-3 kg m^2.  Drive train (shafts 1e5 N m/rad, bearings 1e8 N/m,
      20 Hz speed control), damping ratio 0.07, pinion-bearing sensor and
      6-DOF model are the generator's defaults (Chaari et al.).
    * Sampling: fs = 430 x 30 Hz = 12900 Hz, so 430 samples per nominal
      revolution like the recording (whose fs is undocumented).
    * Load: the output (gear-shaft) torque is ``1 + 10 * load / 100`` N m
      (:func:`gfd_load_torque`): 1 N m of drag at 0 % keeps the teeth
      loaded, 10 N m at 90 % (about 4 N m, 0.75 kW on the 30 Hz input,
      a third of a small rig motor's rating).  Without backlash the model is
      linear in the torque, so the simulated level grows about tenfold from
      0 % to 90 %.
    * Slip: speed = 30 Hz x (1 - 5.1e-4 / (N m) x torque)
      (:func:`gfd_slip_speed`).  The coefficient and the drag are chosen so
      that samples_per_rev follows the recording's 430.2 -> 432.2 trend;
      the slip itself (0.5 % at a third of motor rating) is typical of an
      induction motor.
    * Broken tooth: the 'chip' fault at severity fraction 1 removes the
      whole active profile of pinion tooth 0 over the full face width.
    * Scatter: the generator's usual values except the speed, reduced from
      1 % to 0.03 %: a motor at fixed supply frequency holds its speed to
      within its slip, and the recording's samples_per_rev scatters by about
      0.1 around its trend.
    * Not modelled (sim-to-real gaps to expect): the transmission path to
      the casing accelerometers, measurement noise, the second gear stage
      and bearings of the rig, manufacturing errors and backlash.

    Examples
    --------
    >>> batch = simulate_gfd_twin(loads=[0, 90], repetitions=1)  # doctest: +SKIP
    >>> batch.meta[["signal_id", "condition", "samples_per_rev"]]  # doctest: +SKIP
    """

    loads = _check_loads(loads)
    repetitions = _check_int("repetitions", repetitions, 1)
    n_samples = _check_int("n_samples", n_samples, 64)
    seed = _check_int("seed", seed, 0)
    if not isinstance(slip, (bool, np.bool_)):
        raise ParameterError(f"'slip' must be True or False, got {slip!r}.")
    base = twin_config()
    if config is not None:
        if not isinstance(config, Mapping):
            raise ParameterError(f"'config' must be a dict of configuration keys or None, got {type(config).__name__}.")
        reserved = sorted(set(config) & set(_RESERVED))
        if reserved:
            raise ParameterError(
                f"'config' may not set {reserved}: simulate_gfd_twin sets them (use its loads=, repetitions=, "
                "n_samples= and seed= arguments; the classes are fixed to healthy and broken tooth)."
            )
        for key, value in copy.deepcopy(dict(config)).items():
            # the sub-dicts merge key by key: {"pair": {"face_width": 0.02}} changes only the face width
            if key in _MERGED and isinstance(value, Mapping) and isinstance(base.get(key), Mapping):
                base[key] = {**base[key], **value}
            else:
                base[key] = value
    base.update(n_samples=n_samples, repetitions=repetitions)

    per_load = []
    for load in loads:
        speed = gfd_slip_speed(load) if slip else NOMINAL_SPEED_HZ
        cfg = dict(copy.deepcopy(base), seed=_load_seed(seed, load), speeds=[speed], loads=[gfd_load_torque(load)])
        per_load.append((load, validate_config(cfg)))
    first = per_load[0][1]
    pair = GearPair.from_dict(first["pair"])
    drive = DriveTrain(**first["drive"])
    if (pair.z1, pair.z2) != (Z1, Z2):
        raise ParameterError(f"The GFD twin is a {Z1}:{Z2} stage; 'config' set z1={pair.z1}, z2={pair.z2}.")

    # every load's grid, in the row order healthy / broken, load, repetition
    items = [(load, case, row) for load, cfg in per_load for case, row in _cases(cfg, pair)]
    items.sort(key=lambda it: (it[2]["severity"], loads.index(it[0]), it[2]["repetition"]))
    cases = [case for _, case, _ in items]
    fs = float(first["fs"])
    acc, speed, tach, substeps = simulate_cases(pair, drive, cases, first, progress=progress,
                                                desc="simulate GFD twin")

    rows = []
    for load, _, row in items:
        fault_type, severity, kind = _FAULT_NAMES[row["fault_type"]]
        rid = f"twin_{kind}30hz{load}_r{row['repetition']:02d}"
        actual = float(row["speed_hz"])
        rows.append({
            "signal_id": rid,
            "recording_id": rid,
            "fault_type": fault_type,
            "severity": severity,
            "severity_value": float(row["severity_value"]),
            "speed_hz": NOMINAL_SPEED_HZ,
            "load": float(load),
            "mesh_hz": NOMINAL_SPEED_HZ * Z1,
            "condition": f"load{load}",
            "z1": float(Z1),
            "samples_per_rev": fs / actual,
            "speed_hz_est": actual,
            "source_file": TWIN_CONFIG_PATH.name,
            "n_samples_file": n_samples,
            "torque_nm": float(row["load"]),
            "sim_condition": row["condition"],
            "speed_profile": row["speed_profile"],
            "repetition": int(row["repetition"]),
            "phase": float(row["phase"]),
            "stiffness_scale": float(row["stiffness_scale"]),
            "damping_ratio": float(row["damping_ratio"]),
        })
    meta = pd.DataFrame(rows)
    units = {"signals": "m/s^2", "load": "%", "torque_nm": "N m (output torque)", "speed": "Hz (input shaft)",
             "severity_value": "mm (lost contact length of pinion tooth 0)"}
    generator = copy.deepcopy(first)
    generator.pop("seed"), generator.pop("speeds"), generator.pop("loads")
    generator["pair"], generator["drive"] = pair.to_dict(), drive.to_dict()
    info = {
        "kind": "simulated",
        "twin_of": "gfd",
        "card": "data/cards/gfd.md",
        "generator": generator,
        "per_load": [{"load": load, "seed": cfg["seed"], "speed_hz": cfg["speeds"][0], "torque_nm": cfg["loads"][0]}
                     for load, cfg in per_load],
        "seed": seed,
        "slip": bool(slip),
        "torque_mapping": {"drag_nm": DRAG_TORQUE_NM, "full_scale_nm": FULL_SCALE_TORQUE_NM},
        "slip_per_nm": SLIP_PER_NM if slip else 0.0,
        "substeps": substeps,
        "gearpipe_version": __version__,
    }
    return SignalBatch(signals=acc, fs=fs, meta=meta, speed=speed, tach=tach,
                       channels=[sensor_channel(first)],
                       units=units, info=info)
