"""The report of a gap diagnosis: a folder of Markdown, JSON, CSV tables and figures, and its MLflow run.

:func:`write_report` writes a :class:`~gearpipe.gap.GapDiagnosis` to a folder,
atomically (built in a temporary sibling folder, then renamed into place, as
:func:`~gearpipe.io.write_dataset` does)::

    report.md                  the verdict in plain words, the tables, the figures, the settings
    diagnosis.json             GapDiagnosis.to_dict()
    tables/measures.csv        gap measures before / after the effects, intervals, p-values
    tables/ranking.csv         every candidate effect, calibrated, with its shrinkage
    tables/combination.csv     the greedy combination steps
    tables/features.csv        per-feature gap before and after the effects
    tables/bands.csv           order-band log-power gaps (dB) before and after
    tables/frequency_bands.csv the same in Hz (only when both sampling rates are known)
    tables/conditions.csv      per-condition gap before and after
    tables/classes.csv         per-class gap before and after
    tables/remaining.csv       the localised parts the effects left (features and bands)
    figures/feature_distributions.png   simulated vs recorded (and with the effects) distributions
    figures/order_spectra.png           averaged relative order spectra, dB, gap bands shaded
    figures/shrinkage.png               share of the gap each effect removes, MMD and AUC
    figures/conditions.png              gap per operating condition
    figures/classes.png                 gap per class

The ``plot_*`` functions draw each figure on a new
:class:`matplotlib.figure.Figure` (no pyplot state; nothing is shown) and
return it.  :func:`log_report` logs the metrics, the tables, the figures, the
Markdown and the JSON to one MLflow run.
"""
from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._validation import ParameterError, check_option, ensure_int, validate_type
from ..io._atomic import atomic_folder
from ..tracking._mlflow import Tracker
from ._diagnose import GapDiagnosis

__all__ = [
    "check_report_target",
    "log_report",
    "plot_conditions",
    "plot_feature_distributions",
    "plot_order_spectra",
    "plot_shrinkage",
    "report_markdown",
    "report_metrics",
    "report_tables",
    "write_report",
]

_DPI = 110
_TOP_FEATURES = 6  # panels of the feature-distribution figure
_TOP_ROWS = 10  # rows of the long tables in report.md
_TOP_BANDS = 5  # bands highlighted in the spectrum figure
_MAX_LISTED_VALUES = 6  # a longer parameter sequence is summarised in the text
_MAX_GROUPS = 20  # rows of the condition / class tables in report.md
_REPORT_FILES = ("report.md", "diagnosis.json")
_COLOURS = {"real": "0.15", "sim": "tab:blue", "explained": "tab:orange"}
_LABELS = {"real": "recorded", "sim": "simulated", "explained": "simulated + effects"}
_FIGURES = {  # file stem -> (plotting function name, keyword arguments, caption)
    "feature_distributions": ("plot_feature_distributions", {},
                              "Distributions of the features with the largest gap"),
    "order_spectra": ("plot_order_spectra", {}, "Averaged relative order spectra; the largest band gaps in red"),
    "shrinkage": ("plot_shrinkage", {}, "Share of the gap each candidate effect removes"),
    "conditions": ("plot_conditions", {"by": "conditions"}, "Gap per operating condition"),
    "classes": ("plot_conditions", {"by": "classes"}, "Gap per class"),
}


def _check_diagnosis(diagnosis):
    from ._diagnose import GapDiagnosis

    return validate_type("diagnosis", diagnosis, GapDiagnosis)


# ----------------------------------------------------------------------------- formatting
def _num(value, fmt=".4g"):
    """A number for a table cell; NaN and None as an en dash."""
    if value is None:
        return "–"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(v):
        return "–" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return format(v, fmt)


def _interval(est, low, high, fmt=".3g"):
    if low is None or high is None or not (np.isfinite(low) and np.isfinite(high)):
        return _num(est, fmt)
    return f"{_num(est, fmt)} [{_num(low, fmt)}, {_num(high, fmt)}]"


def _pct(value):
    return "–" if value is None or not np.isfinite(value) else f"{100 * value:.0f} %"


def _params(params):
    """``{'snr_db': 11.88, 'colour': 0.41}`` as ``snr_db = 11.9, colour = 0.414``."""
    if not params:
        return ""
    parts = []
    for k, v in dict(params).items():
        if isinstance(v, (float, np.floating)):
            v = _num(v, ".3g")
        elif isinstance(v, (list, tuple, np.ndarray)) and len(v) > _MAX_LISTED_VALUES:
            # a per-tooth pattern: its size and spread, not 40 numbers (the CSV and JSON keep them all)
            arr = np.asarray(v, dtype=float)
            v = f"{len(arr)} values, rms {_num(float(np.sqrt(np.mean(arr ** 2))), '.3g')}"
        elif isinstance(v, (list, tuple, np.ndarray)):
            v = "[" + ", ".join(_num(x, ".3g") if isinstance(x, (float, np.floating)) else str(x) for x in v) + "]"
        parts.append(f"{k} = {v}")
    return ", ".join(parts)


def _cell(value):
    text = value if isinstance(value, str) else _num(value)
    return text.replace("|", "\\|").replace("\n", " ")


def _md_table(header, rows):
    """A GitHub Markdown table of already formatted cells."""
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _json_cell(value):
    """Dicts and lists in a CSV cell as JSON text."""
    from ._diagnose import json_safe

    if isinstance(value, (dict, list, tuple)):
        return json.dumps(json_safe(value), default=str)
    return value


# ----------------------------------------------------------------------------- tables
def _with_after(before, after, key, columns):
    """``before`` with the ``columns`` of ``after`` (matched on ``key``) appended as ``<column>_after``."""
    if key not in before.columns or key not in after.columns:
        return before.copy()
    extra = after[[key] + [c for c in columns if c in after.columns]]
    extra = extra.rename(columns={c: f"{c}_after" for c in columns})
    return before.merge(extra, on=key, how="left")


