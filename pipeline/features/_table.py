"""One entry point from a dataset to a feature table: windows, feature families, settings.

A window is cut in samples (``window``) or, after order tracking, in
input-shaft revolutions (``window_revs``); then one or both feature
families are computed: the method paper's 20 decomposition features
(``'paper'``), and gear condition indicators on the time-synchronous average
of the window (``'indicators'``: FM0, FM4, M6A, M8A, NA4, NB4, ER, SLF, SI
and log sideband-to-mesh ratios averaged over the mesh harmonics;
``'sidebands'``: those ratios alone; ``'sideband_pattern'``: the same ratios at
each mesh harmonic apart, whose spread over the harmonics follows the shape of
the fault's once-per-revolution event). The table's ``attrs['features']`` holds
every setting, so a fitted model can extract the same features again from
raw signals (:func:`features_from_settings`).
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .._validation import ParameterError, check_option, ensure_int
from ._extract import extract_features
from ._indicators import (
    INDICATOR_NAMES,
    FlooredAmplitudeWarning,
    gear_indicators,
    mean_sideband_ratio_names,
    mean_sideband_ratios,
    mesh_harmonic_levels,
    mesh_level_names,
    _ratio_means,
    sideband_ratio_names,
    sideband_ratios,
    tsa_components,
)
from ._vector import CONDITION_COLUMNS, FEATURE_NAMES
from ..io._dataset import SignalBatch

__all__ = ["DEFAULT_FEATURES", "FEATURE_FAMILIES", "DECOMPOSE_INPUTS", "INDICATOR_PREFIX", "feature_table", "feature_columns",
           "features_from_settings", "usable_harmonics", "family_columns"]

FEATURE_FAMILIES = ("paper", "indicators", "sidebands", "sideband_pattern", "harmonics", "all", "scale_free")
#: Features that grow with the signal's level (sensor gain, transmission path, load): the
#: 'scale_free' family is 'all' without them (and without the sideband pattern).
LEVEL_FEATURES = ("c1_mean", "c1_std", "c1_rms", "c1_sqrt_amplitude", "c1_mean_abs", "c1_peak",
                  "c1_peak_to_peak", "c1_energy", "c2_energy", "ind_si")
#: The feature settings that won the cross-condition suite (benchmarks/new_conditions.py; README).
DEFAULT_FEATURES = {"features": "scale_free", "window_revs": 4, "samples_per_rev": 512, "method": "emd",
                    "n_components": 4}
#: What the paper family decomposes: the window, or its TSA residual / difference signal repeated.
DECOMPOSE_INPUTS = ("signal", "residual", "difference")
#: Prefix of the indicator family's columns in a feature table.
INDICATOR_PREFIX = "ind_"
#: Prefix of the mesh-harmonic levels (the 'harmonics' family) among the indicator columns.
_HARMONIC_PREFIX = INDICATOR_PREFIX + "mesh_level_h"
#: Prefix of the per-harmonic sideband ratios (the 'sideband_pattern' family) among the indicator columns.
_PATTERN_PREFIX = INDICATOR_PREFIX + "log_sbr_h"
_SIDEBANDS = (1, 2, 3)
#: Orders up to this share of samples_per_rev pass the order tracking's anti-alias filter.
_USABLE = 0.4
#: Samples of windows (about) in one streamed part of a long extraction: bounds its memory.
_STREAM_SAMPLES = 2**22


def feature_columns(table: pd.DataFrame) -> list[str]:
    """The feature columns of a feature table, in table order: the paper's 20 and the indicators present.

    Parameters
    ----------
    table : DataFrame
        A feature table (:func:`feature_table`).

    Returns
    -------
    list of str
        Column names.

    Raises
    ------
    ParameterError
        If the table holds none.
    """
    cols = [c for c in table.columns if c in FEATURE_NAMES or str(c).startswith(INDICATOR_PREFIX)]
    if not cols:
        raise ParameterError(
            f"The table holds no feature column (the paper's {FEATURE_NAMES[0]!r}... or '{INDICATOR_PREFIX}*'); "
            f"it has {list(table.columns)[:20]}. Make it with gearpipe features / feature_table.")
    return cols


def family_columns(table: pd.DataFrame, family: str) -> list[str]:
    """The columns of one feature family (:data:`FEATURE_FAMILIES`) in a feature table.

    Parameters
    ----------
    table : DataFrame
        A feature table.
    family : {'paper', 'indicators', 'sidebands', 'sideband_pattern', 'harmonics', 'all', 'scale_free'}
        The paper's 20 features, the gear condition indicators (with the
        mean sideband ratios), only the mean sideband ratios, the sideband
        ratios of each mesh harmonic (:func:`sideband_ratios`), only the
        mesh-harmonic levels (:func:`mesh_harmonic_levels`), all of them, or
        all but the sideband pattern without the features that scale with the
        signal's level (:data:`LEVEL_FEATURES`; the pattern left out because
        the cross-condition suite chose so, see the README).

    Returns
    -------
    list of str
        Column names, in table order.

    Raises
    ------
    ParameterError
        If the table holds no column of the family.
    """
    check_option("family", family, FEATURE_FAMILIES)
    cols = feature_columns(table)
    paper = [c for c in cols if c in FEATURE_NAMES]
    harm = [c for c in cols if str(c).startswith(_HARMONIC_PREFIX)]
    pattern = [c for c in cols if str(c).startswith(_PATTERN_PREFIX)]
    ind = [c for c in cols if str(c).startswith(INDICATOR_PREFIX) and c not in harm and c not in pattern]
    chosen = {"paper": paper, "indicators": ind, "harmonics": harm, "sideband_pattern": pattern,
              "all": paper + ind + pattern + harm,
              "scale_free": [c for c in paper + ind + harm if c not in LEVEL_FEATURES],
              "sidebands": [c for c in ind if c.startswith(INDICATOR_PREFIX + "log_sbr_mean")]}[family]
    if not chosen:
        raise ParameterError(f"The table holds no column of the {family!r} family; it has {cols}.")
    return chosen


def usable_harmonics(z: int, samples_per_rev: int, sidebands: Sequence[int] = _SIDEBANDS) -> tuple[int, ...]:
    """Mesh harmonics k whose sidebands k z +- max(sidebands) lie below the anti-alias limit.

    Parameters
    ----------
    z : int
        Tooth number of the monitored gear.
    samples_per_rev : int
        Angular samples per revolution of its shaft.
    sidebands : sequence of int
        Sideband orders that must fit around each harmonic.

    Returns
    -------
    tuple of int
        The usable harmonics, 1 first.
    """
    top = _USABLE * samples_per_rev - max(sidebands)
    k = int(top // z)
    if k < 1:
        raise ParameterError(
            f"samples_per_rev={samples_per_rev} keeps orders up to {_USABLE * samples_per_rev:g}, below the first "
            f"mesh order {z} and its sidebands: use at least {int(np.ceil((z + max(sidebands)) / _USABLE))}.")
    return tuple(range(1, k + 1))


def _teeth(batch, gear_teeth):
    """Teeth of the input-shaft gear: the argument, meta['z1'], the generator's configuration, or mesh_hz / speed_hz."""
    if gear_teeth is not None:
        return ensure_int("gear_teeth", gear_teeth, minimum=2)
    if "z1" in batch.meta.columns:
        z = np.unique(np.rint(pd.to_numeric(batch.meta["z1"], errors="coerce").to_numpy(float)))
        if z.size == 1 and np.isfinite(z[0]):
            return int(z[0])
    pair = (batch.info.get("generator") or {}).get("pair") or {}
    if "z1" in pair:
        return int(pair["z1"])
    if {"mesh_hz", "speed_hz"} <= set(batch.meta.columns):  # z1 = mesh frequency / shaft speed
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.unique(np.rint(pd.to_numeric(batch.meta["mesh_hz"], errors="coerce").to_numpy(float)
                                  / pd.to_numeric(batch.meta["speed_hz"], errors="coerce").to_numpy(float)))
        if z.size == 1 and np.isfinite(z[0]) and z[0] >= 2:
            return int(z[0])
    raise ParameterError(
        "The indicator family needs the teeth of the gear on the input shaft: pass gear_teeth= (--gear-teeth), "
        "or give the dataset a meta column 'z1'.")


