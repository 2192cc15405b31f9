"""In-model candidate effects: differences inside the mesh, applied by re-simulating.

The post-processing effects of :mod:`gearpipe.gap._effects` act on a finished
signal; a tip relief, backlash, another mesh damping, another model of the
drive train or another fault geometry change the excitation and the dynamic
response, and only the simulator computes them.  An in-model effect is an
:class:`~gearpipe.gap.Effect` whose ``apply`` **re-simulates** the batch: it
takes the simulator configuration the batch records (``info['generator']``,
written by :func:`gearpipe.simulate.generate_batch` and
:func:`gearpipe.simulate.simulate_gfd_twin`), changes the option the effect
names, simulates the batch's own cases again on the batched simulator (the
compiled RK4 kernel; every case keeps its seed, speed, load and scatter, so
the signal ids map one to one) and returns the new signals.  The calibrator
(:func:`~gearpipe.gap.calibrate_effect`) fits them with the same emulator as
the post-processing effects; because one evaluation is a simulation, it
searches on at most ``search_rows`` of the simulated signals (spread over the
grid) and computes the final gap on all of them.

Every in-model effect is a no-op at the simulation's own value (its
parameters then give the batch's configuration back, and the batch is
returned unchanged, not simulated again).  A re-simulation must come first:
a batch that already carries post-processing effects is refused, since they
would be lost.  The batch returned records the changed configuration, so a
second in-model effect re-simulates with both changes.

:meth:`InModelEffect.describe` gives the change in words for the verdict
("re-simulate with a linear tip relief of 10.2 um over 3.1 mm on both gears").
"""
from __future__ import annotations

import abc
import copy
import dataclasses
from typing import Any

import numpy as np
import pandas as pd

from .._validation import ParameterError
from ._effects import Effect, register_effect
from ..io._dataset import SignalBatch

__all__ = ["InModelEffect", "MeshTipRelief", "MeshBacklash", "MeshDamping", "DynamicModel", "FaultGeometry",
           "MeshToothErrors", "resimulate", "generator_config"]

# the models an in-model candidate may switch to, by index (the integer parameter of DynamicModel)
_MODELS = ("1dof", "2dof-torsion", "4dof", "6dof", "8dof")


def generator_config(batch, name="the re-simulation"):
    """The simulator configuration a batch records, or a clear error when it records none."""
    gen = (batch.info or {}).get("generator")
    if not isinstance(gen, dict) or "pair" not in gen:
        raise ParameterError(
            f"{name} needs the simulator configuration of the batch (info['generator'], written by "
            "gearpipe.simulate.generate_batch and simulate_gfd_twin), which this batch does not hold: it is a "
            "recording or was built by hand. In-model effects apply to simulated batches only."
        )
    effects = [e.get("name") for e in batch.info.get("effects", []) if not e.get("resimulated")]
    if effects:
        raise ParameterError(
            f"{name} would re-simulate a batch that already carries the post-processing effects {effects}, "
            "and lose them: apply in-model effects first."
        )
    return copy.deepcopy(gen)


def resimulate(batch: SignalBatch, changes: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any], str]:
    """The signals of ``batch`` simulated again with its configuration changed by ``changes``.

    Parameters
    ----------
    batch : SignalBatch
        A simulated batch (``info['generator']``), possibly a subset of its
        grid; its ``meta['signal_id']`` picks the cases.
    changes : dict
        Configuration keys and their new values (``relief``, ``backlash``,
        ``damping_ratio``, ``model``, ``severities``, ``fault_options``, ...).

    Returns
    -------
    signals : ndarray of shape (n_signals, n_samples)
        float64, in the batch's row order.
    config : dict
        The changed configuration (for the new batch's ``info['generator']``).
    channel : str
        The sensor channel of the changed model.

    Raises
    ------
    ParameterError
        If the batch records no configuration, carries post-processing
        effects, the changed configuration is invalid, or a signal id is not
        in the configuration's grid.
    """
    from ..simulate._generator import sensor_channel, simulate_cases

    config = generator_config(batch)
    config.update(copy.deepcopy(changes))
    if batch.info.get("twin_of") == "gfd":
        return _resimulate_twin(batch, config, batch.meta["signal_id"].astype(str).tolist())
    pair, drive, config, cases = _batch_cases(batch, config)
    acc, _, _, _ = simulate_cases(pair, drive, cases, config)
    return acc.astype(np.float64), config, sensor_channel(config)