def report_tables(diagnosis):
    """The CSV tables of a report, as DataFrames.

    Parameters
    ----------
    diagnosis : GapDiagnosis

    Returns
    -------
    dict of str to pandas.DataFrame
        ``measures`` (index as a ``measure`` column), ``ranking`` (with a
        ``rank`` column), ``combination``, ``features`` (the baseline
        localisation with ``wasserstein_after``, ``wasserstein_low_after``,
        ``wasserstein_high_after``, ``mean_shift_after``, ``std_ratio_after``
        of the simulation with the effects), ``bands``, ``frequency_bands``
        (only when the diagnosis has them), ``conditions`` and ``classes``
        (with ``mmd_after``, ``auc_after``) and ``remaining`` (``kind`` ``'feature'``
        or ``'band'``, ``part``, ``before``, ``after``, ``remaining`` and
        ``unit``: recorded standard deviations or dB).  Dict-valued cells
        (effect parameters) are JSON text.
    """
    d = _check_diagnosis(diagnosis)
    tables = {"measures": d.measures.rename_axis("measure").reset_index()}
    ranking = d.ranking.copy().reset_index(drop=True)
    ranking.insert(0, "rank", np.arange(1, len(ranking) + 1))
    tables["ranking"] = ranking
    tables["combination"] = d.combination.copy()
    loc, res = d.localisation, d.residual_localisation
    tables["features"] = _with_after(loc["features"], res["features"], "feature",
                                     ["wasserstein", "wasserstein_low", "wasserstein_high", "mean_shift",
                                      "std_ratio"])
    tables["bands"] = d.bands.copy()
    if d.frequency_bands is not None:
        tables["frequency_bands"] = d.frequency_bands.copy()
    tables["conditions"] = _with_after(loc["conditions"], res["conditions"], "condition", ["mmd", "auc"])
    tables["classes"] = _with_after(loc["classes"], res["classes"], "class", ["mmd", "auc"])
    parts = []
    for kind, key, unit in (("feature", "feature", "recorded std"), ("band", "band", "dB")):
        t = d.remaining[f"{kind}s"]
        parts.append(pd.DataFrame({"kind": kind, "part": t[key].to_numpy() if key in t else [],
                                   "before": t.get("before", pd.Series(dtype=float)).to_numpy(),
                                   "after": t.get("after", pd.Series(dtype=float)).to_numpy(),
                                   "remaining": t.get("remaining", pd.Series(dtype=float)).to_numpy(),
                                   "unit": unit}))
    tables["remaining"] = pd.concat(parts, ignore_index=True)
    for t in tables.values():
        for col in t.columns:
            if t[col].dtype == object:
                t[col] = t[col].map(_json_cell)
    return tables


def report_metrics(diagnosis):
    """The scalar results of a diagnosis, flat, as MLflow metrics.

    ``mmd_baseline``, ``mmd_baseline_low``, ``mmd_baseline_high``,
    ``mmd_residual`` (and its interval), ``mmd_shrinkage``, the same for
    ``auc``, ``mmd_pvalue_baseline``, ``mmd_pvalue_residual``, ``n_effects``,
    ``explained`` (1 or 0) and ``shrinkage.<Effect>`` (on the calibrated
    measure) of every ranked candidate.  Non-finite values are left out.
    """
    d = _check_diagnosis(diagnosis)
    out = {}
    for name, row in d.measures.iterrows():
        for col in ("baseline", "baseline_low", "baseline_high", "residual", "residual_low", "residual_high",
                    "shrinkage"):
            out[f"{name}_{col}"] = row.get(col)
    if "mmd" in d.measures.index:
        out["mmd_pvalue_baseline"] = d.measures.loc["mmd", "pvalue_baseline"]
        out["mmd_pvalue_residual"] = d.measures.loc["mmd", "pvalue_residual"]
    out["n_effects"] = len(d.effects)
    out["explained"] = int(d.explained)
    for _, row in d.ranking.iterrows():
        out[f"shrinkage.{row['effect']}"] = row["shrinkage"]
    clean = {}
    for k, v in out.items():
        try:
            v = float(v)
        except (TypeError, ValueError):
            continue
        if np.isfinite(v):
            clean[k] = v
    return clean