def _tsa(signals, revs, spr):
    return signals.reshape(signals.shape[:-1] + (revs, spr)).mean(axis=-2)


def _indicator_frame(signals, revs, spr, z, harmonics, family):
    """The TSA columns of a family: the nine classic indicators, the mean and per-harmonic sideband ratios,
    the mesh-harmonic levels."""
    tsa = _tsa(np.asarray(signals, dtype=np.float64), revs, spr)
    parts, names = [], []
    with warnings.catch_warnings():
        # a healthy simulated gear has no sidebands at all: the floor is the documented answer
        warnings.simplefilter("ignore", FlooredAmplitudeWarning)
        if family not in ("sidebands", "sideband_pattern", "harmonics"):
            parts.append(gear_indicators(tsa, z))
            names += [n.lower() for n in INDICATOR_NAMES]
        pattern = (sideband_ratios(tsa, z, harmonics=harmonics, sidebands=_SIDEBANDS)
                   if family in ("sideband_pattern", "all") else None)
        if family not in ("sideband_pattern", "harmonics"):
            # the means of the pattern where it is computed anyway (one spectrum per window, not two)
            parts.append(mean_sideband_ratios(tsa, z, harmonics=harmonics, sidebands=_SIDEBANDS) if pattern is None
                         else _ratio_means(pattern, len(harmonics), len(_SIDEBANDS)))
            names += list(mean_sideband_ratio_names(_SIDEBANDS))
        if pattern is not None:
            parts.append(pattern)
            names += list(sideband_ratio_names(harmonics, _SIDEBANDS))
        if family in ("harmonics", "all", "scale_free"):
            parts.append(mesh_harmonic_levels(tsa, z, harmonics=harmonics))
            names += list(mesh_level_names(harmonics))
    return pd.DataFrame(np.hstack(parts), columns=[INDICATOR_PREFIX + n for n in names])


