"""The whole gap diagnosis of a simulated against a recorded dataset.

:func:`diagnose_gap` runs, on two :class:`~pipeline.io.SignalBatch`:

1. the compatibility check (shared classes and conditions, sampling rates),
   keeping the (condition, class) groups both sides hold;
2. the baseline gap on level-free order-domain features
   (:func:`~pipeline.gap.gap_features`): MMD with its permutation p-value and
   domain-classifier AUC, each with a bootstrap interval;
3. where it lies (:func:`~pipeline.gap.localise_gap`: features, conditions,
   classes; band log-power gaps of the averaged order spectra, and of the
   frequency spectra when both sampling rates are known);
4. every candidate effect calibrated and ranked
   (:func:`~pipeline.gap.rank_effects`);
5. a greedy combination: the top effect, when it removes the gap
   significantly and opens no new gap, then each next candidate calibrated
   on top of the effects already chosen and kept when it removes a
   significant share of what is left without opening a new gap, until the
   residual is no longer significant;
6. the residual gap and the localised parts that remain.

When no single candidate removes the gap significantly the verdict is
``'unexplained'``, no effect is named, and the localisation of the baseline
gap says where it lies.
"""
from __future__ import annotations

import dataclasses
import functools
import warnings

import numpy as np
import pandas as pd
from scipy import signal as sps
from sklearn.base import clone

from .._validation import ParameterError, check_option, check_range, ensure_int, validate_type
from ._calibrate import (
    _MEASURES,
    _REPORTED,
    _as_features,
    _calibrate,
    _check_seed,
    _resolve_effect,
    _score,
    bootstrap_rows,
    _shrinkage,
    _standardise,
    new_gaps,
    rank_effects,
    shrinkage_interval,
)
from ._effects import EFFECTS
from ._features import gap_bands, gap_features, max_revs, mesh_order, order_spectra, relative_power
from ._localise import localise_gap, residual_parts
from ._measures import band_log_power_gap, mmd_test
from ._task import check_compatible

__all__ = ["GapDiagnosis", "diagnose_gap"]

# angle-domain resolution: this share of the input samples per revolution, so the features reach the
# highest orders the anti-alias filter of the resampling passes (0.4 * samples_per_rev ~ 0.36 * input)
_ANGLE_SHARE = 0.9
# a localised part 'remains' only above these (sampling noise of ~50 windows is below them)
_NOISE_STD = 0.25  # Wasserstein distance, recorded standard deviations
_NOISE_DB = 1.0  # band log-power gap