# ----------------------------------------------------------------------------- the Markdown
def _verdict_text(d):
    m = d.measures
    alpha = d.settings.get("alpha", 0.05)
    measure = d.settings.get("measure", "mmd")
    min_shrinkage = d.settings.get("min_shrinkage", 0.5)
    lines = []
    if d.explained:
        named = "; ".join((f"**{e['name']}** ({_params(e['params'])})" if e["params"] else f"**{e['name']}**")
                          + (f" — not identified by the data: {', '.join(e['unidentified'])}"
                             if e.get("unidentified") else "")
                          for e in d.effects)
        lines.append(f"**Verdict: {d.headline}.**")
        lines.append(f"- Named: {named}, with the calibrated parameters given.")
        resim = [e["resimulate"] for e in d.effects if e.get("resimulate")]
        if resim:
            lines.append(f"- **Re-simulate with {' and '.join(resim)}**: an in-model effect, computed by the "
                         "simulator (a post-processing step cannot reproduce it).")
        for name in m.index:
            r = m.loc[name]
            what = "MMD²" if name == "mmd" else "domain AUC (share of its excess over 0.5)"
            lines.append(f"- The effects remove {_pct(r['shrinkage'])} of the {what}: "
                         f"{_interval(r['baseline'], r['baseline_low'], r['baseline_high'])} → "
                         f"{_interval(r['residual'], r['residual_low'], r['residual_high'])}.")
        if "auc" in m.index and m.loc["auc", "residual"] >= 0.95:
            lines.append(f"- A domain classifier still tells the two apart (AUC {_num(m.loc['auc', 'residual'], '.3g')}"
                         "): some feature keeps a difference the effects do not reproduce.")
        p = m.loc["mmd", "pvalue_residual"] if "mmd" in m.index else np.nan
        if np.isfinite(p) and p > alpha:
            lines.append(f"- What is left is not significant (MMD permutation p = {_num(p, '.3g')} > {alpha:g}): "
                         "the simulation with these effects cannot be told from the recording by this test.")
        elif np.isfinite(p):
            lines.append(f"- A significant gap remains (MMD permutation p = {_num(p, '.3g')} ≤ {alpha:g}); "
                         "see *What remains* for where it lies.")
    elif getattr(d, "status", "") == "no significant gap":
        lines.append(f"**Verdict: {d.headline}.** The simulation already matches the recording within the sampling "
                     "noise of these sizes; there is no gap for an effect to explain.")
    else:
        lines.append("**Verdict: unexplained.** No candidate effect removes a significant share of the gap, so none "
                     "is named.")
        if len(d.ranking):
            top = d.ranking.iloc[0]
            lines.append(f"- The best candidate, {top['effect']} ({_params(top['params'])}), removes "
                         f"{_interval(top['shrinkage'], top['shrinkage_low'], top['shrinkage_high'], '.2f')} of the "
                         f"{measure.upper()} gap; it would need the lower end of the interval above "
                         f"{min_shrinkage:g}.")
        if "mmd" in m.index:
            r = m.loc["mmd"]
            lines.append(f"- The gap itself: MMD² {_interval(r['baseline'], r['baseline_low'], r['baseline_high'])}, "
                         f"permutation p = {_num(r['pvalue_baseline'], '.3g')}; domain AUC "
                         f"{_interval(*(m.loc['auc', c] for c in ('baseline', 'baseline_low', 'baseline_high')))}.")
    feats = d.residual_localisation["features"].head(3)["feature"].tolist()
    col = "abs_residual_gap_db" if d.explained else "abs_gap_db"
    shown = d.bands[d.bands["beyond_floor"].astype(bool)] if "beyond_floor" in d.bands else d.bands
    bands = shown.sort_values(col, ascending=False, kind="stable").head(3)["band"].tolist() if len(shown) else []
    where = "The residual gap" if d.explained else "The gap"
    parts = [f"features {', '.join(f'`{f}`' for f in feats)}" if feats else None,
             f"order bands {', '.join(f'`{b}`' for b in bands)}" if bands else None]
    for key, what in (("conditions", "condition"), ("classes", "class")):
        t = d.residual_localisation[key]
        if len(t) > 1:
            parts.append(f"{what} `{t.iloc[0][what]}` (MMD² {_num(t.iloc[0]['mmd'], '.3g')})")
    parts = [p for p in parts if p]
    if parts and getattr(d, "status", "") != "no significant gap":
        lines.append(f"- {where} lies mostly in {'; '.join(parts)}.")
    return "\n".join(lines)


def _measures_section(d):
    rows = []
    for name, r in d.measures.iterrows():
        rows.append([name.upper(), _interval(r["baseline"], r["baseline_low"], r["baseline_high"], ".4g"),
                     _interval(r["residual"], r["residual_low"], r["residual_high"], ".4g"),
                     _num(r["shrinkage"], ".2f"), _num(r.get("pvalue_baseline"), ".3g"),
                     _num(r.get("pvalue_residual"), ".3g")])
    alpha = d.settings.get("alpha", 0.05)
    clf = ""
    if "classifier" in d.measures.index:
        ref = d.measures.loc["classifier"].get("reference", np.nan)
        clf = (" CLASSIFIER: balanced accuracy on the recording of a fault classifier trained on the simulation "
               f"(with the effects), against {_num(ref, '.3g')} cross-validated within the recording; its shrinkage "
               "the share of that classifier gap removed.")
    return ("## Gap measures\n\n"
            + _md_table(["measure", "baseline [interval]", "with the effects [interval]", "shrinkage",
                         "p baseline", "p with the effects"], rows)
            + f"\n\nMMD: multi-bandwidth MMD² on the standardised features; AUC: cross-validated domain-classifier "
              f"AUC (0.5 = indistinguishable), its shrinkage the share of the excess over 0.5 removed.{clf} "
              f"Intervals: {100 * (1 - alpha):.0f} % percentile bootstrap; p: MMD permutation test.")


def _share(value, low=None, high=None):
    """A share of the gap removed, clipped at 1 and flagged (the unbiased MMD² can fall below 0)."""
    if value is None or not np.isfinite(value):
        return "–"
    text = f"{min(value, 1.0):.2f}" + (f" (flagged: {value:.2f} > 1, sampling noise)" if value > 1 else "")
    if low is not None and high is not None and np.isfinite(low) and np.isfinite(high):
        text += f" [{low:.2f}, {min(high, 1.0):.2f}]"
    return text


def _kind(name):
    from ._effects import IN_MODEL_EFFECTS

    return "re-simulated" if name in IN_MODEL_EFFECTS else "post-processing"