def _decompose_input(signals, revs, spr, z, which):
    """The window with its regular part removed: the TSA's residual or difference signal, per revolution."""
    if which == "signal":
        return signals
    x = np.asarray(signals, dtype=np.float64)
    tsa = _tsa(x, revs, spr)
    regular, _, residual = tsa_components(tsa, z)
    remove = tsa - residual if which == "residual" else regular
    return (x.reshape(x.shape[:-1] + (revs, spr)) - remove[..., None, :]).reshape(x.shape)


def feature_table(batch: SignalBatch, *, features: str = "paper", method: str = "emd", n_components: int = 4,
                  random_state: int | np.random.Generator | None = 0, window: int | None = None, hop: int | None = None,
                  window_revs: int | None = None, hop_revs: int | None = None, samples_per_rev: int = 512,
                  speed_source: str = "auto", gear_teeth: int | None = None, harmonics: Sequence[int] | None = None,
                  decompose_input: str = "signal", channel: str | int | None = None, n_jobs: int | None = 1,
                  client: Any = None, progress: bool = True, decompose_options: dict[str, Any] | None = None,
                  raw_statistics: bool = False, level_drift: str = "keep") -> pd.DataFrame:
    """Cut a dataset into windows and compute a feature table.

    Parameters
    ----------
    batch : SignalBatch
        Signals with their metadata (and speed profile or tach, for windows in revolutions).
    features : {'paper', 'indicators', 'sidebands', 'all', 'scale_free'}, default='paper'
        The feature families: the method paper's 20 decomposition features;
        the gear condition indicators of the window's TSA (FM0, FM4, M6A,
        M8A, NA4, NB4, ER, SLF, SI and the four mean log sideband ratios of
        :func:`mean_sideband_ratios`); the four mean sideband ratios alone;
        the paper's and the indicators together; or those without the ones
        that scale with the signal's level (:data:`LEVEL_FEATURES`: a gain,
        a transmission path or a load changes them without any fault).
    method, n_components, random_state
        The decomposition of the paper family (:func:`extract_features`).
    window, hop : int or None
        Window length and hop in samples (time domain); None for whole signals.
    window_revs, hop_revs : int or None
        Window length and hop in input-shaft revolutions, after order tracking
        (:func:`gearpipe.order.angle_windows`); excludes ``window``. The
        indicator family needs it.
    samples_per_rev : int, default=512
        Angle-domain samples per revolution (windows in revolutions).
    speed_source : str, default='auto'
        Where the shaft angle comes from (:func:`gearpipe.order.angle_windows`).
    gear_teeth : int or None
        Teeth of the input-shaft gear (the gear whose TSA is analysed);
        None: ``meta['z1']`` or the simulator's configuration.
    harmonics : sequence of int or None
        Mesh harmonics of the sideband ratios; None: every harmonic whose
        sidebands lie below the anti-alias limit (``0.4 * samples_per_rev``).
    decompose_input : {'signal', 'residual', 'difference'}, default='signal'
        What the paper family decomposes: the window, or the window with the
        TSA's mesh harmonics ('residual') or mesh harmonics and first
        sidebands ('difference') removed from every revolution.
    channel, n_jobs, client, progress, decompose_options
        As in :func:`extract_features` (``decompose_options``: options of the decomposition).
    raw_statistics : bool, default=False
        Also the seven raw statistics of each window (columns
        :data:`gearpipe.models.RAW_STAT_COLUMNS`, for the plain baseline); not
        feature columns. They are taken on the windows as tracked, whatever
        ``level_drift``.
    level_drift : {'keep', 'remove'}, default='keep'
        Windows in revolutions only: 'remove' divides every tracked record by
        its RMS over the surrounding revolution before it is cut
        (:func:`gearpipe.order.remove_level_drift`), so a run-up's rising
        level does not read as shaft-order sidebands.

    Returns
    -------
    pandas.DataFrame
        One row per window: the feature columns (``FEATURE_NAMES`` and/or
        ``'ind_*'``), then the window's metadata. ``attrs['features']``
        holds every setting (:func:`features_from_settings` repeats them).

    Raises
    ------
    ParameterError
        For an unknown option, both ``window`` and ``window_revs``, the
        indicator family without ``window_revs``, or windows longer than the signals.

    Notes
    -----
    Streamed: consecutive signals whose windows hold about 4 M samples
    (``_STREAM_SAMPLES``) are windowed and extracted together, and only their
    feature rows are kept, so memory does not grow with the number of
    windows (``benchmarks/features_memory.py``). The table equals the one of
    a single pass: every window's seed follows its position in the whole table.
    """
    kwargs = {k: v for k, v in locals().items() if k != "batch"}
    parts = _stream_parts(batch, window, hop, window_revs, hop_revs)
    if len(parts) > 1:
        return _streamed(batch, parts, kwargs)
    return _table_part(batch, 0, **kwargs)