def _batch_cases(batch: SignalBatch, config: dict[str, Any]) -> tuple[Any, Any, dict[str, Any], list[Any]]:
    """The simulator's cases of a batch's rows under a generator configuration.

    Parameters
    ----------
    batch : SignalBatch
        A simulated batch, possibly a subset of its grid; its
        ``meta['signal_id']`` picks the cases.
    config : dict
        A generator configuration (the batch's own, possibly changed).

    Returns
    -------
    pair, drive, config, cases
        The ``GearPair``, the ``DriveTrain``, the validated configuration and
        one ``Case`` per row of ``batch``, in row order.

    Raises
    ------
    ParameterError
        If the configuration is invalid or a signal id is not in its grid.
    """
    from ..simulate._dynamics import DriveTrain
    from ..simulate._generator import _cases, validate_config
    from ..simulate._geometry import GearPair

    config = validate_config(config)
    pair = GearPair.from_dict(config["pair"])
    by_id = {row["signal_id"]: case for case, row in _cases(config, pair)}
    ids = batch.meta["signal_id"].astype(str).tolist()
    missing = [i for i in ids if i not in by_id]
    if missing:
        raise ParameterError(f"The batch's signal ids {missing[:5]} are not in the grid of its configuration; "
                             "a re-simulation needs the batch as the generator wrote it (or a subset).")
    return pair, DriveTrain(**config["drive"]), config, [by_id[i] for i in ids]


def _resimulate_twin(batch, config, ids):
    """The GFD twin's rows again, through simulate_gfd_twin with the changed configuration."""
    from ..simulate._generator import sensor_channel
    from ..simulate._twin import _RESERVED, simulate_gfd_twin

    info = batch.info
    loads = sorted({int(p["load"]) for p in info.get("per_load", [])} & set(batch.meta["load"].astype(int)))
    reps = int(batch.meta["repetition"].max()) + 1
    out = simulate_gfd_twin(loads=loads, repetitions=reps, n_samples=batch.n_samples, seed=int(info["seed"]),
                            slip=bool(info.get("slip", True)), progress=False,
                            config={k: v for k, v in config.items() if k not in _RESERVED})
    pos = {sid: i for i, sid in enumerate(out.meta["signal_id"].astype(str))}
    missing = [i for i in ids if i not in pos]
    if missing:
        raise ParameterError(f"The twin's signal ids {missing[:5]} were not simulated again; re-simulate the "
                             "twin as simulate_gfd_twin wrote it.")
    gen = dict(out.info["generator"])
    return np.asarray(out.signals, dtype=np.float64)[[pos[i] for i in ids]], gen, sensor_channel(gen)