def _ranking_section(d):
    measure = d.settings.get("measure", "mmd").upper()
    if not len(d.ranking):
        return "## Effect ranking\n\nNo candidate was calibrated: there is no significant gap to explain."
    mmd, auc, params = [], [], []
    named = {e["name"]: e for e in d.effects}
    for i, r in enumerate(d.ranking.itertuples(index=False), start=1):
        r = r._asdict()
        mmd.append([i, r["effect"], _kind(r["effect"]), _share(r["shrinkage"], r["shrinkage_low"], r["shrinkage_high"]),
                    "**yes**" if r["significant"] else "no", _opened(r.get("new_gaps")), r.get("note") or ""])
        auc.append([r["effect"], _num(r.get("auc_before"), ".3f"), _num(r.get("auc_after"), ".3f"),
                    _share(r.get("shrinkage_auc")), "yes" if r.get("auc_agrees") else "no"])
        unidentified = set(named[r["effect"]]["unidentified"]) if r["effect"] in named else None
        for k, v in dict(r["params"] or {}).items():
            if k in _bounds(r["effect"]):
                state = ("–" if unidentified is None else "**not identified**" if k in unidentified
                         or any(u.startswith(k + "[") for u in unidentified) else "identified")
                params.append([r["effect"], k, _params({k: v}).split(" = ", 1)[-1], state])
    threshold = d.settings.get("min_shrinkage", 0.5)
    text = ("## Effect ranking\n\n"
            f"Each candidate calibrated alone on the plain simulation ({measure}); one table per quantity. "
            "Re-simulated candidates are computed by the simulator (tip relief, backlash, damping, model, fault "
            "geometry); the others post-process the simulated signals.\n\n"
            f"### Share of the {measure} gap removed\n\n"
            + _md_table(["rank", "effect", "kind", f"shrinkage ({measure}) [interval]", "significant",
                         "opens new gaps in", "note"], mmd)
            + f"\n\nSignificant: the lower end of the interval exceeds {threshold:g}, the effect opens no new gap "
              "(no feature ends twice, and one standard deviation, farther from the recording than the plain "
              "simulation), and the domain classifier agrees. A share above 1 is shown as 1 and flagged.\n\n"
              "### Domain classifier AUC\n\n"
            + _md_table(["effect", "AUC, plain simulation", "AUC, with the effect", "share of the excess over 0.5 "
                         "removed", "agrees"], auc)
            + "\n\nAgrees: the AUC's excess over 0.5 shrinks by at least "
              f"{d.settings.get('min_auc_shrinkage', 0.5):g}, or its interval with the effect reaches 0.5.")
    if "classifier" in d.measures.index:
        c = d.measures.loc["classifier"]
        rows = [["plain simulation", _interval(c["baseline"], c["baseline_low"], c["baseline_high"], ".2f"),
                 _num(c["reference"] - c["baseline"], ".2f")]]
        if d.effects:
            rows.append([f"simulation + {d.verdict}", _interval(c["residual"], c["residual_low"], c["residual_high"],
                                                                ".2f"), _num(c["reference"] - c["residual"], ".2f")])
        text += ("\n\n### Classifier gap\n\n"
                 + _md_table(["fault classifier trained on", "balanced accuracy on the recording [interval]",
                              "gap to the within-recording reference"], rows)
                 + f"\n\nReference: {_num(c['reference'], '.2f')}, cross-validated within the recording; share of "
                   f"the classifier gap removed: {_share(c['shrinkage'])}.")
    if params:
        text += ("\n\n### Calibrated parameters\n\n"
                 + _md_table(["effect", "parameter", "value", "identified by the data"], params)
                 + "\n\nIdentified: checked for the named effects only (moving a parameter across its box changes "
                   "the gap by at least 5 % of what the effect removed); '–' not checked.")
    return text


def _bounds(name):
    from ._effects import EFFECTS, IN_MODEL_EFFECTS

    cls = EFFECTS.get(name) or IN_MODEL_EFFECTS.get(name)
    return {} if cls is None else cls.bounds


def _opened(features, n=4):
    features = list(features) if isinstance(features, (list, tuple)) else []
    if not features:
        return "–"
    more = f" (+{len(features) - n})" if len(features) > n else ""
    return ", ".join(f"`{f}`" for f in features[:n]) + more


def _combination_section(d):
    c = d.combination
    if not len(c):
        why = ("there is no significant gap" if getattr(d, "status", "") == "no significant gap"
               else "the top-ranked effect does not remove the gap significantly")
        return f"## Greedy combination\n\nNot run: {why}, so no effect is combined."
    rows = [[int(r["step"]), r["effect"], _params(r["params"]) or "–", _num(r["score_before"], ".4g"),
             _num(r["score_after"], ".4g"), _interval(r["step_shrinkage"], r["step_low"], r["step_high"], ".2f"),
             _num(r["total_shrinkage"], ".2f"), "**yes**" if r["accepted"] else "no", r["reason"]]
            for _, r in c.iterrows()]
    return ("## Greedy combination\n\n"
            + _md_table(["step", "effect", "parameters", "gap before", "gap after", "step shrinkage [interval]",
                         "total shrinkage", "kept", "reason"], rows)
            + "\n\nEach step calibrates the next candidate on top of the effects kept so far.")


def _band_table(d, bands, code=False):
    rows = [[f"`{r['band']}`" if code else r["band"], int(r["n_bins"]), _num(r["gap_db"], "+.1f")]
            + ([_num(r["residual_gap_db"], "+.1f")] if d.explained else [])
            for _, r in bands.iterrows()]
    return _md_table(["band", "bins", "gap (dB)"] + (["with the effects (dB)"] if d.explained else []), rows)