def _table_part(batch, signal_offset, *, features, method, n_components, random_state, window, hop, window_revs,
                hop_revs, samples_per_rev, speed_source, gear_teeth, harmonics, decompose_input, channel, n_jobs,
                client, progress, decompose_options, raw_statistics, level_drift):
    """:func:`feature_table` of one part; ``signal_offset`` is the index of its first window in the whole table,
    so that every window keeps its own random stream."""
    from ..io import window_batch
    from ..order import LEVEL_DRIFT, angle_windows
    from ._extract import _select_channel

    check_option("features", features, FEATURE_FAMILIES)
    check_option("decompose_input", decompose_input, DECOMPOSE_INPUTS)
    check_option("level_drift", level_drift, LEVEL_DRIFT)
    if window and window_revs:
        raise ParameterError("Give the window in samples (window) or in revolutions (window_revs), not both.")
    angle = bool(window_revs)
    if not angle and level_drift != "keep":
        raise ParameterError("level_drift='remove' divides by the level over a revolution: cut the windows in "
                             "revolutions (window_revs, --window-revs).")
    if not angle and (features != "paper" or decompose_input != "signal"):
        raise ParameterError(
            f"features={features!r} with decompose_input={decompose_input!r} works on the time-synchronous "
            "average: cut the windows in revolutions (window_revs, --window-revs).")
    settings = {"features": features, "method": method, "n_components": n_components,
                "random_state": random_state, "decompose_options": decompose_options or None,
                "window": window or None, "hop": hop, "window_revs": window_revs or None, "hop_revs": hop_revs,
                "samples_per_rev": samples_per_rev if angle else None, "speed_source": speed_source,
                "gear_teeth": None, "harmonics": None, "decompose_input": decompose_input, "channel": channel,
                "raw_statistics": bool(raw_statistics), "level_drift": level_drift}
    if angle:
        revs = ensure_int("window_revs", window_revs, minimum=1)
        spr = ensure_int("samples_per_rev", samples_per_rev, minimum=8)
        windows = angle_windows(batch, revs, hop=hop_revs, samples_per_rev=spr, speed_source=speed_source,
                                level_drift=level_drift)
    elif window:
        windows = window_batch(batch, ensure_int("window", window, minimum=16), hop)
    else:
        windows = batch
    parts = []
    sig = np.asarray(windows.signals)
    if sig.ndim == 3:
        sig, _ = _select_channel(sig, windows.channels, channel)
    if angle:
        z = _teeth(batch, gear_teeth)
        harmonics = tuple(harmonics) if harmonics is not None else usable_harmonics(z, spr)
        settings.update(gear_teeth=z, harmonics=list(harmonics))
    if features in ("paper", "all", "scale_free"):
        x = _decompose_input(sig, revs, spr, z, decompose_input) if angle else sig
        paper = extract_features(x.astype(np.float64), method=method, n_components=n_components,
                                 random_state=random_state, n_jobs=n_jobs, client=client, progress=progress,
                                 decompose_options=decompose_options, signal_offset=signal_offset)
        parts.append(paper)
    if features != "paper":
        parts.append(_indicator_frame(sig, revs, spr, z, harmonics, features))
    if raw_statistics:
        from ..models import RAW_STAT_COLUMNS, raw_window_statistics

        raw = sig
        if level_drift != "keep":  # the baseline's statistics stay those of the tracked windows
            raw = angle_windows(batch, revs, hop=hop_revs, samples_per_rev=spr, speed_source=speed_source).signals
            if raw.ndim == 3:
                raw, _ = _select_channel(np.asarray(raw), windows.channels, channel)
        stats = raw_window_statistics(np.asarray(raw, dtype=np.float64))
        parts.append(pd.DataFrame(stats, columns=list(RAW_STAT_COLUMNS)))
    meta = windows.meta.reset_index(drop=True)
    cond = [c for c in CONDITION_COLUMNS if c in meta.columns]
    meta = meta.loc[:, cond + [c for c in meta.columns if c not in cond]]
    table = pd.concat(parts + [meta], axis=1)
    if features == "scale_free":
        table = table.drop(columns=[c for c in LEVEL_FEATURES if c in table.columns])
    # n_times: the length the features were computed on (samples, or angle samples for revolutions)
    table.attrs["features"] = settings | {"feature_names": feature_columns(table), "n_times": int(windows.n_samples)}
    if features in ("paper", "all", "scale_free"):
        table.attrs["features"]["random_state_entropy"] = paper.attrs["features"]["random_state_entropy"]
    return table


