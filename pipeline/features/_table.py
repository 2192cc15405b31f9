"""One entry point from a dataset to a feature table: windows, feature families, settings.

A window is cut in samples (``window``) or, after order tracking, in
input-shaft revolutions (``window_revs``); then one or both feature
families are computed: the method paper's 20 decomposition features
(``'paper'``), and gear condition indicators on the time-synchronous average
of the window (``'indicators'``: FM0, FM4, M6A, M8A, NA4, NB4, ER, SLF, SI
and log sideband-to-mesh ratios averaged over the mesh harmonics;
``'sidebands'``: those ratios alone). The table's ``attrs['features']`` holds
every setting, so a fitted model can extract the same features again from
raw signals (:func:`features_from_settings`).
"""
from __future__ import annotations

import warnings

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
    tsa_components,
)
from ._vector import CONDITION_COLUMNS, FEATURE_NAMES

__all__ = ["DEFAULT_FEATURES", "FEATURE_FAMILIES", "DECOMPOSE_INPUTS", "INDICATOR_PREFIX", "feature_table", "feature_columns",
           "features_from_settings", "usable_harmonics", "family_columns"]

FEATURE_FAMILIES = ("paper", "indicators", "sidebands", "all")
#: The feature settings that won the cross-condition suite (benchmarks/new_conditions.py; README).
DEFAULT_FEATURES = {"features": "sidebands", "window_revs": 4, "samples_per_rev": 512, "method": "emd",
                    "n_components": 4}
#: What the paper family decomposes: the window, or its TSA residual / difference signal repeated.
DECOMPOSE_INPUTS = ("signal", "residual", "difference")
#: Prefix of the indicator family's columns in a feature table.
INDICATOR_PREFIX = "ind_"
_SIDEBANDS = (1, 2, 3)
#: Orders up to this share of samples_per_rev pass the order tracking's anti-alias filter.
_USABLE = 0.4


def feature_columns(table):
    """The feature columns of a feature table, in table order: the paper's 20 and the indicators present.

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


def family_columns(table, family):
    """The columns of one feature family ('paper', 'indicators', 'sidebands', 'all') in a feature table."""
    check_option("family", family, FEATURE_FAMILIES)
    cols = feature_columns(table)
    paper = [c for c in cols if c in FEATURE_NAMES]
    ind = [c for c in cols if str(c).startswith(INDICATOR_PREFIX)]
    chosen = {"paper": paper, "indicators": ind, "all": paper + ind,
              "sidebands": [c for c in ind if c.startswith(INDICATOR_PREFIX + "log_sbr_mean")]}[family]
    if not chosen:
        raise ParameterError(f"The table holds no column of the {family!r} family; it has {cols}.")
    return chosen


def usable_harmonics(z, samples_per_rev, sidebands=_SIDEBANDS):
    """Mesh harmonics k whose sidebands k z +- max(sidebands) lie below the anti-alias limit."""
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


def _indicator_frame(signals, revs, spr, z, harmonics, classic=True):
    """The mean sideband ratios of each window's TSA, after the nine classic indicators if ``classic``."""
    tsa = _tsa(np.asarray(signals, dtype=np.float64), revs, spr)
    with warnings.catch_warnings():
        # a healthy simulated gear has no sidebands at all: the floor is the documented answer
        warnings.simplefilter("ignore", FlooredAmplitudeWarning)
        parts = [gear_indicators(tsa, z)] if classic else []
        parts.append(mean_sideband_ratios(tsa, z, harmonics=harmonics, sidebands=_SIDEBANDS))
    names = ([n.lower() for n in INDICATOR_NAMES] if classic else []) + list(mean_sideband_ratio_names(_SIDEBANDS))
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