def _localisation_section(d):
    loc, res = d.localisation, d.residual_localisation
    out = ["## Where the gap lies"]
    f = _with_after(loc["features"], res["features"], "feature", ["wasserstein"])
    rows = [[int(r["rank"]), f"`{r['feature']}`",
             _interval(r["wasserstein"], r["wasserstein_low"], r["wasserstein_high"], ".3g"),
             _num(r["mean_shift"], ".3g"), _num(r["std_ratio"], ".3g"), _num(r["importance"], ".3g"),
             _num(r["share"], ".2f")] + ([_num(r.get("wasserstein_after"), ".3g")] if d.explained else [])
            for _, r in f.head(_TOP_ROWS).iterrows()]
    out.append(f"### Features (top {min(_TOP_ROWS, len(f))} of {len(f)})\n\n"
               + _md_table(["rank", "feature", "Wasserstein [interval]", "mean shift", "std ratio", "importance",
                            "share"] + (["Wasserstein with the effects"] if d.explained else []), rows)
               + "\n\nIn recorded standard deviations; mean shift = (recorded − simulated) mean; std ratio = "
                 "simulated / recorded; importance: drop of the domain AUC when the feature is permuted.")
    b = d.bands
    if "beyond_floor" in b:
        beyond = b[b["beyond_floor"].astype(bool)]
        rows = [[f"`{r['band']}`", r["edges"] + (f" ({r['edges_hz']} Hz)" if r.get("edges_hz") else ""),
                 _interval(r["gap_db"], r["gap_low"], r["gap_high"], "+.1f"), r["shape"], r["note"]]
                + ([_num(r["residual_gap_db"], "+.1f")] if d.explained else [])
                for _, r in beyond.head(_TOP_ROWS).iterrows()]
        head = f"### Order bands beyond the noise floor ({len(beyond)} of {len(b)})\n\n"
        out.append(head + (_md_table(["band", "edges (orders)", "gap (dB) [interval]", "shape", "strongest line"]
                                     + (["with the effects (dB)"] if d.explained else []), rows) if rows else
                           "No band differs beyond the spread that resampling the signals gives it.")
                   + "\n\nRecorded minus simulated band power of the averaged relative order spectra, every mesh "
                     "harmonic to the usable order; a band is listed when its bootstrap interval (the signals of "
                     "both sides resampled: the noise floor) excludes 0. Shape 'broad': a mesh or sideband band as "
                     "far off as its surrounding floor (a hump, not a sideband line).")
    else:
        out.append(f"### Order bands (top {min(_TOP_ROWS, len(b))} of {len(b)})\n\n"
                   + _band_table(d, b.head(_TOP_ROWS), code=True)
                   + "\n\nRecorded minus simulated band power of the averaged relative order spectra.")
    for key, what in (("conditions", "condition"), ("classes", "class")):
        t = _with_after(loc[key], res[key], what, ["mmd", "auc"])
        if not len(t):
            out.append(f"### {key.capitalize()}\n\nNo {what} is in both datasets' metadata.")
            continue
        rows = [[int(r["rank"]), f"`{r[what]}`", int(r["n_sim"]), int(r["n_real"]), _num(r["mmd"], ".3g"),
                 _num(r["auc"], ".3g")]
                + ([_num(r.get("mmd_after"), ".3g"), _num(r.get("auc_after"), ".3g")] if d.explained else [])
                + ["yes" if r["low_power"] else "no"]
                for _, r in t.head(_MAX_GROUPS).iterrows()]
        more = f" (top {_MAX_GROUPS} of {len(t)})" if len(t) > _MAX_GROUPS else ""
        out.append(f"### {key.capitalize()}{more}\n\n"
                   + _md_table(["rank", what, "n sim", "n real", "MMD²", "AUC"]
                               + (["MMD² with the effects", "AUC with the effects"] if d.explained else [])
                               + ["low power"], rows))
    unmatched = {k: v for k, v in loc.get("unmatched", {}).items() if v}
    if unmatched:
        out.append("Left out (on one side only): "
                   + "; ".join(f"{k.replace('_', ' ')}: {', '.join(map(str, v[:10]))}" for k, v in unmatched.items())
                   + ".")
    return "\n\n".join(out)


def _remaining_section(d):
    out = ["## What remains"]
    if not d.explained:
        out.append("No effect was applied: the whole gap above remains.")
        return "\n\n".join(out)
    f, b = d.remaining["features"], d.remaining["bands"]
    if not len(f) and not len(b):
        out.append("No localised part keeps its gap beyond sampling noise after the effects.")
    if len(f):
        rows = [[f"`{r['feature']}`", _num(r["before"], ".3g"), _num(r["after"], ".3g"), _num(r["remaining"], ".2f")]
                for _, r in f.head(_TOP_ROWS).iterrows()]
        out.append("### Features still apart\n\n"
                   + _md_table(["feature", "before", "after", "after / before"], rows)
                   + "\n\nWasserstein distance in recorded standard deviations.")
    if len(b):
        rows = [[f"`{r['band']}`", _num(r["before"], ".1f"), _num(r["after"], ".1f"), _num(r["remaining"], ".2f")]
                for _, r in b.head(_TOP_ROWS).iterrows()]
        out.append("### Order bands still apart\n\n" + _md_table(["band", "before (dB)", "after (dB)",
                                                                  "after / before"], rows))
    return "\n\n".join(out)


def _frequency_section(d):
    fb = d.frequency_bands
    if fb is None:
        return None
    return ("## Frequency bands\n\n" + _band_table(d, fb)
            + "\n\nRecorded minus simulated band power of the averaged relative Welch spectra.")


def _settings_section(d):
    from ._diagnose import json_safe

    rows = [[k, v if isinstance(v, str) else json.dumps(json_safe(v), default=str)] for k, v in d.settings.items()]
    compat = d.compatibility
    rows.append(["shared classes", ", ".join(map(str, getattr(compat, "classes", []))) or "–"])
    rows.append(["shared conditions", ", ".join(map(str, getattr(compat, "conditions", []))) or "–"])
    return "## Settings\n\n" + _md_table(["setting", "value"], rows)


def report_markdown(diagnosis, *, title=None, figures=None):
    """The text of ``report.md``.

    Parameters
    ----------
    diagnosis : GapDiagnosis
    title : str, optional
        First heading; by default ``'Sim-to-real gap diagnosis'``.
    figures : dict of str to (str, str), optional
        Name -> (relative image path, caption) embedded in a Figures section.

    Returns
    -------
    str
    """
    d = _check_diagnosis(diagnosis)
    s = d.settings
    head = f"# {title or 'Sim-to-real gap diagnosis'}\n\n"
    if "n_sim" in s and "n_real" in s:
        head += (f"{s['n_sim']} simulated and {s['n_real']} recorded signals compared on "
                 f"{d.sim_features.shape[1]} level-free order-domain features; candidates: "
                 f"{', '.join(s.get('candidates', [])) or '–'}.\n\n")
    sections = [head + _verdict_text(d), _measures_section(d), _ranking_section(d), _combination_section(d),
                _localisation_section(d), _remaining_section(d), _frequency_section(d)]
    if figures:
        sections.append("## Figures\n\n" + "\n\n".join(f"![{cap}]({path})\n\n*{cap}.*"
                                                       for path, cap in figures.values()))
    sections.append(_settings_section(d))
    return "\n\n".join(s for s in sections if s) + "\n"


