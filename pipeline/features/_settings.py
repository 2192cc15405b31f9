"""Feature settings: one dict that says how a feature table was made, and the one function that re-makes it.

The dict travels with the data: it is ``table.attrs['features']`` of a
feature table, it is logged with a model, and every later extraction from
raw signals (``gearpipe predict``, the logged model's raw-window input)
goes through :func:`gearpipe.features.features_from_settings`, so that a model sees features
made exactly as in training. New settings (window kinds, feature families)
are new keys of the dict, read here.
"""
from __future__ import annotations

from typing import Any

import pandas as pd

from .._validation import ParameterError

__all__ = ["feature_settings", "SETTING_KEYS"]

#: Keys of a settings dict that change the features (the others describe a run: counts, names, seeds rule).
SETTING_KEYS = ("method", "n_components", "random_state_entropy", "decompose_options", "channel", "window", "hop")


def feature_settings(table_or_attrs: pd.DataFrame | dict[str, Any]) -> dict[str, Any]:
    """The settings dict of a feature table (its ``attrs['features']``), checked.

    Parameters
    ----------
    table_or_attrs : pandas.DataFrame or dict
        A table from :func:`extract_with_settings` /
        :func:`gearpipe.features.extract_features`, or its settings dict.

    Returns
    -------
    dict
        A copy of the whole dict (every key kept, so that settings added
        later travel too), with ``window``, ``hop`` and ``n_times`` (the
        signal length of the features) present (None when the table was
        made from whole signals or does not say).

    Raises
    ------
    ParameterError
        If the table does not record its settings.
    """
    attrs = table_or_attrs.attrs.get("features") if isinstance(table_or_attrs, pd.DataFrame) else table_or_attrs
    if not isinstance(attrs, dict) or "method" not in attrs:
        raise ParameterError(
            "The feature table does not record how its features were extracted (attrs 'features'); write it "
            "with 'gearpipe features' (Parquet keeps the settings), or pass the dataset directory instead."
        )
    out = dict(attrs)
    out.setdefault("window", None)
    out.setdefault("n_times", out["window"])
    out.setdefault("hop", out["window"])
    return out