@dataclasses.dataclass
class GapDiagnosis:
    """Result of :func:`diagnose_gap`.

    Attributes
    ----------
    verdict : str
        The chosen effects joined by ``' + '``, or ``'unexplained'``.
    effects : list of dict
        ``{'name', 'params', 'seed'}`` of every chosen effect, in the order
        applied: ``EFFECTS[name](**params).apply(batch, random_state=seed)``
        one after the other reproduces the explained simulation.
    measures : pandas.DataFrame
        Index ``mmd``, ``auc``; columns ``baseline``, ``baseline_low``,
        ``baseline_high``, ``residual``, ``residual_low``, ``residual_high``,
        ``shrinkage`` (share removed; for the AUC, of its excess over 0.5),
        and ``pvalue_baseline``, ``pvalue_residual`` (MMD permutation test).
        ``mmd`` is the multi-bandwidth MMD² of :func:`~pipeline.gap.gap_score`,
        ``auc`` the cross-validated domain AUC.
    ranking : pandas.DataFrame
        :func:`~pipeline.gap.rank_effects`, every candidate.
    combination : pandas.DataFrame
        One row per greedy step: ``step``, ``effect``, ``params``,
        ``score_before`` and ``score_after`` (gap before and after adding the
        effect), ``step_shrinkage`` with ``step_low``, ``step_high``,
        ``total_shrinkage``, ``accepted``, ``reason``.
    localisation, residual_localisation : dict of pandas.DataFrame
        :func:`~pipeline.gap.localise_gap` of the plain simulation and of the
        simulation with the chosen effects (the same as the baseline when
        unexplained).
    bands : pandas.DataFrame
        Order bands: ``band``, ``n_bins``, ``gap_db`` (recorded minus
        simulated, relative spectra) and ``residual_gap_db`` after the
        effects, sorted by ``abs_gap_db``.
    frequency_bands : pandas.DataFrame or None
        The same in Hz when both sampling rates are known and equal.
    remaining : dict of pandas.DataFrame
        ``'features'`` and ``'bands'``: the localised parts whose gap the
        effects left (:func:`~pipeline.gap.residual_parts`).
    spectra : dict
        ``orders`` and the averaged relative power spectra ``sim``, ``real``
        and ``explained``; ``bands`` the band intervals.
    sim_features, real_features, explained_features : pandas.DataFrame
        The feature tables compared.
    compatibility : Compatibility
        Shared classes and conditions.
    settings : dict
        The arguments used, the sizes compared, ``z1``, ``n_revs``,
        ``samples_per_rev`` and ``features`` (the :func:`gap_features`
        arguments, None for a custom ``feature_fn``).
    """

    verdict: str
    effects: list
    measures: pd.DataFrame
    ranking: pd.DataFrame
    combination: pd.DataFrame
    localisation: dict
    residual_localisation: dict
    bands: pd.DataFrame
    frequency_bands: pd.DataFrame | None
    remaining: dict
    spectra: dict
    sim_features: pd.DataFrame
    real_features: pd.DataFrame
    explained_features: pd.DataFrame
    compatibility: object
    settings: dict

    @property
    def explained(self):
        """Whether some effect removed the gap significantly."""
        return self.verdict != "unexplained"

    def summary(self):
        """A few lines of plain text: verdict, gap before and after, where it lies."""
        m = self.measures
        lines = [f"verdict: {self.verdict}"]
        for name in m.index:
            r = m.loc[name]
            lines.append(
                f"{name}: baseline {r['baseline']:.4g} [{r['baseline_low']:.4g}, {r['baseline_high']:.4g}]"
                f" -> residual {r['residual']:.4g} [{r['residual_low']:.4g}, {r['residual_high']:.4g}]"
                f" (shrinkage {r['shrinkage']:.2f})"
            )
        feats = self.localisation["features"].head(3)["feature"].tolist()
        bands = self.bands.head(3)["band"].tolist()
        lines.append(f"gap lies mostly in features {feats} and order bands {bands}")
        rem = self.remaining["features"]["feature"].head(5).tolist() if len(self.remaining["features"]) else []
        lines.append(f"features still apart after the effects: {rem if rem else 'none'}")
        return "\n".join(lines)

    def to_dict(self):
        """A JSON-writable summary (tables as lists of records)."""

        def records(df):
            return None if df is None else json_safe(df.reset_index().to_dict(orient="records"))

        return {
            "verdict": self.verdict,
            "explained": self.explained,
            "effects": json_safe(self.effects),
            "measures": records(self.measures),
            "ranking": records(self.ranking),
            "combination": records(self.combination),
            "features": records(self.localisation["features"]),
            "conditions": records(self.localisation["conditions"]),
            "classes": records(self.localisation["classes"]),
            "bands": records(self.bands),
            "frequency_bands": records(self.frequency_bands),
            "remaining_features": records(self.remaining["features"]),
            "remaining_bands": records(self.remaining["bands"]),
            "compatibility": {"classes": json_safe(list(self.compatibility.classes)),
                              "conditions": json_safe(list(self.compatibility.conditions))},
            "settings": json_safe(self.settings),
        }