# ----------------------------------------------------------------------------- figures
def _figure(nrows=1, ncols=1, *, figsize=(7, 4), **kw):
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def plot_feature_distributions(diagnosis, *, features=None, n_features=_TOP_FEATURES, bins=20):
    """Histograms of features, simulated against recorded (and with the effects, when explained).

    Parameters
    ----------
    diagnosis : GapDiagnosis
    features : sequence of str, optional
        The features to draw; by default the ``n_features`` with the largest
        gap (the baseline localisation).
    n_features : int, default=6
    bins : int, default=20
        Bins per panel, shared by the distributions of a panel.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per feature, titled with its Wasserstein distance (recorded
        standard deviations) and interval.
    """
    d = _check_diagnosis(diagnosis)
    bins = ensure_int("bins", bins, minimum=2)
    table = d.localisation["features"].set_index("feature")
    after = d.residual_localisation["features"].set_index("feature")
    if features is None:
        names = table.index[: ensure_int("n_features", n_features, minimum=1)].tolist()
    else:
        names = [features] if isinstance(features, str) else list(features)
        unknown = [f for f in names if f not in d.sim_features.columns]
        if unknown or not names:
            raise ParameterError(f"'features' {unknown or names} are not features of the diagnosis; it has "
                                 f"{list(d.sim_features.columns)[:30]}.")
    ncols = min(3, len(names))
    nrows = math.ceil(len(names) / ncols)
    fig, axes = _figure(nrows, ncols, figsize=(3.6 * ncols + 0.4, 2.7 * nrows + 0.3))
    sides = [("real", d.real_features), ("sim", d.sim_features)]
    if d.explained:
        sides.append(("explained", d.explained_features))
    for k, ax in enumerate(axes.flat):
        if k >= len(names):
            ax.set_visible(False)
            continue
        name = names[k]
        values = {side: np.asarray(t[name], dtype=float) for side, t in sides}
        allv = np.concatenate(list(values.values()))
        allv = allv[np.isfinite(allv)]
        lo, hi = (float(allv.min()), float(allv.max())) if allv.size else (0.0, 1.0)
        if hi <= lo:
            pad = max(abs(lo) * 0.01, 1e-12)
            lo, hi = lo - pad, hi + pad
        edges = np.linspace(lo, hi, bins + 1)
        for side, v in values.items():
            style = ({"histtype": "stepfilled", "alpha": 0.35} if side == "real"
                     else {"histtype": "step", "lw": 1.6, "ls": "-" if side == "sim" else "--"})
            ax.hist(v[np.isfinite(v)], bins=edges, density=True, color=_COLOURS[side], label=_LABELS[side], **style)
        title = name
        if name in table.index:
            r = table.loc[name]
            title += f"\nW = {_interval(r['wasserstein'], r['wasserstein_low'], r['wasserstein_high'], '.2g')} σ"
            if d.explained and name in after.index:
                title += f" → {_num(after.loc[name, 'wasserstein'], '.2g')} σ"
        ax.set_title(title, fontsize="small")
        ax.tick_params(labelsize="x-small")
        if k % ncols == 0:
            ax.set_ylabel("density", fontsize="small")
    axes.flat[0].legend(fontsize="x-small")
    fig.suptitle("Feature distributions (largest gaps first)" if features is None else "Feature distributions",
                 fontsize="medium")
    return fig


def _band_intervals(spec):
    """A band of ``spectra['bands']``: (lo, hi) or a list of them."""
    if len(spec) == 2 and all(np.isscalar(v) for v in spec):
        return [(float(spec[0]), float(spec[1]))]
    return [(float(a), float(b)) for a, b in spec]


def plot_order_spectra(diagnosis, *, n_highlight=_TOP_BANDS, max_order=None):
    """The averaged relative order spectra overlaid, in dB, with the gap bands shaded.

    Parameters
    ----------
    diagnosis : GapDiagnosis
    n_highlight : int, default=5
        The bands with the largest gap (``abs_gap_db``) drawn in red and
        labelled with their gap; the other bands are shaded grey.
    max_order : float, optional
        Upper limit of the order axis; by default the top of the bands.

    Returns
    -------
    matplotlib.figure.Figure
    """
    d = _check_diagnosis(diagnosis)
    n_highlight = ensure_int("n_highlight", n_highlight, minimum=0)
    sp = d.spectra
    orders = np.asarray(sp["orders"], dtype=float)
    curves = {"real": sp["real"], "sim": sp["sim"]}
    if d.explained:
        curves["explained"] = sp["explained"]
    peak = max(float(np.nanmax(np.asarray(c, float))) for c in curves.values())
    floor = peak * 1e-12 if peak > 0 else 1e-300
    bands = {name: _band_intervals(spec) for name, spec in sp.get("bands", {}).items()}
    top = max_order or (max(hi for iv in bands.values() for _, hi in iv) if bands else float(orders[-1]))
    fig, axes = _figure(figsize=(11, 4.6))
    ax = axes[0, 0]
    for i, (name, ivs) in enumerate(bands.items()):
        for lo, hi in ivs:
            ax.axvspan(lo, hi, color="0.5", alpha=0.06 if i % 2 else 0.13, lw=0, zorder=0)
    gaps = d.bands.set_index("band")
    ranked = d.bands.sort_values("abs_gap_db", ascending=False, kind="stable")["band"].head(n_highlight).tolist()
    import matplotlib.transforms as mtransforms
    from matplotlib.patches import Patch

    trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    band_handles, band_labels = [], []
    for j, name in enumerate(ranked, start=1):
        ivs = bands.get(name, [])
        for lo, hi in ivs:
            ax.axvspan(lo, hi, color="tab:red", alpha=0.18, lw=0, zorder=0.5)
            ax.text(0.5 * (lo + hi), 0.985 - 0.06 * ((j - 1) % 3), str(j), transform=trans, ha="center", va="top",
                    fontsize="x-small", color="white", fontweight="bold", zorder=5,
                    bbox={"boxstyle": "circle,pad=0.15", "facecolor": "tab:red", "lw": 0})
        gap = gaps.loc[name, "gap_db"] if name in gaps.index else np.nan
        after = gaps.loc[name, "residual_gap_db"] if name in gaps.index and d.explained else None
        text = f"{j}  {name}: {_num(gap, '+.1f')} dB" + (f" → {_num(after, '+.1f')}" if after is not None else "")
        band_handles.append(Patch(facecolor="tab:red", alpha=0.35, lw=0))
        band_labels.append(text)
    if band_handles:
        fig.legend(band_handles, band_labels, loc="outside right upper", fontsize="x-small",
                   title="largest band gaps\n(recorded − simulated)", title_fontsize="x-small")
    keep = (orders > 0) & (orders <= top)
    for side, c in curves.items():
        db = 10 * np.log10(np.maximum(np.asarray(c, float), floor))
        label = _LABELS[side] + (f" ({d.verdict})" if side == "explained" else "")
        ax.plot(orders[keep], db[keep], color=_COLOURS[side], lw=1.0 if side == "real" else 0.9,
                ls="--" if side == "explained" else "-", label=label, zorder=2)
    ax.set_xlim(0, top)
    ax.set_xlabel("order (per input-shaft revolution)")
    ax.set_ylabel("relative power (dB)")
    ax.set_title(f"Averaged relative order spectra; grey: the {len(bands)} gap bands, red: the {len(ranked)} "
                 "largest band gaps", fontsize="small")
    ax.legend(fontsize="small", loc="lower left")
    return fig


