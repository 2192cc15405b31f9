"""The whole gap diagnosis of a simulated against a recorded dataset.

:func:`diagnose_gap` runs, on two :class:`~gearpipe.io.SignalBatch`:

1. the compatibility check (shared classes and conditions, sampling rates),
   keeping the (condition, class) groups both sides hold;
2. the baseline gap on level-free order-domain features
   (:func:`~gearpipe.gap.gap_features`): MMD with its permutation p-value and
   domain-classifier AUC, each with a bootstrap interval;
3. where it lies (:func:`~gearpipe.gap.localise_gap`: features, conditions,
   classes; band log-power gaps of the averaged order spectra, and of the
   frequency spectra when both sampling rates are known);
4. every candidate effect calibrated and ranked
   (:func:`~gearpipe.gap.rank_effects`);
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
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import signal as sps
from sklearn.base import clone

from .._validation import ParameterError, check_option, check_range, ensure_int, validate_type
from ._calibrate import (
    SECOND_LOOKS,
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
    _both_measures,
    auc_agrees,
    new_gaps,
    unidentified_params,
    rank_effects,
    shrinkage_interval,
)
from ._effects import EFFECTS, IN_MODEL_EFFECTS
from ._features import gap_bands, gap_features, max_revs, mesh_order, order_spectra, relative_power
from ._localise import localise_bands, localise_gap, residual_parts
from ._measures import band_log_power_gap, classifier_gap, mmd_test
from ._task import check_compatible
from ..io._dataset import SignalBatch
from ._effects import Effect

__all__ = ["GapDiagnosis", "diagnose_gap", "gap_feature_settings"]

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
        The chosen effects joined by ``' + '``, else the ``status``.
    status : str
        ``'no significant gap'`` (neither the MMD permutation test nor the
        domain AUC's interval tells the datasets apart: nothing was
        calibrated), ``'unexplained'`` (no effect is named),
        ``'partly explained'`` (effects named, a significant gap remains) or
        ``'explained'`` (the residual is not significant).
    effects : list of dict
        ``{'name', 'params', 'seed', 'unidentified', 'resimulate'}`` of every
        chosen effect (``resimulate``: an in-model effect's change in words,
        for "re-simulate with ...", else None), in the order applied: ``EFFECTS[name](**params).apply(batch,
        random_state=seed)`` one after the other reproduces the explained
        simulation; ``unidentified`` lists the fitted coordinates the data
        cannot pin down (:func:`~gearpipe.gap._calibrate.unidentified_params`).
    measures : pandas.DataFrame
        Index ``mmd``, ``auc`` and, when both sides hold two classes or
        more, ``classifier`` (the balanced accuracy on the recording of a
        fault classifier trained on the plain simulation, ``baseline``, and on
        the simulation with the effects, ``residual``, intervals over the
        recorded rows; ``reference`` the accuracy cross-validated within the
        recording; ``shrinkage`` the share of the classifier gap, reference
        minus accuracy, removed: :func:`~gearpipe.gap.classifier_gap`); columns ``baseline``, ``baseline_low``,
        ``baseline_high``, ``residual``, ``residual_low``, ``residual_high``,
        ``shrinkage`` (share removed; for the AUC, of its excess over 0.5),
        and ``pvalue_baseline``, ``pvalue_residual`` (MMD permutation test).
        ``mmd`` is the multi-bandwidth MMD² of :func:`~gearpipe.gap.gap_score`,
        ``auc`` the cross-validated domain AUC.
    ranking : pandas.DataFrame
        :func:`~gearpipe.gap.rank_effects`, every candidate.
    combination : pandas.DataFrame
        One row per greedy step: ``step``, ``effect``, ``params``,
        ``score_before`` and ``score_after`` (gap before and after adding the
        effect), ``step_shrinkage`` with ``step_low``, ``step_high``,
        ``total_shrinkage``, ``accepted``, ``reason``.
    localisation, residual_localisation : dict of pandas.DataFrame
        :func:`~gearpipe.gap.localise_gap` of the plain simulation and of the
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
        effects left (:func:`~gearpipe.gap.residual_parts`).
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
    status: str = "explained"

    @property
    def explained(self) -> bool:
        """Whether some effect is named (the gap explained in full or in part)."""
        return self.status in ("explained", "partly explained")

    @property
    def headline(self) -> str:
        """The verdict in one sentence, with how far the gap shrinks."""
        m = self.measures
        p_b, p_r = m.loc["mmd", "pvalue_baseline"], m.loc["mmd", "pvalue_residual"]
        auc = "domain AUC {:.3f} [{:.3f}, {:.3f}]".format(*(m.loc["auc", c] for c in
                                                            ("baseline", "baseline_low", "baseline_high")))
        if self.status == NO_GAP:
            return (f"no significant gap: the datasets cannot be told apart (MMD permutation p = {p_b:.3g}, {auc}); "
                    "no effect was calibrated")
        if self.status == "unexplained":
            return (f"unexplained: a significant gap (MMD p = {p_b:.3g}, {auc}) that no candidate effect removes "
                    "with confidence; see where it lies")
        share = _clip_share(m.loc["mmd", "shrinkage"])
        auc_share = _clip_share(m.loc["auc", "shrinkage"])
        tail = f"; the domain AUC's excess over 0.5 shrinks by {auc_share:.0%}"
        if "classifier" in m.index:
            c = m.loc["classifier"]
            shrink = (f", the classifier gap shrinks by {_clip_share(c['shrinkage']):.0%}"
                      if np.isfinite(c["shrinkage"]) else "")
            tail += (f"; a fault classifier trained on the simulation scores {c['baseline']:.2f} balanced accuracy on "
                     f"the recording, {c['residual']:.2f} [{c['residual_low']:.2f}, {c['residual_high']:.2f}] trained "
                     f"with the effects (within the recording: {c['reference']:.2f}){shrink}")
        # an in-model effect: the simulator, not a post-processing step, should change; a value the data
        # cannot pin down (e.g. a relief amount far above the static deflection) is said to be so
        resim = [e["resimulate"] + (f" ({', '.join(e['unidentified'])} not identified by the data)"
                                    if e.get("unidentified") else "")
                 for e in self.effects if e.get("resimulate")]
        if resim:
            tail += "; re-simulate with " + " and ".join(resim)
        if self.status == "partly explained":
            return (f"partly explained by {self.verdict}: {share:.0%} of the gap, {1 - share:.0%} remains "
                    f"(residual MMD p = {p_r:.3g}){tail}")
        return (f"explained by {self.verdict}: it removes {share:.0%} of the gap (MMD), the residual is not "
                f"significant (p = {p_r:.3g}){tail}")

    def summary(self) -> str:
        """A few lines of plain text: verdict, gap before and after, where it lies."""
        m = self.measures
        lines = [f"verdict: {self.headline}"]
        for name in m.index:
            r = m.loc[name]
            lines.append(
                f"{name}: baseline {r['baseline']:.4g} [{r['baseline_low']:.4g}, {r['baseline_high']:.4g}]"
                f" -> residual {r['residual']:.4g} [{r['residual_low']:.4g}, {r['residual_high']:.4g}]"
                f" (shrinkage {r['shrinkage']:.2f})"
            )
        feats = self.localisation["features"].head(3)["feature"].tolist()
        beyond = self.bands[self.bands["beyond_floor"].astype(bool)] if "beyond_floor" in self.bands else self.bands
        bands = [f"{r['band']} (orders {r['edges']}; {r['note']})" for _, r in beyond.head(3).iterrows()]
        lines.append(f"gap lies mostly in features {feats} and order bands beyond the noise floor "
                     f"{bands if bands else 'none'}")
        rem = self.remaining["features"]["feature"].head(5).tolist() if len(self.remaining["features"]) else []
        lines.append(f"features still apart after the effects: {rem if rem else 'none'}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-writable summary (tables as lists of records)."""

        def records(df):
            return None if df is None else json_safe(df.reset_index().to_dict(orient="records"))

        return {
            "verdict": self.verdict,
            "status": self.status,
            "headline": self.headline,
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


def _clip_share(x):
    """A share of the gap removed, clipped to [0, 1] for the headline (the unbiased MMD² can fall below 0)."""
    return float(np.clip(x, 0.0, 1.0)) if np.isfinite(x) else 0.0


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
    """Greedy forward combination; returns (steps table, chosen effects, batch with them, features, unidentified).

    ``unidentified``: effect name -> the fitted coordinates the data cannot pin down (:func:`unidentified_params`).
    """
    rows, chosen, unidentified = [], [], {}
    current, X_cur = sim_batch, Xs0
    baseline = _score(Xs0, Xr, measure, 0)
    top = ranking.iloc[0]
    if not bool(top["significant"]):
        return pd.DataFrame(rows, columns=_STEP_COLUMNS), chosen, current, X_cur, unidentified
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
        if chosen and getattr(start, "resimulates", False) and any(
                not getattr(e, "resimulates", False) for e, _ in chosen):
            rows.append({"step": step, "effect": row["effect"], "params": dict(row["params"]),
                         "score_before": np.nan, "score_after": np.nan, "step_shrinkage": np.nan,
                         "step_low": np.nan, "step_high": np.nan,
                         "total_shrinkage": _shrinkage(baseline, _score(X_cur, Xr, measure, 0)), "accepted": False,
                         "reason": "a re-simulation cannot follow a post-processing effect (it would drop it); "
                                   "re-simulate with it and diagnose again"})
            continue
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
        if chosen and accepted:  # the first step's agreement is the ranking's
            agrees = auc_agrees(X_new, Xr, _both_measures(X_cur, X_new, Xr, 0)["shrinkage_auc"], n_boot, alpha, rng,
                                min_step_shrinkage)
        else:
            agrees = bool(row.get("auc_agrees", True)) if not chosen else accepted
        disagrees = accepted and not agrees
        accepted = accepted and agrees
        if accepted:
            chosen.append((eff, apply_seed))
            unidentified[row["effect"]] = unidentified_params(
                eff, current, Xr, feature_fn, measure, apply_seed, 0, _score(X_cur, Xr, measure, 0),
                _score(X_new, Xr, measure, 0), fs=current.fs)
            current, X_cur = batch_new, X_new
        rows.append({"step": step, "effect": row["effect"], "params": dict(eff.get_params()),
                     "score_before": before, "score_after": after, "step_shrinkage": shrink,
                     "step_low": low, "step_high": high,
                     "total_shrinkage": _shrinkage(baseline, _score(X_cur, Xr, measure, 0)),
                     "accepted": accepted,
                     "reason": (f"removes a significant share of the remaining gap (lower bound > {threshold:g})"
                                if accepted else f"opens new gaps in {opened}" if opened
                                else "the domain classifier does not agree (AUC barely shrinks)" if disagrees
                                else f"lower bound {low:.2f} <= {threshold:g}")})
    return pd.DataFrame(rows, columns=_STEP_COLUMNS), chosen, current, X_cur, unidentified


def _classifier_rows(Xs0, X_exp, Xr, meta_s, meta_r, label, explained, n_boot, alpha, rng):
    """The classifier gap as a row of the measures table: sim-trained balanced accuracy on the recording."""
    ys, yr = meta_s[label].to_numpy(), meta_r[label].to_numpy()
    if len(np.unique(ys)) < 2 or len(np.unique(yr)) < 2:
        return None
    groups = meta_r["recording_id"].to_numpy() if "recording_id" in meta_r.columns else None
    seed = int(rng.integers(2**31 - 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # convergence of separable classes
        b = classifier_gap(Xs0, ys, Xr, yr, groups_real=groups, n_boot=n_boot, alpha=alpha, random_state=seed)
        r = (classifier_gap(X_exp, ys, Xr, yr, groups_real=groups, n_boot=n_boot, alpha=alpha, random_state=seed)
             if explained else b)
    gap_b, gap_r = b["gap"], r["gap"]
    return {"baseline": b["accuracy"], "baseline_low": b["accuracy_low"], "baseline_high": b["accuracy_high"],
            "residual": r["accuracy"], "residual_low": r["accuracy_low"], "residual_high": r["accuracy_high"],
            "shrinkage": (_shrinkage(gap_b, gap_r) if explained and np.isfinite(gap_b) and gap_b > 0.02
                          else 0.0 if not explained else np.nan),
            "reference": b["reference"], "pvalue_baseline": np.nan, "pvalue_residual": np.nan}


def _significant_gap(pvalue_mmd, auc_low, alpha):
    """A gap is significant when the MMD permutation test rejects or the domain AUC's interval lies above 0.5."""
    return bool(pvalue_mmd <= alpha or (np.isfinite(auc_low) and auc_low > 0.5))


_SIDEBAND_ORDERS, _BAND_WIDTH = (1, 2, 3), 0.5  # the mesh and sideband bands of the features, orders


def _usable_harmonics(z1, spr, sideband_orders, width):
    """How many mesh harmonics, with their sideband bands, lie below the anti-alias limit 0.4 spr."""
    from ..features import usable_harmonics

    try:
        return len(usable_harmonics(z1, spr, sidebands=(max(sideband_orders) + width,)))
    except ParameterError:
        return 1  # gap_bands then says what is too low


NO_GAP = "no significant gap"
_RANKING_COLUMNS = ["effect", "params", "score_before", "score_after", "shrinkage", "shrinkage_low", "shrinkage_high",
                    "auc_agrees", "significant", "n_evals", "apply_seed", "mmd_before", "mmd_after", "shrinkage_mmd",
                    "auc_before", "auc_after", "shrinkage_auc", "new_gaps", "note"]
_STEP_COLUMNS = ["step", "effect", "params", "score_before", "score_after", "step_shrinkage", "step_low",
                 "step_high", "total_shrinkage", "accepted", "reason"]


# ----------------------------------------------------------------------------- spectra
def _order_band_table(batches, z1, spr, n_revs, band_kw, hz_per_order, n_boot, alpha, rng):
    """The band gaps of the averaged relative order spectra, every mesh harmonic to the usable order, with a floor."""
    top = 0.4 * spr
    usable = _usable_harmonics(z1, spr, band_kw["sideband_orders"], band_kw["width"])
    kw = dict(band_kw, n_harmonics=max(band_kw["n_harmonics"], usable))
    bands = gap_bands(z1, top=top, **kw)
    per_signal, spectra = {}, {}
    for name, b in batches.items():
        amp, orders = order_spectra(b, samples_per_rev=spr, n_revs=n_revs)
        per_signal[name] = relative_power(amp, orders, top)
        spectra[name] = per_signal[name].mean(axis=0)
    table = localise_bands(per_signal["sim"], per_signal["real"], orders, bands, z1=z1, hz_per_order=hz_per_order,
                           n_boot=n_boot, alpha=alpha, random_state=rng)
    resid = band_log_power_gap(spectra["explained"], spectra["real"], orders, bands, kind="power").set_index("band")
    table["residual_gap_db"] = resid.loc[table["band"], "gap_db"].to_numpy()
    table["abs_residual_gap_db"] = resid.loc[table["band"], "abs_gap_db"].to_numpy()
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
def _feature_grid(sim_batch, real_batch, z1, n_harmonics):
    """The angle grid (samples per revolution, revolutions) and the band keywords both batches share."""
    from ._features import input_samples_per_rev

    spr_sim, spr_real = input_samples_per_rev(sim_batch), input_samples_per_rev(real_batch)
    n_revs = min(max_revs(sim_batch.n_samples, spr_sim), max_revs(real_batch.n_samples, spr_real))
    spr = max(16, int(_ANGLE_SHARE * min(spr_sim.min(), spr_real.min())))
    # 'usable': every mesh harmonic up to the usable order (a 1-DOF model puts most energy at harmonics 7-11)
    usable = _usable_harmonics(z1, spr, _SIDEBAND_ORDERS, _BAND_WIDTH)
    if isinstance(n_harmonics, str):
        check_option("n_harmonics", n_harmonics, ("usable",))
        n_harmonics = usable
    n_harmonics = ensure_int("n_harmonics", n_harmonics, minimum=1)
    return spr, n_revs, dict(n_harmonics=n_harmonics, sideband_orders=_SIDEBAND_ORDERS, width=_BAND_WIDTH,
                             n_floor_bands=8)


def gap_feature_settings(sim_batch: SignalBatch, real_batch: SignalBatch, *,
                         n_harmonics: int | str = 3) -> dict[str, Any]:
    """The :func:`gap_features` keywords :func:`diagnose_gap` uses for two batches (its ``settings['features']``).

    The mesh order of the simulation, the angle grid both batches can
    resample to (90 % of the fewer samples per input revolution) and the
    revolutions both hold, the mesh and sideband bands.

    Parameters
    ----------
    sim_batch, real_batch : SignalBatch
        The simulation and the recording, as given to :func:`diagnose_gap`.
    n_harmonics : int or 'usable', default=3
        As in :func:`diagnose_gap`.

    Returns
    -------
    dict
        Keywords of :func:`gap_features`: ``z1``, ``samples_per_rev``, ``n_revs``,
        ``n_harmonics``, ``sideband_orders``, ``width``, ``n_floor_bands``.

    Raises
    ------
    ParameterError
        If a batch gives no mesh order or samples per revolution, or ``n_harmonics`` is invalid.
    """
    z1 = mesh_order(sim_batch)
    spr, n_revs, band_kw = _feature_grid(sim_batch, real_batch, z1, n_harmonics)
    return dict(z1=z1, samples_per_rev=spr, n_revs=n_revs, **band_kw)


def diagnose_gap(sim_batch: SignalBatch, real_batch: SignalBatch, *,
                 effects: Sequence[Effect | type[Effect] | str] | None = None,
                 feature_fn: Callable[..., Any] | None = None, measure: str = "mmd", budget: int = 30,
                 n_boot: int = 100, min_shrinkage: float = 0.5, min_step_shrinkage: float = 0.25,
                 min_auc_shrinkage: float = 0.5, max_effects: int = 3, max_candidates: int = 4, alpha: float = 0.05,
                 label: str = "severity", condition: str = "condition", n_harmonics: int | str = 3,
                 progress: Callable[..., Any] | None = None, second_look: str = "all",
                 random_state: int | None = 0) -> GapDiagnosis:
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
        :data:`~gearpipe.gap.EFFECTS` at its default parameters, and of every
        in-model effect (:data:`~gearpipe.gap.IN_MODEL_EFFECTS`, applied by
        re-simulating) when the simulation records its configuration.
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
    min_auc_shrinkage : float, default=0.5
        The domain classifier must agree with the MMD before an effect is
        named: the effect removes at least this share of the AUC's excess over
        0.5, or the classifier can no longer tell the simulation with it from
        the recording (:func:`~gearpipe.gap.auc_agrees`).
    max_effects : int, default=3
        Most effects combined.
    max_candidates : int, default=4
        The top-ranked candidates tried in the combination.
    alpha : float, default=0.05
        Intervals cover ``1 - alpha``; the residual counts as explained when
        the MMD permutation p-value exceeds ``alpha``.
    label, condition : str
        Class and operating-condition columns of both metas.
    n_harmonics : int or 'usable', default=3
        Mesh harmonics with features of their own (power and sidebands) in
        the default features; ``'usable'``: every harmonic up to the usable
        order (:func:`gearpipe.features.usable_harmonics`, 12 on a 20-tooth
        pinion at 614 samples per revolution).  The band localisation covers
        every usable harmonic either way.  3 is the default because the
        benchmark measured it: with all 12 harmonics (63 features instead of
        27) a hidden shaft modulation, calibrated to remove 0.99 of the MMD,
        was no longer named (the domain classifier kept separating the
        two), while with 3 it was (0.995, AUC 1.0 -> 0.73).
    progress : callable, optional
        Called with a line of text as the diagnosis advances (every
        calibrated candidate, the gap test).
    second_look : {'all', 'leader', 'none'}, default='all'
        Which in-model candidates with a scan (a tip relief) get one more
        budget from it: see :func:`~gearpipe.gap.rank_effects`.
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
        or as :func:`~gearpipe.gap.rank_effects`.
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
                             min_step_shrinkage, min_auc_shrinkage, max_effects, max_candidates, alpha, label,
                             condition, n_harmonics, progress, random_state, second_look)


def _diagnose_gap(sim_batch, real_batch, effects, feature_fn, measure, budget, n_boot, min_shrinkage,
                  min_step_shrinkage, min_auc_shrinkage, max_effects, max_candidates, alpha, label, condition,
                  n_harmonics, progress, random_state, second_look="all"):
    from ..io import SignalBatch

    validate_type("sim_batch", sim_batch, SignalBatch)
    validate_type("real_batch", real_batch, SignalBatch)
    check_option("measure", measure, _MEASURES)
    check_option("second_look", second_look, SECOND_LOOKS)
    budget = ensure_int("budget", budget, minimum=1)
    n_boot = ensure_int("n_boot", n_boot, minimum=10)
    max_effects = ensure_int("max_effects", max_effects, minimum=1)
    max_candidates = ensure_int("max_candidates", max_candidates, minimum=1)
    min_shrinkage = check_range("min_shrinkage", min_shrinkage, 0.0, 1.0, high_inclusive=False)
    min_step_shrinkage = check_range("min_step_shrinkage", min_step_shrinkage, 0.0, 1.0, high_inclusive=False)
    min_auc_shrinkage = check_range("min_auc_shrinkage", min_auc_shrinkage, 0.0, 1.0)
    if progress is not None and not callable(progress):
        raise TypeError(f"'progress' must be a callable taking a line of text, got {type(progress).__name__}.")
    alpha = check_range("alpha", alpha, 0.0, 0.5, low_inclusive=False)
    _check_seed(random_state)
    if sim_batch.fs is None:
        raise ParameterError("'sim_batch' has fs=None; the effects act in time and need the simulation's fs.")
    compat = check_compatible(sim_batch.meta, real_batch.meta, label=label, condition=condition,
                              fs_sim=sim_batch.fs, fs_real=real_batch.fs)
    sim_batch, real_batch = _matched(sim_batch, real_batch, label, condition)
    ch_sim, ch_real = list(sim_batch.channels)[0], list(real_batch.channels)[0]
    if ch_sim != ch_real:
        warnings.warn(
            f"The simulation's channel {ch_sim!r} and the recording's {ch_real!r} differ: the two sensors see the "
            "mesh through different paths, and that difference shows as gap (a transmission path, broad humps "
            "in the floor). Simulate the recording's sensor where the simulator has it.",
            UserWarning,
            stacklevel=3,
        )
    rng = np.random.default_rng(random_state)

    z1 = mesh_order(sim_batch)
    if {"z1"} <= set(real_batch.meta.columns) or {"mesh_hz", "speed_hz"} <= set(real_batch.meta.columns):
        z1_real = mesh_order(real_batch)
        if z1_real != z1:
            raise ParameterError(
                f"The simulation has mesh order z1 = {z1:g} but the recording z1 = {z1_real:g}: "
                "simulate the recorded gear pair."
            )
    spr, n_revs, band_kw = _feature_grid(sim_batch, real_batch, z1, n_harmonics)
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

    if effects is None:  # the library, and the in-model effects when the simulation can be re-simulated
        resim = isinstance(sim_batch.info.get("generator"), dict) and not sim_batch.info.get("effects")
        candidates = [cls() for cls in EFFECTS.values()] + ([cls() for cls in IN_MODEL_EFFECTS.values()]
                                                           if resim else [])
    else:
        candidates = list(effects)
    candidates = [_resolve_effect(e, "effects") for e in candidates]
    by_name = {type(e).__name__: e for e in candidates}

    rank_seed = int(rng.integers(2**31 - 1))
    # is there a gap at all? Two indistinguishable datasets stop here, before any calibration
    base = {m: _measure_with_ci(Xs0, Xr, m, n_boot, alpha, rng) for m in _REPORTED}
    p_base = _mmd_pvalue(Xs0, Xr, 200, rng)
    gap_found = _significant_gap(p_base, base["auc"][1], alpha)
    if gap_found:
        ranking = rank_effects(candidates, sim_batch, F_real, feature_fn=feature_fn, measure=measure, budget=budget,
                               n_boot=n_boot, min_shrinkage=min_shrinkage, alpha=alpha, real_batch=real_batch,
                               min_auc_shrinkage=min_auc_shrinkage, progress=progress, second_look=second_look,
                               random_state=rank_seed)
        combination, chosen, explained_batch, X_exp, unidentified = _combine(
            ranking, by_name, sim_batch, Xs0, Xr, list(F_sim.columns), feature_fn, measure, budget, max_effects,
            max_candidates, min_shrinkage, min_step_shrinkage, n_boot, alpha, rng)
    else:
        if progress is not None:
            progress(f"no significant gap (MMD p = {p_base:.3g}, domain AUC {base['auc'][0]:.3f} "
                     f"[{base['auc'][1]:.3f}, {base['auc'][2]:.3f}]): no effect calibrated")
        ranking = pd.DataFrame(columns=_RANKING_COLUMNS)
        combination, chosen, explained_batch, X_exp = pd.DataFrame(columns=_STEP_COLUMNS), [], sim_batch, Xs0
        unidentified = {}
    F_exp = pd.DataFrame(X_exp, columns=F_sim.columns)

    rows = {}
    for m in _REPORTED:
        b = base[m]
        r = _measure_with_ci(X_exp, Xr, m, n_boot, alpha, rng) if chosen else b
        shift = 0.5 if m == "auc" else 0.0
        rows[m] = {"baseline": b[0], "baseline_low": b[1], "baseline_high": b[2], "residual": r[0],
                   "residual_low": r[1], "residual_high": r[2],
                   "shrinkage": _shrinkage(b[0] - shift, r[0] - shift) if chosen else 0.0}
    measures = pd.DataFrame.from_dict(rows, orient="index")
    measures["pvalue_baseline"] = [p_base] + [np.nan]
    measures["pvalue_residual"] = ([_mmd_pvalue(X_exp, Xr, 200, rng)] if chosen else [p_base]) + [np.nan]
    clf = _classifier_rows(Xs0, X_exp, Xr, sim_batch.meta, real_batch.meta, label, bool(chosen), n_boot, alpha, rng)
    if clf is not None:
        measures = pd.concat([measures, pd.DataFrame.from_dict({"classifier": clf}, orient="index")])
    if not gap_found:
        status = NO_GAP
    elif not chosen:
        status = "unexplained"
    elif _significant_gap(measures.loc["mmd", "pvalue_residual"], measures.loc["auc", "residual_low"], alpha):
        status = "partly explained"
    else:
        status = "explained"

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
    speed = pd.to_numeric(real_batch.meta.get("speed_hz", pd.Series(dtype=float)), errors="coerce")
    hz_per_order = float(speed.median()) if real_batch.fs is not None and speed.notna().all() and len(speed) else None
    bands, spectra = _order_band_table(batches, z1, spr, n_revs, band_kw, hz_per_order, n_boot, alpha, rng)
    freq_bands = None
    if real_batch.fs is not None and float(real_batch.fs) == float(sim_batch.fs):
        freq_bands = _frequency_band_table(batches, float(sim_batch.fs))
    remaining = {
        "features": residual_parts(localisation["features"], residual_loc["features"], min_after=_NOISE_STD),
        "bands": residual_parts(  # the bands beyond the noise floor only
            bands.loc[bands["beyond_floor"], ["band", "abs_gap_db"]],
            bands.loc[bands["beyond_floor"], ["band", "abs_residual_gap_db"]].rename(
                columns={"abs_residual_gap_db": "abs_gap_db"}),
            min_after=_NOISE_DB),
    }
    settings = dict(measure=measure, budget=budget, n_boot=n_boot, min_shrinkage=min_shrinkage,
                    min_step_shrinkage=min_step_shrinkage, min_auc_shrinkage=min_auc_shrinkage, max_effects=max_effects, max_candidates=max_candidates,
                    alpha=alpha, label=label, condition=condition, random_state=random_state,
                    second_look=second_look, n_sim=int(sim_batch.n_signals), n_real=int(real_batch.n_signals), z1=z1, n_revs=n_revs,
                    samples_per_rev=spr, features=feature_settings,
                    candidates=list(by_name))
    verdict = " + ".join(type(e).__name__ for e, _ in chosen) if chosen else status
    return GapDiagnosis(
        verdict=verdict, status=status,
        effects=[{"name": type(e).__name__, "params": dict(e.get_params()), "seed": seed,
                  "unidentified": unidentified.get(type(e).__name__, []),
                  "resimulate": (e.describe(sim_batch.info.get("generator")) if getattr(e, "resimulates", False)
                                 else None)} for e, seed in chosen],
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