def feature_table(batch, *, features="paper", method="emd", n_components=4, random_state=0, window=None,
                  hop=None, window_revs=None, hop_revs=None, samples_per_rev=512, speed_source="auto",
                  gear_teeth=None, harmonics=None, decompose_input="signal", channel=None, n_jobs=1, client=None,
                  progress=True, decompose_options=None, raw_statistics=False):
    """Cut a dataset into windows and compute a feature table.

    Parameters
    ----------
    batch : SignalBatch
        Signals with their metadata (and speed profile or tach, for windows in revolutions).
    features : {'paper', 'indicators', 'sidebands', 'all'}, default='paper'
        The feature families: the method paper's 20 decomposition features;
        the gear condition indicators of the window's TSA (FM0, FM4, M6A,
        M8A, NA4, NB4, ER, SLF, SI and the four mean log sideband ratios of
        :func:`mean_sideband_ratios`); the four mean sideband ratios alone;
        or the paper's and the indicators together.
    method, n_components, random_state, decompose_options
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
    channel, n_jobs, client, progress
        As in :func:`extract_features`.
    raw_statistics : bool, default=False
        Also the seven raw statistics of each window (columns
        :data:`gearpipe.models.RAW_STAT_COLUMNS`, for the plain baseline); not
        feature columns.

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
    """
    from ..io import window_batch
    from ..order import angle_windows

    check_option("features", features, FEATURE_FAMILIES)
    check_option("decompose_input", decompose_input, DECOMPOSE_INPUTS)
    if window and window_revs:
        raise ParameterError("Give the window in samples (window) or in revolutions (window_revs), not both.")
    angle = bool(window_revs)
    if not angle and (features != "paper" or decompose_input != "signal"):
        raise ParameterError(
            f"features={features!r} with decompose_input={decompose_input!r} works on the time-synchronous "
            "average: cut the windows in revolutions (window_revs, --window-revs).")
    settings = {"features": features, "method": method, "n_components": n_components,
                "random_state": random_state, "decompose_options": decompose_options or None,
                "window": window or None, "hop": hop, "window_revs": window_revs or None, "hop_revs": hop_revs,
                "samples_per_rev": samples_per_rev if angle else None, "speed_source": speed_source,
                "gear_teeth": None, "harmonics": None, "decompose_input": decompose_input, "channel": channel,
                "raw_statistics": bool(raw_statistics)}
    if angle:
        revs = ensure_int("window_revs", window_revs, minimum=1)
        spr = ensure_int("samples_per_rev", samples_per_rev, minimum=8)
        windows = angle_windows(batch, revs, hop=hop_revs, samples_per_rev=spr, speed_source=speed_source)
    elif window:
        windows = window_batch(batch, ensure_int("window", window, minimum=16), hop)
    else:
        windows = batch
    parts = []
    sig = np.asarray(windows.signals)
    if sig.ndim == 3:
        from ._extract import _select_channel

        sig, _ = _select_channel(sig, windows.channels, channel)
    if angle:
        z = _teeth(batch, gear_teeth)
        harmonics = tuple(harmonics) if harmonics is not None else usable_harmonics(z, spr)
        settings.update(gear_teeth=z, harmonics=list(harmonics))
    if features in ("paper", "all"):
        x = _decompose_input(sig, revs, spr, z, decompose_input) if angle else sig
        paper = extract_features(x.astype(np.float64), method=method, n_components=n_components,
                                 random_state=random_state, n_jobs=n_jobs, client=client, progress=progress,
                                 decompose_options=decompose_options)
        parts.append(paper)
    if features != "paper":
        parts.append(_indicator_frame(sig, revs, spr, z, harmonics, classic=features != "sidebands"))
    if raw_statistics:
        from ..models import RAW_STAT_COLUMNS, raw_window_statistics

        stats = raw_window_statistics(np.asarray(sig, dtype=np.float64))
        parts.append(pd.DataFrame(stats, columns=list(RAW_STAT_COLUMNS)))
    meta = windows.meta.reset_index(drop=True)
    cond = [c for c in CONDITION_COLUMNS if c in meta.columns]
    meta = meta.loc[:, cond + [c for c in meta.columns if c not in cond]]
    table = pd.concat(parts + [meta], axis=1)
    # n_times: the length the features were computed on (samples, or angle samples for revolutions)
    table.attrs["features"] = settings | {"feature_names": feature_columns(table), "n_times": int(windows.n_samples)}
    if features in ("paper", "all"):
        table.attrs["features"]["random_state_entropy"] = paper.attrs["features"]["random_state_entropy"]
    return table


def features_from_settings(batch, settings, *, n_jobs=1, progress=False):
    """The feature table of ``batch`` extracted with the recorded ``settings`` of another table.

    ``settings`` is a table's ``attrs['features']`` (or a fitted model's copy of it).
    """
    keys = ("features", "method", "n_components", "random_state", "decompose_options", "window", "hop",
            "window_revs", "hop_revs", "samples_per_rev", "speed_source", "gear_teeth", "harmonics",
            "decompose_input", "channel")
    kwargs = {k: settings[k] for k in keys if k in settings and settings[k] is not None}
    kwargs.setdefault("samples_per_rev", 512)
    return feature_table(batch, n_jobs=n_jobs, progress=progress, **kwargs)