def plot_shrinkage(diagnosis):
    """The share of the gap each candidate effect removes: horizontal bars, MMD and AUC.

    The panel of the measure the effects were calibrated on carries the
    bootstrap interval and the significance threshold (``min_shrinkage``);
    significant effects are green.

    Returns
    -------
    matplotlib.figure.Figure
    """
    d = _check_diagnosis(diagnosis)
    r = d.ranking.reset_index(drop=True)
    measure = d.settings.get("measure", "mmd")
    threshold = d.settings.get("min_shrinkage", 0.5)
    n = max(len(r), 1)
    fig, axes = _figure(1, 2, figsize=(10, 1.2 + 0.45 * n), sharey=True)
    y = np.arange(len(r))[::-1]
    sig = r["significant"].astype(bool).to_numpy() if len(r) else np.zeros(0, bool)
    for ax, m in zip(axes[0], ("mmd", "auc")):
        col = "shrinkage" if m == measure else f"shrinkage_{m}"
        vals = pd.to_numeric(r[col], errors="coerce").to_numpy(float) if col in r else np.full(len(r), np.nan)
        colours = np.where(sig, "tab:green", "0.6") if m == measure else np.full(len(r), "0.6")
        ax.barh(y, np.nan_to_num(vals), color=colours, height=0.6, zorder=2)
        if m == measure and len(r):
            lows = pd.to_numeric(r["shrinkage_low"], errors="coerce").to_numpy(float)
            highs = pd.to_numeric(r["shrinkage_high"], errors="coerce").to_numpy(float)
            ok = np.isfinite(lows) & np.isfinite(highs)
            ax.hlines(y[ok], lows[ok], highs[ok], color="k", lw=1.6, zorder=3, label="bootstrap interval")
            ax.plot(lows[ok], y[ok], "k|", ms=9, zorder=3)
            ax.plot(highs[ok], y[ok], "k|", ms=9, zorder=3)
            ax.axvline(threshold, color="tab:red", ls="--", lw=1.2, zorder=4,
                       label=f"threshold: lower end > {threshold:g}")
            ax.legend(fontsize="x-small", loc="lower right")
        ends = np.fmax(vals, highs) if m == measure and len(r) else vals
        for yi, v, end in zip(y, vals, ends):
            text = "not calibrated" if not np.isfinite(v) else f"{v:.2f}"
            ax.text(max(end, 0.0) + 0.015 if np.isfinite(end) else 0.015, yi, text, va="center",
                    fontsize="x-small", zorder=5)
        ax.axvline(0, color="0.3", lw=0.8)
        finite = vals[np.isfinite(vals)]
        ax.set_xlim(min(-0.05, finite.min() - 0.05 if finite.size else 0), max(1.05, finite.max() + 0.05
                                                                              if finite.size else 1))
        name = "MMD²" if m == "mmd" else "AUC (excess over 0.5)"
        note = " (calibrated on)" if m == measure else " (no interval)"
        ax.set_title(f"{name} shrinkage{note}", fontsize="small")
        ax.set_xlabel("share of the gap removed")
        ax.grid(axis="x", alpha=0.3)
    axes[0, 0].set_yticks(y)
    axes[0, 0].set_yticklabels(r["effect"].tolist() if len(r) else [])
    fig.suptitle(f"Candidate effects, each calibrated alone (verdict: {d.verdict})", fontsize="medium")
    return fig


def plot_conditions(diagnosis, *, by="conditions"):
    """The gap per operating condition (or per class): MMD² and AUC bars, before and after the effects.

    Parameters
    ----------
    diagnosis : GapDiagnosis
    by : {'conditions', 'classes'}, default='conditions'

    Returns
    -------
    matplotlib.figure.Figure
        Hatched bars mark low-power groups (few signals on a side).
    """
    d = _check_diagnosis(diagnosis)
    check_option("by", by, ("conditions", "classes"))
    key = "condition" if by == "conditions" else "class"
    t = _with_after(d.localisation[by], d.residual_localisation[by], key, ["mmd", "auc"])
    t = t.sort_values(key, kind="stable", key=lambda s: s.astype(str)).reset_index(drop=True)
    fig, axes = _figure(1, 2, figsize=(max(7.0, 2.5 + 0.7 * len(t)), 3.8))
    if not len(t):
        for ax in axes[0]:
            ax.text(0.5, 0.5, f"no {key} in both datasets", ha="center", va="center", transform=ax.transAxes)
            ax.set_axis_off()
        return fig
    x = np.arange(len(t))
    width = 0.4 if d.explained else 0.7
    hatch = ["//" if lp else "" for lp in t["low_power"].astype(bool)]
    for ax, m in zip(axes[0], ("mmd", "auc")):
        before = t[m].to_numpy(float)
        off = -width / 2 if d.explained else 0.0
        bars = ax.bar(x + off, np.nan_to_num(before), width, color=_COLOURS["sim"], label="simulated", zorder=2)
        for b, h in zip(bars, hatch):
            b.set_hatch(h)
        if d.explained:
            bars = ax.bar(x + width / 2, np.nan_to_num(t[f"{m}_after"].to_numpy(float)), width,
                          color=_COLOURS["explained"], label="simulated + effects", zorder=2)
            for b, h in zip(bars, hatch):
                b.set_hatch(h)
        if m == "auc":
            ax.axhline(0.5, color="0.3", ls="--", lw=1, label="chance (0.5)")
            ax.set_ylim(0, 1.05)
        ax.set_xticks(x)
        ax.set_xticklabels(t[key].astype(str).tolist(), rotation=30 if len(t) > 3 else 0, ha="right"
                           if len(t) > 3 else "center", fontsize="x-small")
        ax.set_title("MMD² against the recording" if m == "mmd" else "domain AUC", fontsize="small")
        ax.set_xlabel(key)
        ax.grid(axis="y", alpha=0.3)
    from matplotlib.patches import Patch

    handles, labels = axes[0, 1].get_legend_handles_labels()
    if any(hatch):
        handles.append(Patch(facecolor="white", edgecolor="0.3", hatch="//"))
        labels.append("low power (few signals)")
    fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), fontsize="x-small")
    fig.suptitle(f"Gap per {key}", fontsize="medium")
    return fig