class InModelEffect(Effect):
    """Base of the effects applied by re-simulating (see the module docstring).

    Subclasses define ``bounds`` like every effect and ``_changes(config)``:
    the configuration keys to set, given the batch's configuration.

    Attributes
    ----------
    search_rows : int
        Most simulated signals the calibrator re-simulates per evaluation.
    """

    resimulates = True
    search_rows = 16

    @abc.abstractmethod
    def _changes(self, config):
        """The configuration keys to set, given the batch's configuration."""

    def changed(self, config: dict[str, Any]) -> bool:
        """Whether the effect changes ``config`` (False: the batch is returned as it is).

        Parameters
        ----------
        config : dict
            The simulation's generator configuration.

        Returns
        -------
        bool
        """
        changes = self._changes(copy.deepcopy(config))
        return any(config.get(k) != v for k, v in changes.items())

    def describe(self, config: dict[str, Any] | None = None) -> str:
        """The change in words, for 're-simulate with ...'.

        Parameters
        ----------
        config : dict or None, default=None
            The simulation's generator configuration (for lengths in mm).

        Returns
        -------
        str
        """
        return self._describe(config)

    def _describe(self, config):
        return ", ".join(f"{k}={v:.3g}" for k, v in self.get_params().items() if isinstance(v, float))

    def guess(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """Start values from the simulation's own configuration: the search starts at no change.

        Parameters
        ----------
        sim_batch : SignalBatch
            The simulation (its ``info['generator']`` holds the configuration).
        real_batch : SignalBatch
            The recording (not read).

        Returns
        -------
        dict
            Parameter name -> start value; ``{}`` when the configuration lacks it.
        """
        return self._guess((sim_batch.info or {}).get("generator") or {})

    def _guess(self, gen):
        return {}

    def apply(self, batch: SignalBatch, *, random_state: int | np.random.Generator | None = None) -> SignalBatch:
        """Return the batch re-simulated with the effect; ``batch`` is not modified.

        Parameters
        ----------
        batch : SignalBatch
            A simulated batch with ``info['generator']``.
        random_state : None, int or numpy.random.Generator, default=None
            Unused: the simulation's own seeds set its scatter.

        Returns
        -------
        SignalBatch
            The same rows re-simulated (same dtype), ``info['generator']``
            the changed configuration, ``info['effects']`` extended by this
            effect (marked ``resimulated``).

        Raises
        ------
        ParameterError
            If a parameter is out of its bounds, the batch records no
            simulator configuration or already carries post-processing effects.
        """
        from .._validation import validate_type
        from ..io import SignalBatch
        from ._effects import _plain

        validate_type("batch", batch, SignalBatch)
        self._check_params()
        config = generator_config(batch, type(self).__name__)
        info = dict(batch.info)
        info["effects"] = list(batch.info.get("effects", [])) + [
            {"name": type(self).__name__, "params": {k: _plain(v) for k, v in self.get_params().items()},
             "resimulated": True}]
        channels = list(batch.channels)
        if self.changed(config):
            signals, info["generator"], channel = resimulate(batch, self._changes(copy.deepcopy(config)))
            signals = signals.reshape(batch.signals.shape)
            channels = [channel] + channels[1:]
        else:  # the simulation's own configuration: nothing to simulate
            signals = np.array(batch.signals, copy=True)
        return dataclasses.replace(
            batch, signals=np.asarray(signals, dtype=batch.signals.dtype), meta=batch.meta.copy(),
            speed=None if batch.speed is None else np.array(batch.speed, copy=True),
            tach=None if batch.tach is None else [np.array(t, copy=True) for t in batch.tach],
            channels=channels, units=dict(batch.units), info=info)

    def _apply(self, x, batch, rng):  # apply() is overridden; kept for the Effect protocol
        return resimulate(batch, self._changes(generator_config(batch, type(self).__name__)))[0].reshape(x.shape)


def _active_half(config):
    from ..simulate._geometry import GearPair

    pair = GearPair.from_dict(config["pair"])
    return 0.5 * (pair.end_of_contact - pair.start_of_contact)


def _static_deflection(config, meta=None):
    """Static mesh deflection F / k_mean (m) at the batch's median load, or None when the load is not a number."""
    from ..simulate._geometry import GearPair
    from ..simulate._mesh_stiffness import mesh_stiffness

    try:
        pair = GearPair.from_dict(config["pair"])
        column = next((c for c in ("torque_nm", "load") if meta is not None and c in meta), None)  # the twin: %
        if column is not None:
            load = float(np.median(meta[column].astype(float)))
        else:
            load = float(config["loads"][0])
    except (KeyError, TypeError, ValueError, IndexError):
        return None
    k_mean = float(mesh_stiffness(pair, np.linspace(0, 2 * np.pi / pair.z1, 512, endpoint=False)).mean())
    return abs(load) / pair.base_radius2 / k_mean


def _effective_length(length, amount_um, delta):
    """The length r (1 - delta / S) of a linear relief over which the tip carries no static load, m."""
    return length * (1 - delta / (amount_um * 1e-6))


@register_effect
class MeshTipRelief(InModelEffect):
    """The simulator's tip relief (seed 000 section 4), in the transmission error e(t).

    Parameters
    ----------
    amount_um : float, default=0.0
        Material removed at the tip, S, in um along the line of action; 0 is
        no relief (a no-op on a simulation without one).
    length_fraction : float, default=0.4
        Relief length r as a share of half the active line of action (the
        simulator's upper limit).
    kind : {'linear', 'parabolic'}, default='linear'
    on : {'both', 'pinion', 'gear'}, default='both'
    """

    bounds = {"amount_um": (0.0, 40.0), "length_fraction": (0.05, 1.0)}
    benchmark_ranges = {"amount_um": ((3.0, 6.0), (6.0, 12.0), (12.0, 25.0)),
                        "length_fraction": ((0.2, 0.7),) * 3}
    # the basin is narrower than the emulator resolves (10 um over 3 mm, 36 a side: 3 % off in the length
    # leaves 0.3 of the gap, 6 % off in the amount a domain AUC of 0.98): a local search of the measure ends it
    local_share = 0.25

    def __init__(self, amount_um: float = 0.0, length_fraction: float = 0.4, kind: str = "linear",
                 on: str = "both") -> None:
        self.amount_um = amount_um
        self.length_fraction = length_fraction
        self.kind = kind
        self.on = on

    def _changes(self, config):
        if config.get("corrections"):
            raise ParameterError("MeshTipRelief: the simulation varies the relief by class ('corrections'); "
                                 "it cannot be set for the whole batch.")
        if self.amount_um <= 0:
            return {"relief": None}
        length = self.length_fraction * _active_half(config) * (1 - 1e-9)
        return {"relief": {"amount": self.amount_um * 1e-6, "length": float(length), "kind": self.kind,
                           "on": self.on}}

    def _describe(self, config):
        if config is None:
            return (f"a {self.kind} tip relief of {self.amount_um:.3g} um ({self.length_fraction:.2f} of half the "
                    f"active profile) on {self.on} gear(s)")
        length = self.length_fraction * _active_half(config)
        text = (f"a {self.kind} tip relief of {self.amount_um:.3g} um over {length * 1e3:.2f} mm "
                f"({self.length_fraction:.2f} of half the active profile) on {self.on} gear(s)")
        delta = _static_deflection(config)
        if self.kind == "linear" and delta is not None and self.amount_um * 1e-6 > delta:
            text += (f"; the tip out of load over r(1 - delta/S) = {_effective_length(length, self.amount_um, delta) * 1e3:.2f}"
                     f" mm at the static mesh deflection delta = {delta * 1e6:.2f} um")
        return text

    def scan_start(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """Where a second search starts when the relief leads a ranking: a scan of the mesh lines.

        :func:`~gearpipe.gap._relief_scan.relief_scan` (about 800
        re-simulated pairs of signals); the ranking calls it only for a
        leading relief (see :func:`~gearpipe.gap.rank_effects`).

        Parameters
        ----------
        sim_batch : SignalBatch
            The simulation whose signals are re-simulated.
        real_batch : SignalBatch
            The recording whose mesh lines are matched.

        Returns
        -------
        dict
            Start values of ``amount_um`` and ``length_fraction``; ``{}``
            where there is nothing to scan.
        """
        from ._relief_scan import relief_scan

        return relief_scan(self, sim_batch, real_batch)

    # amounts tried on each side of the fit along the ridge, and the span of lengths searched around the ridge's
    _RIDGE_FACTORS = (0.5, 2.0)
    _RIDGE_SPAN = 0.15

    def ridge_points(self, config: dict[str, Any], meta: pd.DataFrame | None = None) -> dict[str, Any]:
        """Where to look along the ridge of a linear relief: another amount, the length out of load kept.

        Where a linear relief of amount S over a length r exceeds the static
        mesh deflection delta, the relieved tip carries no static load over
        r (1 - delta / S), and the vibration sees mostly that length: (S, r)
        pairs on that curve differ little.  For the amount halved and
        doubled, the length that keeps r (1 - delta / S) is searched within
        15 % (the curve is an approximation) by the identification check of
        :func:`~gearpipe.gap._calibrate.unidentified_params`.

        Parameters
        ----------
        config : dict
            The simulation's generator configuration.
        meta : pandas.DataFrame or None, default=None
            The batch's metadata (its median ``torque_nm``, else ``load``, in
            N m sets delta; without it the configuration's first load).

        Returns
        -------
        dict
            ``{'amount_um': [(fixed, 'length_fraction', (low, high)), ...]}``:
            per moved amount the fixed parameters and the interval of the
            parameter searched; ``{}`` for a parabolic relief, no relief, or
            an amount not above delta.
        """
        delta = _static_deflection(config, meta)
        half = _active_half(config)
        S = float(self.amount_um)
        if self.kind != "linear" or delta is None or S * 1e-6 <= delta:
            return {}
        target = _effective_length(self.length_fraction * half, S, delta)
        (a_lo, a_hi), (l_lo, l_hi) = self.bounds["amount_um"], self.bounds["length_fraction"]
        groups = []
        for f in self._RIDGE_FACTORS:
            S2 = float(np.clip(S * f, a_lo, a_hi))
            if S2 * 1e-6 <= delta or S2 == S:
                continue
            r2 = target / (1 - delta / (S2 * 1e-6)) / half
            span = (float(np.clip(r2 * (1 - self._RIDGE_SPAN), l_lo, l_hi)),
                    float(np.clip(r2 * (1 + self._RIDGE_SPAN), l_lo, l_hi)))
            groups.append(({"amount_um": S2}, "length_fraction", span))
        return {"amount_um": groups} if len(groups) == len(self._RIDGE_FACTORS) else {}


@register_effect
class MeshBacklash(InModelEffect):
    """Backlash: tooth separation and back-flank contact in the mesh (the simulator's ``backlash``).

    Parameters
    ----------
    backlash_um : float, default=0.0
        Total backlash in um; 0 keeps every pair in contact (no backlash).
    """

    bounds = {"backlash_um": (0.0, 500.0)}
    log_params = ("backlash_um",)
    benchmark_ranges = {"backlash_um": ((5.0, 20.0), (20.0, 80.0), (80.0, 300.0))}

    def __init__(self, backlash_um: float = 0.0) -> None:
        self.backlash_um = backlash_um

    def _changes(self, config):
        return {"backlash": None if self.backlash_um <= 0 else self.backlash_um * 1e-6}

    def _describe(self, config):
        return f"a backlash of {self.backlash_um:.3g} um"


@register_effect
class MeshDamping(InModelEffect):
    """Another mesh damping ratio (seed 001 section 2.1.3: 0.02-0.1 typical).

    Parameters
    ----------
    damping_ratio : float, default=0.07
        The mesh damping ratio of every case (its scatter kept); the
        simulation's own value is a no-op (:meth:`guess` starts there).
    """

    bounds = {"damping_ratio": (0.005, 0.5)}
    benchmark_ranges = {"damping_ratio": ((0.035, 0.05), (0.02, 0.03), (0.008, 0.015))}

    def __init__(self, damping_ratio: float = 0.07) -> None:
        self.damping_ratio = damping_ratio

    def _guess(self, gen):
        # The simulation's own damping ratio: the search starts at no change.
        value = gen.get("damping_ratio")
        lo, hi = self.bounds["damping_ratio"]
        return {"damping_ratio": float(value)} if isinstance(value, (int, float)) and lo <= value <= hi else {}

    def _changes(self, config):
        return {"damping_ratio": float(self.damping_ratio)}

    def _describe(self, config):
        return f"a mesh damping ratio of {self.damping_ratio:.3g}"


@register_effect
class DynamicModel(InModelEffect):
    """Another model of the family (seed 001 Tables 1-2): 1-DOF, 2-DOF torsion, 4-, 6- or 8-DOF.

    Parameters
    ----------
    model_index : int, default=0
        Index in ('1dof', '2dof-torsion', '4dof', '6dof', '8dof'); the
        simulation's own model is a no-op (:meth:`guess` starts there).
        The 6- and 8-DOF models return the bearing acceleration at the
        configured sensor, the others the line-of-action acceleration.
    """

    bounds = {"model_index": (0, len(_MODELS) - 1)}
    integer_params = ("model_index",)

    def __init__(self, model_index: int = 0) -> None:
        self.model_index = model_index

    @property
    def model(self) -> str:
        """The model's name."""
        return _MODELS[int(self.model_index)]

    def _guess(self, gen):
        # The simulation's own model: the search starts at no change.
        model = gen.get("model")
        return {"model_index": _MODELS.index(model)} if model in _MODELS else {}

    def _changes(self, config):
        return {"model": self.model}

    def _describe(self, config):
        return f"the {self.model} model"


@register_effect
class FaultGeometry(InModelEffect):
    """Another size and extent of the simulated faults (the simulator's fault options).

    Parameters
    ----------
    size_scale : float, default=1.0
        Factor on every fault severity fraction (each kept at most 1, the
        largest fault the model supports): a crack deeper, a chip longer.
    extent : float, default=1.0
        Share of the face width the fault covers: a crack's ``extent``, a
        chip's ``width_fraction`` (a spall's width is its severity: unused).
    """

    bounds = {"size_scale": (0.2, 2.0), "extent": (0.05, 1.0)}

    def __init__(self, size_scale: float = 1.0, extent: float = 1.0) -> None:
        self.size_scale = size_scale
        self.extent = extent

    def _guess(self, gen):
        # The simulation's own extent (size scale 1): the search starts at no change.
        opts = gen.get("fault_options") or {}
        for ft, key in (("crack", "extent"), ("chip", "width_fraction")):
            if ft in gen.get("fault_types", ()) and key in opts.get(ft, {}):
                return {"extent": float(opts[ft][key])}
        return {}

    def _changes(self, config):
        sev = [min(1.0, float(s) * self.size_scale) for s in config["severities"]]
        opts = copy.deepcopy(config.get("fault_options") or {})
        for ft, key in (("crack", "extent"), ("chip", "width_fraction")):
            if ft in config["fault_types"]:
                if self.extent == 1.0 and key not in opts.get(ft, {}):
                    continue  # the default: no change
                opts.setdefault(ft, {})[key] = float(self.extent)
        changes = {"fault_options": opts}
        if self.size_scale != 1.0:
            changes["severities"] = sev
        return changes

    def _describe(self, config):
        return f"fault sizes x {self.size_scale:.3g}, over {self.extent:.2f} of the face width"


@register_effect
class MeshToothErrors(InModelEffect):
    """Per-tooth pitch (spacing) errors of both wheels in the mesh (the simulator's ``tooth_errors``).

    Each tooth's flank is offset along the line of action by a seeded
    random pattern of zero mean and RMS ``pitch_rms_um`` (pinion and gear,
    :class:`~gearpipe.simulate.ToothErrors`), which shifts the static
    transmission error e(t) of every tooth pair: the mesh harmonics gain
    sidebands at the shaft orders of both wheels, computed by the dynamics
    (unlike the post-processing :class:`~gearpipe.gap.ToothProfileErrors`,
    which modulates a finished signal).

    Parameters
    ----------
    pitch_rms_um : float, default=0.0
        RMS of the pitch deviations in um; 0 is every tooth exact (a no-op
        on a simulation without tooth errors).
    profile_ratio : float, default=0.0
        RMS of the per-tooth profile-slope deviations as a share of
        ``pitch_rms_um`` (not fitted: the two excite the same sidebands).
    seed : int, default=0
        Seed of the pattern (not fitted: a random gear is another gear; one
        pattern is kept so that only the amount is searched).
    on : {'both', 'pinion', 'gear'}, default='both'
        Which wheels carry the errors.
    """

    bounds = {"pitch_rms_um": (0.0, 30.0)}
    log_params = ("pitch_rms_um",)
    benchmark_ranges = {"pitch_rms_um": ((1.0, 3.0), (3.0, 8.0), (8.0, 20.0))}

    def __init__(self, pitch_rms_um: float = 0.0, profile_ratio: float = 0.0, seed: int = 0, on: str = "both") -> None:
        self.pitch_rms_um = pitch_rms_um
        self.profile_ratio = profile_ratio
        self.seed = seed
        self.on = on

    def _guess(self, gen):
        # The simulation's own random pitch errors (none: 0): the search starts at no change.
        spec = gen.get("tooth_errors")
        if spec is None:
            return {"pitch_rms_um": 0.0}
        if isinstance(spec, dict) and set(spec) <= {"pitch_rms_um", "profile_rms_um", "seed", "on"}:
            pitch = float(spec.get("pitch_rms_um", 0.0))
            lo, hi = self.bounds["pitch_rms_um"]
            if lo <= pitch <= hi:
                return {"pitch_rms_um": pitch}
        return {}

    def _changes(self, config):
        if self.pitch_rms_um <= 0:
            return {"tooth_errors": None}
        spec = {"pitch_rms_um": float(self.pitch_rms_um), "profile_rms_um": float(self.pitch_rms_um * self.profile_ratio),
                "seed": int(self.seed), "on": self.on}
        own = config.get("tooth_errors")
        if isinstance(own, dict) and {"pitch_rms_um": 0.0, "profile_rms_um": 0.0, "seed": 0, "on": "both", **own} == spec:
            spec = own  # the simulation's own errors, however spelt: no change
        return {"tooth_errors": spec}

    def _describe(self, config):
        profile = (f" and profile-slope errors of {self.pitch_rms_um * self.profile_ratio:.3g} um RMS"
                   if self.profile_ratio else "")
        return (f"per-tooth pitch errors of {self.pitch_rms_um:.3g} um RMS{profile} on {self.on} wheel(s) "
                f"(random pattern, seed {self.seed})")