def json_safe(obj):
    """Numpy scalars and arrays, tuples and NaN turned into plain JSON values (NaN -> None)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


# ----------------------------------------------------------------------------- preparation
def _matched(sim_batch, real_batch, label, condition):
    """Keep the (condition, class) groups both batches hold; warn when their mix differs."""
    key_s = list(zip(sim_batch.meta[condition], sim_batch.meta[label]))
    key_r = list(zip(real_batch.meta[condition], real_batch.meta[label]))
    shared = set(key_s) & set(key_r)
    if not shared:
        raise ParameterError(
            f"No ({condition}, {label}) group is in both datasets: simulated {sorted(set(key_s), key=str)[:8]}, "
            f"recorded {sorted(set(key_r), key=str)[:8]}. Simulate the recording's conditions and classes."
        )
    keep_s = np.array([k in shared for k in key_s])
    keep_r = np.array([k in shared for k in key_r])
    sim_batch, real_batch = sim_batch.subset(keep_s), real_batch.subset(keep_r)
    ps = pd.Series([k for k, m in zip(key_s, keep_s) if m]).value_counts(normalize=True)
    pr = pd.Series([k for k, m in zip(key_r, keep_r) if m]).value_counts(normalize=True)
    tv = 0.5 * float((ps.reindex(pr.index, fill_value=0) - pr).abs().sum())
    if tv > 0.1:
        warnings.warn(
            f"The (condition, class) groups are mixed in different proportions in the two datasets (total "
            f"variation {tv:.2f}); a difference of mixture shows as gap. Simulate as many signals per group as "
            "the recording holds, or compare per condition (the 'conditions' table).",
            UserWarning,
            stacklevel=3,
        )
    return sim_batch, real_batch


def _measure_with_ci(Xs, Xr, measure, n_boot, alpha, rng):
    seed = int(rng.integers(2**31 - 1))
    est = _score(Xs, Xr, measure, seed)
    low, high = bootstrap_rows(lambda i, j: _score(Xs[i], Xr[j], measure, seed, (i, j)), len(Xs), len(Xr), n_boot,
                               alpha, rng)
    shift = 0.5 if measure == "auc" else 0.0
    return est + shift, low + shift, high + shift


def _mmd_pvalue(Xs, Xr, n_permutations, rng):
    Zs, Zr = _standardise(Xs, Xr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the power warning is given once, by the localisation
        return float(mmd_test(Zs, Zr, n_permutations=n_permutations, random_state=rng).pvalue)


# ----------------------------------------------------------------------------- combination
def _combine(ranking, by_name, sim_batch, Xs0, Xr, names, feature_fn, measure, budget, max_effects,
             max_candidates, min_shrinkage, min_step_shrinkage, n_boot, alpha, rng):
    """Greedy forward combination; returns (steps table, chosen effects, batch with them, features)."""
    rows, chosen = [], []
    current, X_cur = sim_batch, Xs0
    baseline = _score(Xs0, Xr, measure, 0)
    top = ranking.iloc[0]
    if not bool(top["significant"]):
        return pd.DataFrame(rows, columns=_STEP_COLUMNS), chosen, current, X_cur
    candidates = [r for _, r in ranking.iterrows() if np.isfinite(r["shrinkage"])][:max_candidates]
    for step, row in enumerate(candidates, start=1):
        if len(chosen) >= max_effects:
            break
        if chosen and _mmd_pvalue(X_cur, Xr, 200, rng) > alpha:
            rows.append({"step": step, "effect": row["effect"], "params": {}, "score_before": np.nan,
                         "score_after": np.nan, "step_shrinkage": np.nan, "step_low": np.nan, "step_high": np.nan,
                         "total_shrinkage": _shrinkage(baseline, _score(X_cur, Xr, measure, 0)),
                         "accepted": False, "reason": f"residual not significant (MMD p > {alpha:g})"})
            break
        start = clone(by_name[row["effect"]]).set_params(**row["params"])
        if not chosen:  # the top effect as ranked: calibrated on the plain simulation already
            eff, apply_seed = start, int(row["apply_seed"])
            batch_new = eff.apply(current, random_state=apply_seed)
            X_new = _as_features(feature_fn(batch_new), "feature_fn(batch)")
            before, after = _score(X_cur, Xr, measure, 0), _score(X_new, Xr, measure, 0)
            shrink, low, high = row["shrinkage"], row["shrinkage_low"], row["shrinkage_high"]
        else:
            cal, eff, X_new, seed, batch_new, _ = _calibrate(start, current, Xr, X_cur, feature_fn, measure, budget,
                                                             None, rng)
            before, after, apply_seed = cal.score_before, cal.score_after, cal.apply_seed
            shrink = _shrinkage(before, after)
            low, high = shrinkage_interval(X_cur, X_new, Xr, measure, seed, n_boot, alpha, rng)
        threshold = min_shrinkage if not chosen else min_step_shrinkage
        opened = list(row["new_gaps"]) if not chosen else new_gaps(X_cur, X_new, Xr, names)
        accepted = bool(np.isfinite(low) and low > threshold and not opened)
        if accepted:
            chosen.append((eff, apply_seed))
            current, X_cur = batch_new, X_new
        rows.append({"step": step, "effect": row["effect"], "params": dict(eff.get_params()),
                     "score_before": before, "score_after": after, "step_shrinkage": shrink,
                     "step_low": low, "step_high": high,
                     "total_shrinkage": _shrinkage(baseline, _score(X_cur, Xr, measure, 0)),
                     "accepted": accepted,
                     "reason": (f"removes a significant share of the remaining gap (lower bound > {threshold:g})"
                                if accepted else f"opens new gaps in {opened}" if opened
                                else f"lower bound {low:.2f} <= {threshold:g}")})
    return pd.DataFrame(rows, columns=_STEP_COLUMNS), chosen, current, X_cur


_STEP_COLUMNS = ["step", "effect", "params", "score_before", "score_after", "step_shrinkage", "step_low",
                 "step_high", "total_shrinkage", "accepted", "reason"]


# ----------------------------------------------------------------------------- spectra
def _order_band_table(batches, z1, spr, n_revs, band_kw):
    top = 0.4 * spr
    bands = gap_bands(z1, top=top, **band_kw)
    spectra = {}
    for name, b in batches.items():
        amp, orders = order_spectra(b, samples_per_rev=spr, n_revs=n_revs)
        spectra[name] = relative_power(amp, orders, top).mean(axis=0)
    base = band_log_power_gap(spectra["sim"], spectra["real"], orders, bands, kind="power")
    resid = band_log_power_gap(spectra["explained"], spectra["real"], orders, bands, kind="power")
    table = base[["band", "n_bins", "gap_db", "abs_gap_db"]].copy()
    table["residual_gap_db"] = resid["gap_db"].to_numpy()
    table["abs_residual_gap_db"] = resid["abs_gap_db"].to_numpy()
    table = table.sort_values("abs_gap_db", ascending=False, kind="stable").reset_index(drop=True)
    return table, dict(orders=orders, bands=bands, **spectra)


def _frequency_band_table(batches, fs, n_bands=12):
    psd = {}
    nperseg = min(1024, min(b.n_samples for b in batches.values()))
    f_low = max(10.0, 3.0 * fs / nperseg)  # the lowest band must hold bins
    for name, b in batches.items():
        x = np.asarray(b.signals, dtype=float)
        x = x[:, 0] if x.ndim == 3 else x
        freqs, p = sps.welch(x, fs=fs, nperseg=nperseg, axis=-1)
        used = (freqs >= f_low) & (freqs < 0.45 * fs)
        psd[name] = (p / (p[:, used].sum(axis=1, keepdims=True) + 1e-300)).mean(axis=0)
    edges = np.geomspace(f_low, 0.45 * fs, n_bands + 1)
    bands = {f"{lo:.0f}-{hi:.0f} Hz": (lo, hi) for lo, hi in zip(edges[:-1], edges[1:])}
    base = band_log_power_gap(psd["sim"], psd["real"], freqs, bands, kind="power")
    resid = band_log_power_gap(psd["explained"], psd["real"], freqs, bands, kind="power")
    table = base[["band", "n_bins", "gap_db", "abs_gap_db"]].copy()
    table["residual_gap_db"] = resid["gap_db"].to_numpy()
    table["abs_residual_gap_db"] = resid["abs_gap_db"].to_numpy()
    return table.sort_values("abs_gap_db", ascending=False, kind="stable").reset_index(drop=True)


# ----------------------------------------------------------------------------- the diagnosis
def diagnose_gap(sim_batch, real_batch, *, effects=None, feature_fn=None, measure="mmd", budget=30, n_boot=100,
                 min_shrinkage=0.5, min_step_shrinkage=0.25, max_effects=3, max_candidates=4, alpha=0.05,
                 label="severity", condition="condition", random_state=0):
    """Where a simulated dataset differs from a recording, which effect causes it, how far it shrinks.

    Parameters
    ----------
    sim_batch : SignalBatch
        The plain simulation, with ``meta[label]`` and ``meta[condition]``,
        and fs (the effects act in time).
    real_batch : SignalBatch
        The recording; fs may be None when ``meta['samples_per_rev']`` is
        given (the features are in orders).
    effects : sequence of (Effect, Effect subclass or str), optional
        The candidates; by default one of every effect in
        :data:`~pipeline.gap.EFFECTS` at its default parameters.
    feature_fn : callable, optional
        ``batch -> feature table``; by default :func:`gap_features` with the
        simulation's mesh order.
    measure : {'mmd', 'auc', 'wasserstein'}, default='mmd'
        The gap measure the effects are calibrated on (both are reported).
    budget : int, default=30
        Objective evaluations per calibration.
    n_boot : int, default=100
        Bootstrap replicates of every interval.
    min_shrinkage : float, default=0.5
        The top effect is named only when the lower end of its shrinkage
        interval exceeds this share of the gap.
    min_step_shrinkage : float, default=0.25
        A further effect joins when the lower end of the share of the
        *remaining* gap it removes exceeds this.
    max_effects : int, default=3
        Most effects combined.
    max_candidates : int, default=4
        The top-ranked candidates tried in the combination.
    alpha : float, default=0.05
        Intervals cover ``1 - alpha``; the residual counts as explained when
        the MMD permutation p-value exceeds ``alpha``.
    label, condition : str
        Class and operating-condition columns of both metas.
    random_state : None or int, default=0
        Seed of everything random.

    Returns
    -------
    GapDiagnosis

    Raises
    ------
    ParameterError
        If the datasets share no class, condition or (condition, class)
        group, their sampling rates differ, they disagree on the mesh order,
        or as :func:`~pipeline.gap.rank_effects`.
    DataFormatError
        If a meta lacks the ``label`` or ``condition`` column.

    Warns
    -----
    UserWarning
        Low statistical power (few samples in a group), groups mixed in
        different proportions, only one sampling rate known, an effect that
        cannot be applied to the simulation.
    """
    from threadpoolctl import threadpool_limits

    # hundreds of small fits (logistic regressions, kernels): one BLAS thread is several times faster
    with threadpool_limits(1, user_api="blas"):
        return _diagnose_gap(sim_batch, real_batch, effects, feature_fn, measure, budget, n_boot, min_shrinkage,
                             min_step_shrinkage, max_effects, max_candidates, alpha, label, condition, random_state)


def _diagnose_gap(sim_batch, real_batch, effects, feature_fn, measure, budget, n_boot, min_shrinkage,
                  min_step_shrinkage, max_effects, max_candidates, alpha, label, condition, random_state):
    from ..io import SignalBatch

    validate_type("sim_batch", sim_batch, SignalBatch)
    validate_type("real_batch", real_batch, SignalBatch)
    check_option("measure", measure, _MEASURES)
    budget = ensure_int("budget", budget, minimum=1)
    n_boot = ensure_int("n_boot", n_boot, minimum=10)
    max_effects = ensure_int("max_effects", max_effects, minimum=1)
    max_candidates = ensure_int("max_candidates", max_candidates, minimum=1)
    min_shrinkage = check_range("min_shrinkage", min_shrinkage, 0.0, 1.0, high_inclusive=False)
    min_step_shrinkage = check_range("min_step_shrinkage", min_step_shrinkage, 0.0, 1.0, high_inclusive=False)
    alpha = check_range("alpha", alpha, 0.0, 0.5, low_inclusive=False)
    _check_seed(random_state)
    if sim_batch.fs is None:
        raise ParameterError("'sim_batch' has fs=None; the effects act in time and need the simulation's fs.")
    compat = check_compatible(sim_batch.meta, real_batch.meta, label=label, condition=condition,
                              fs_sim=sim_batch.fs, fs_real=real_batch.fs)
    sim_batch, real_batch = _matched(sim_batch, real_batch, label, condition)
    rng = np.random.default_rng(random_state)

    band_kw = dict(n_harmonics=3, sideband_orders=(1, 2, 3), width=0.5, n_floor_bands=8)
    z1 = mesh_order(sim_batch)
    if {"z1"} <= set(real_batch.meta.columns) or {"mesh_hz", "speed_hz"} <= set(real_batch.meta.columns):
        z1_real = mesh_order(real_batch)
        if z1_real != z1:
            raise ParameterError(
                f"The simulation has mesh order z1 = {z1:g} but the recording z1 = {z1_real:g}: "
                "simulate the recorded gear pair."
            )
    from ._features import input_samples_per_rev

    spr_sim, spr_real = input_samples_per_rev(sim_batch), input_samples_per_rev(real_batch)
    n_revs = min(max_revs(sim_batch.n_samples, spr_sim), max_revs(real_batch.n_samples, spr_real))
    spr = max(16, int(_ANGLE_SHARE * min(spr_sim.min(), spr_real.min())))
    feature_settings = None
    if feature_fn is None:
        feature_settings = dict(z1=z1, samples_per_rev=spr, n_revs=n_revs, **band_kw)
        feature_fn = functools.partial(gap_features, **feature_settings)
    elif not callable(feature_fn):
        raise TypeError(f"'feature_fn' must be a callable batch -> feature table, got {type(feature_fn).__name__}.")
    F_sim, F_real = _frame(feature_fn(sim_batch), "feature_fn(sim_batch)"), _frame(feature_fn(real_batch),
                                                                                      "feature_fn(real_batch)")
    if list(F_sim.columns) != list(F_real.columns):
        raise ParameterError("'feature_fn' returned different columns for the simulation and the recording.")
    Xs0, Xr = _as_features(F_sim, "sim features"), _as_features(F_real, "real features")

    candidates = [cls() for cls in EFFECTS.values()] if effects is None else list(effects)
    candidates = [_resolve_effect(e, "effects") for e in candidates]
    by_name = {type(e).__name__: e for e in candidates}
    ranking = rank_effects(candidates, sim_batch, F_real, feature_fn=feature_fn, measure=measure, budget=budget,
                           n_boot=n_boot, min_shrinkage=min_shrinkage, alpha=alpha, real_batch=real_batch,
                           random_state=int(rng.integers(2**31 - 1)))
    combination, chosen, explained_batch, X_exp = _combine(
        ranking, by_name, sim_batch, Xs0, Xr, list(F_sim.columns), feature_fn, measure, budget, max_effects, max_candidates,
        min_shrinkage, min_step_shrinkage, n_boot, alpha, rng)
    F_exp = pd.DataFrame(X_exp, columns=F_sim.columns)

    rows = {}
    for m in _REPORTED:
        b = _measure_with_ci(Xs0, Xr, m, n_boot, alpha, rng)
        r = _measure_with_ci(X_exp, Xr, m, n_boot, alpha, rng) if chosen else b
        shift = 0.5 if m == "auc" else 0.0
        rows[m] = {"baseline": b[0], "baseline_low": b[1], "baseline_high": b[2], "residual": r[0],
                   "residual_low": r[1], "residual_high": r[2],
                   "shrinkage": _shrinkage(b[0] - shift, r[0] - shift) if chosen else 0.0}
    measures = pd.DataFrame.from_dict(rows, orient="index")
    measures["pvalue_baseline"] = [_mmd_pvalue(Xs0, Xr, 200, rng)] + [np.nan]
    measures["pvalue_residual"] = ([_mmd_pvalue(X_exp, Xr, 200, rng)] if chosen
                                   else [measures.loc["mmd", "pvalue_baseline"]]) + [np.nan]

    loc_kw = dict(sim_meta=sim_batch.meta, real_meta=real_batch.meta, condition=condition, label=label,
                  n_boot=n_boot, random_state=int(rng.integers(2**31 - 1)))
    localisation = localise_gap(F_sim, F_real, **loc_kw)
    if chosen:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # the same low-power warning as the baseline's
            residual_loc = localise_gap(F_exp, F_real, **loc_kw)
    else:
        residual_loc = localisation

    batches = {"sim": sim_batch, "real": real_batch, "explained": explained_batch}
    bands, spectra = _order_band_table(batches, z1, spr, n_revs, band_kw)
    freq_bands = None
    if real_batch.fs is not None and float(real_batch.fs) == float(sim_batch.fs):
        freq_bands = _frequency_band_table(batches, float(sim_batch.fs))
    remaining = {
        "features": residual_parts(localisation["features"], residual_loc["features"], min_after=_NOISE_STD),
        "bands": residual_parts(
            bands[["band", "abs_gap_db"]],
            bands[["band", "abs_residual_gap_db"]].rename(columns={"abs_residual_gap_db": "abs_gap_db"}),
            min_after=_NOISE_DB),
    }
    settings = dict(measure=measure, budget=budget, n_boot=n_boot, min_shrinkage=min_shrinkage,
                    min_step_shrinkage=min_step_shrinkage, max_effects=max_effects, max_candidates=max_candidates,
                    alpha=alpha, label=label, condition=condition, random_state=random_state,
                    n_sim=int(sim_batch.n_signals), n_real=int(real_batch.n_signals), z1=z1, n_revs=n_revs,
                    samples_per_rev=spr, features=feature_settings,
                    candidates=list(by_name))
    verdict = " + ".join(type(e).__name__ for e, _ in chosen) if chosen else "unexplained"
    return GapDiagnosis(
        verdict=verdict,
        effects=[{"name": type(e).__name__, "params": dict(e.get_params()), "seed": seed} for e, seed in chosen],
        measures=measures, ranking=ranking, combination=combination, localisation=localisation,
        residual_localisation=residual_loc, bands=bands, frequency_bands=freq_bands, remaining=remaining,
        spectra=spectra, sim_features=F_sim, real_features=F_real, explained_features=F_exp,
        compatibility=compat, settings=settings,
    )


def _frame(F, name):
    if isinstance(F, pd.DataFrame):
        return F.reset_index(drop=True)
    arr = _as_features(F, name)
    return pd.DataFrame(arr, columns=[f"f{i}" for i in range(arr.shape[1])])