# ----------------------------------------------------------------------------- the folder
def _looks_like_report(path):
    return path.is_dir() and (any((path / f).is_file() for f in _REPORT_FILES) or not any(path.iterdir()))


def check_report_target(out_dir, overwrite=False):
    """Raise FileExistsError when ``out_dir`` cannot be written (exists and not ``overwrite``, or is not a report).

    Returns the target as an absolute Path.
    """
    path = Path(out_dir).absolute()
    if path.exists():
        if not overwrite:
            raise FileExistsError(f"{out_dir} already exists; pass overwrite=True (--overwrite) to replace it.")
        if not _looks_like_report(path):
            raise FileExistsError(
                f"{out_dir} exists and is not a gap report (no {' or '.join(_REPORT_FILES)}); refusing to replace "
                "it. Choose a new folder."
            )
    return path


def write_report(diagnosis: GapDiagnosis, out_dir: str | Path, *, overwrite: bool = False,
                 title: str | None = None) -> Path:
    """Write the report of a gap diagnosis to the folder ``out_dir``, atomically.

    The files are written to a temporary sibling folder that is renamed to
    ``out_dir`` only once everything is written; a failure leaves no
    temporary folder and any existing report untouched.

    Parameters
    ----------
    diagnosis : GapDiagnosis
        The result of :func:`diagnose_gap`.
    out_dir : str or Path
        Target folder; it must not exist unless ``overwrite`` is True.
    overwrite : bool, default=False
        Replace an existing report at ``out_dir`` (only once the new one is
        complete).  A folder that is neither empty nor holds ``report.md`` or
        ``diagnosis.json`` is never replaced.
    title : str, optional
        First heading of ``report.md``.

    Returns
    -------
    Path
        The report folder (``out_dir``).

    Raises
    ------
    FileExistsError
        If ``out_dir`` exists and ``overwrite`` is False, or it is not a report.
    """
    import matplotlib

    d = _check_diagnosis(diagnosis)
    path = check_report_target(out_dir, overwrite)
    with atomic_folder(path, overwrite=overwrite, kind="gap report", is_kind=_looks_like_report) as tmp:
        (tmp / "tables").mkdir()
        (tmp / "figures").mkdir()
        for name, table in report_tables(d).items():
            table.to_csv(tmp / "tables" / f"{name}.csv", index=False)
        with open(tmp / "diagnosis.json", "w") as fh:
            json.dump(d.to_dict(), fh, indent=2, default=str)
        figures = {}
        with matplotlib.rc_context({"figure.dpi": _DPI}):
            for stem, (func, kw, caption) in _FIGURES.items():
                fig = globals()[func](d, **kw)
                fig.savefig(tmp / "figures" / f"{stem}.png", dpi=_DPI)
                figures[stem] = (f"figures/{stem}.png", caption)
        (tmp / "report.md").write_text(report_markdown(d, title=title, figures=figures), encoding="utf-8")
    return Path(out_dir)


# ----------------------------------------------------------------------------- MLflow
def log_report(diagnosis: GapDiagnosis, tracker: Tracker, *, run_name: str = "gap-diagnose",
               params: dict[str, Any] | None = None, tags: dict[str, Any] | None = None,
               metrics: dict[str, Any] | None = None, report_dir: str | Path | None = None) -> str:
    """Log a gap diagnosis to one MLflow run: metrics, tables, figures, report.md and diagnosis.json.

    Parameters
    ----------
    diagnosis : GapDiagnosis
        The result of :func:`diagnose_gap`.
    tracker : Tracker
        Where the run goes.
    run_name : str, default='gap-diagnose'
        Name of the run.
    params : dict, optional
        Extra run parameters (e.g. the dataset paths), logged with the
        diagnosis settings (which they override).
    tags : dict, optional
        Extra tags; ``gearpipe.command`` (``'gap diagnose'``) and
        ``gearpipe.gap_verdict`` are always set.
    metrics : dict, optional
        Extra metrics (e.g. timings) beside :func:`report_metrics`.
    report_dir : str or Path, optional
        A folder :func:`write_report` already wrote for this diagnosis: its
        files are logged as they are.  By default the report is written to a
        temporary folder and logged.

    Returns
    -------
    str
        The run id.  The artifacts have the layout of the report folder.
    """
    import mlflow

    from ..tracking import Tracker

    d = _check_diagnosis(diagnosis)
    validate_type("tracker", tracker, Tracker)
    if report_dir is not None and not (Path(report_dir) / "report.md").is_file():
        raise FileNotFoundError(f"{report_dir} holds no report.md; write it with write_report first.")
    all_params = {**d.settings, **(params or {})}
    all_tags = {"gearpipe.command": "gap diagnose", "gearpipe.gap_verdict": d.verdict, **(tags or {})}
    with tracker.run(run_name, params=all_params, tags=all_tags) as run:
        tracker.log_metrics({**report_metrics(d), **(metrics or {})})
        if report_dir is not None:
            mlflow.log_artifacts(str(report_dir))
        else:
            with tempfile.TemporaryDirectory() as tmp:
                folder = write_report(d, Path(tmp) / "report")
                mlflow.log_artifacts(str(folder))
    return run.info.run_id