def _stream_parts(batch, window, hop, window_revs, hop_revs):
    """Ranges ``(a, b)`` of consecutive signals whose windows hold about ``_STREAM_SAMPLES`` samples."""
    per_signal = batch.n_samples * (batch.signals.shape[1] if batch.signals.ndim == 3 else 1)
    if window_revs:  # order tracking keeps about the number of samples
        per_signal *= window_revs / (hop_revs or window_revs)
    elif window:
        per_signal *= window / (hop or window)
    step = max(1, int(_STREAM_SAMPLES // max(per_signal, 1)))
    return [(a, min(a + step, batch.n_signals)) for a in range(0, batch.n_signals, step)]


def _streamed(batch, parts, kwargs):
    """:func:`feature_table` of ``batch`` part by part, as one table."""
    from .._parallel import progress_bar
    from ..io._dataset import release_pages
    from ._extract import _entropy

    random_state = kwargs["random_state"]
    if kwargs["features"] in ("paper", "all", "scale_free"):
        kwargs["random_state"] = _entropy(random_state)  # one root seed for all parts
    if kwargs["window_revs"]:
        kwargs["gear_teeth"] = _teeth(batch, kwargs["gear_teeth"])  # from the whole dataset
    show, kwargs["progress"] = kwargs["progress"], False  # one bar over the signals, not one per part
    tables, offset = [], 0
    with progress_bar(show, total=batch.n_signals, unit="signal", desc=f"features ({len(parts)} parts)",
                      dynamic_ncols=True) as bar:
        for a, b in parts:
            tables.append(_table_part(batch.subset(np.arange(a, b)), offset, **kwargs))
            offset += len(tables[-1])
            release_pages(batch.signals)
            bar.update(b - a)
    table = pd.concat(tables, axis=0, ignore_index=True)
    table.attrs = {"features": dict(tables[0].attrs["features"], random_state=random_state)}
    return table


def features_from_settings(batch: SignalBatch, settings: dict[str, Any], *, n_jobs: int = 1,
                           progress: bool = False) -> pd.DataFrame:
    """The feature table of ``batch`` extracted with the recorded ``settings`` of another table.

    ``settings`` is a table's ``attrs['features']`` (or a fitted model's copy of it).

    Parameters
    ----------
    batch : SignalBatch
        Signals to extract.
    settings : dict
        Extraction settings (:func:`feature_settings`).
    n_jobs : int, default=1
        Worker processes.
    progress : bool, default=False
        Show a progress bar.

    Returns
    -------
    DataFrame
        The feature table, with ``settings`` in ``attrs['features']``.
    """
    keys = ("features", "method", "n_components", "random_state", "decompose_options", "window", "hop",
            "window_revs", "hop_revs", "samples_per_rev", "speed_source", "gear_teeth", "harmonics",
            "decompose_input", "channel", "level_drift")
    kwargs = {k: settings[k] for k in keys if k in settings and settings[k] is not None}
    kwargs.setdefault("samples_per_rev", 512)
    return feature_table(batch, n_jobs=n_jobs, progress=progress, **kwargs)
