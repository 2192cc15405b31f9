"""The fitted severity pipeline as an MLflow model (``mlflow.pyfunc``) that loads outside this environment.

The logged model predicts from a feature table (its feature columns and
the condition columns) or from raw signals: a DataFrame with a ``signal``
column (one array per row) plus ``speed_hz``, ``load`` and, for a model
that cuts windows in revolutions, ``fs`` (or ``samples_per_rev``). Raw
signals are cut and turned into features with the settings the model was
trained with; each row gets the most frequent class of its windows.

What a colleague gets with the model: a signature covering both input
forms (every column optional, the raw ``signal`` an array of doubles, a
``proba`` parameter), an input example of each form (the feature form as
MLflow's input example, the raw form as the artifact
``raw_input_example.json``), pip requirements pinning gearpipe and its
whole stack to the running versions, and the package's code
(``code_paths``), so that ``mlflow.pyfunc.load_model(uri)`` works in any
environment with those requirements.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .._validation import DataFormatError
from ..io._dataset import SignalBatch

__all__ = ["SeverityModel", "log_severity_model", "predict_table", "model_requirements", "model_signature",
           "register_model", "model_settings", "signal_batch"]

_RAW_EXAMPLE = "raw_input_example"


def _base():
    import mlflow.pyfunc

    return mlflow.pyfunc.PythonModel


class SeverityModel(_base()):
    """pyfunc wrapper of a fitted severity pipeline and its feature-extraction settings.

    Parameters
    ----------
    estimator : fitted sklearn estimator
        Predicts the label from a feature table.
    feature_config : dict
        The training table's feature settings (``attrs['features']``), which
        :func:`gearpipe.features.features_from_settings` repeats on raw signals.
    required_columns : list of str
        Columns the estimator reads from a feature table.
    label : str, default='severity'
        The column the model predicts (its name in outputs).
    """

    def __init__(self, estimator: Any, feature_config: dict[str, Any], required_columns: list[str],
                 label: str = "severity") -> None:
        self.estimator = estimator
        self.feature_config = dict(feature_config)
        self.required_columns = list(required_columns)
        self.label = label

    def features_from_signals(self, frame: pd.DataFrame) -> pd.DataFrame:
        """The feature table of raw signals: one row of ``frame`` per signal, cut as in training.

        ``frame`` holds a ``signal`` column (equal-length arrays), ``speed_hz``
        and ``load``, and ``fs`` (Hz) or ``samples_per_rev`` when the model
        cuts windows in revolutions. The table's ``parent_signal_id`` is the
        row number of ``frame``.

        Parameters
        ----------
        frame : DataFrame
            The raw signals and their operating condition, one row per signal.

        Returns
        -------
        DataFrame
            One row per window, with the model's feature columns.
        """
        from ..features import features_from_settings

        if "signal" not in frame.columns:
            raise DataFormatError(
                f"Input has neither the feature columns {self.required_columns} nor a 'signal' column "
                f"of raw windows; it has {list(frame.columns)}."
            )
        return features_from_settings(signal_batch(frame), _settings(self.feature_config))

    def predict(self, context: Any | None, model_input: pd.DataFrame,
                params: dict[str, Any] | None = None) -> np.ndarray | pd.DataFrame:
        """The predicted label per row, or with ``params={'proba': True}`` a table of class probabilities.

        Parameters
        ----------
        context : mlflow.pyfunc.PythonModelContext or None
            Unused.
        model_input : pandas.DataFrame
            A feature table, or raw windows (see :meth:`features_from_signals`).
        params : dict or None, default=None
            ``{'proba': True}`` for probabilities.

        Returns
        -------
        ndarray of shape (n_rows,) or pandas.DataFrame of shape (n_rows, n_classes)
        """
        frame = model_input if isinstance(model_input, pd.DataFrame) else pd.DataFrame(model_input)
        frame = frame[[c for c in frame.columns if not frame[c].isna().all()]]  # optional columns left out
        proba = bool(params and params.get("proba"))
        if set(self.required_columns) <= set(frame.columns):
            return predict_table(self.estimator, frame, self.required_columns, proba=proba)
        table = self.features_from_signals(frame)
        out = predict_table(self.estimator, table, self.required_columns, proba=proba)
        # one answer per input signal: over its windows, the mean probability or the most frequent class
        rows = table["parent_signal_id"].astype(int).to_numpy() if "parent_signal_id" in table else np.arange(len(table))
        if proba:
            return out.groupby(rows).mean().reindex(range(len(frame)))
        pred = pd.Series(out)
        return pred.groupby(rows).agg(lambda v: v.mode().iloc[0]).reindex(range(len(frame))).to_numpy()


def _settings(config):
    """Feature settings of a model; a model logged before the settings were recorded whole has only the decomposition."""
    if "features" in config:
        return config
    return {"features": "paper", "method": config.get("method", "emd"),
            "n_components": config.get("n_components", 4),
            "random_state": config.get("random_state", config.get("random_state_entropy", 0)),
            "decompose_options": config.get("decompose_options"), "window": config.get("window"),
            "hop": config.get("hop")}


def signal_batch(frame: pd.DataFrame) -> SignalBatch:
    """A :class:`~gearpipe.io.SignalBatch` of the raw signals in ``frame`` (column ``signal``, one per row).

    Parameters
    ----------
    frame : DataFrame
        A ``signal`` column of equal-length arrays; optional ``fs`` (one
        value), ``speed_hz``, ``load`` and ``samples_per_rev`` columns.

    Returns
    -------
    SignalBatch
        Unlabelled signals (severity -1) with the given conditions.

    Raises
    ------
    DataFormatError
        If the signals differ in length or ``fs`` is not one finite rate.
    """
    from ..io import SignalBatch

    signals = [np.asarray(s, dtype=np.float64) for s in frame["signal"]]
    if len({s.shape for s in signals}) != 1:
        raise DataFormatError(f"The 'signal' column holds arrays of different shapes {sorted({s.shape for s in signals})};"
                              " give equal-length signals.")
    n = len(signals)
    fs = None
    if "fs" in frame.columns:
        values = np.unique(pd.to_numeric(frame["fs"], errors="coerce").to_numpy(float))
        if values.size != 1 or not np.isfinite(values[0]):
            raise DataFormatError(f"The 'fs' column must hold one finite sampling rate, got {values.tolist()}.")
        fs = float(values[0])
    speed = pd.to_numeric(frame["speed_hz"], errors="coerce").to_numpy(float) if "speed_hz" in frame else np.nan
    meta = pd.DataFrame({"signal_id": [str(i) for i in range(n)], "recording_id": [str(i) for i in range(n)],
                         "fault_type": "unknown", "severity": -1, "severity_value": np.nan, "speed_hz": speed,
                         "load": frame["load"].to_numpy() if "load" in frame else np.nan, "mesh_hz": np.nan,
                         "condition": "input"})
    if "samples_per_rev" in frame.columns:
        meta["samples_per_rev"] = pd.to_numeric(frame["samples_per_rev"], errors="coerce").to_numpy(float)
    return SignalBatch(np.stack(signals).astype(np.float32), fs=fs, meta=meta)


def predict_table(estimator: Any, table: pd.DataFrame, required_columns: list[str], *,
                  proba: bool = False) -> np.ndarray | pd.DataFrame:
    """Predict from a feature table, naming the columns it lacks.

    Parameters
    ----------
    estimator : fitted estimator
        The fitted severity pipeline.
    table : pandas.DataFrame
        A feature table.
    required_columns : list of str
        The columns the estimator was trained on, in order.
    proba : bool, default=False
        Return class probabilities (columns named by class) instead of labels.

    Returns
    -------
    ndarray of shape (n_rows,) or pandas.DataFrame of shape (n_rows, n_classes)

    Raises
    ------
    DataFormatError
        If columns are missing, or probabilities are asked of an estimator without ``predict_proba``.
    """
    missing = [c for c in required_columns if c not in table.columns]
    if missing:
        raise DataFormatError(
            f"The feature table lacks column(s) {missing} that the fitted model needs; "
            "extract features with the same settings the model was trained with."
        )
    if proba:
        if not hasattr(estimator, "predict_proba"):
            raise DataFormatError(f"This model ({type(estimator).__name__}) gives no class probabilities.")
        p = np.asarray(estimator.predict_proba(table))
        return pd.DataFrame(p, columns=[str(c) for c in estimator.classes_])
    return np.asarray(estimator.predict(table))


#: Distributions of the stack, pinned in a logged model's requirements when gearpipe's own metadata is absent.
_STACK = ("numpy", "scipy", "pandas", "pyarrow", "h5py", "PyWavelets", "EMD-signal", "scikit-learn", "torch",
          "mlflow", "matplotlib", "tqdm")


def _public(version: str) -> str:
    return version.split("+", 1)[0]  # torch's '+cpu' local label is not on the public index


def model_requirements() -> list[str]:
    """pip requirements of a logged model: gearpipe and every dependency, pinned to the running versions.

    Returns
    -------
    list of str
        ``'name==version'`` lines: ``gearpipe`` first, then the
        dependencies of its distribution metadata (or of :data:`_STACK`
        when gearpipe is not installed), local version labels dropped.
    """
    import re

    from .. import __version__

    try:
        names = [re.split(r"[<>=!~;\[ ]", r, maxsplit=1)[0] for r in metadata.requires("gearpipe") or ()
                 if "extra ==" not in r]
    except metadata.PackageNotFoundError:
        names = list(_STACK)
    reqs = [f"gearpipe=={__version__}"]
    for name in dict.fromkeys(names + ["mlflow", "cloudpickle"]):
        try:
            reqs.append(f"{name}=={_public(metadata.version(name))}")
        except metadata.PackageNotFoundError:
            continue
    return reqs


def model_signature(required_columns: list[str], output_example: ArrayLike | None = None) -> Any:
    """The signature of both input forms: feature columns and raw windows, every column optional.

    Parameters
    ----------
    required_columns : list of str
        The feature and condition columns of the feature form.
    output_example : array_like or None, default=None
        Predictions, from which the output schema is inferred.

    Returns
    -------
    mlflow.models.ModelSignature
    """
    from mlflow.models import ModelSignature
    from mlflow.types import DataType
    from mlflow.types.schema import Array, ColSpec, ParamSchema, ParamSpec, Schema

    cols = [ColSpec(DataType.double, c, required=False) for c in required_columns]
    if "speed_hz" not in required_columns:
        cols.append(ColSpec(DataType.double, "speed_hz", required=False))
    if "load" not in required_columns:
        cols.append(ColSpec(DataType.double, "load", required=False))
    cols.append(ColSpec(Array(DataType.double), "signal", required=False))
    outputs = None
    if output_example is not None:
        kind = np.asarray(output_example).dtype.kind
        dtype = {"i": DataType.long, "u": DataType.long, "f": DataType.double, "b": DataType.boolean}.get(
            kind, DataType.string)
        outputs = Schema([ColSpec(dtype)])
    return ModelSignature(inputs=Schema(cols), outputs=outputs,
                          params=ParamSchema([ParamSpec("proba", DataType.boolean, False)]))


def _raw_example(feature_config, example_table, n=2):
    window = feature_config.get("window") or feature_config.get("n_times") or 1024
    rng = np.random.default_rng(0)
    frame = pd.DataFrame({"signal": [rng.standard_normal(int(window)) for _ in range(n)]})
    for col in ("speed_hz", "load"):
        if col in example_table.columns:
            frame[col] = example_table[col].to_numpy(dtype=float)[:n]
    return frame


class _Quiet(logging.Filter):
    """Drops MLflow's cloudpickle notice: pickling the fitted pipeline is the intended format here."""

    def filter(self, record):
        return "CloudPickle" not in record.getMessage()


def log_severity_model(estimator: Any, feature_config: dict[str, Any], required_columns: list[str], *,
                       name: str = "model", label: str = "severity", example_table: pd.DataFrame | None = None,
                       register: str | None = None, alias: str = "current") -> str:
    """Log ``estimator`` to the active MLflow run as a pyfunc model; return its model URI.

    Parameters
    ----------
    estimator : fitted estimator
        The fitted severity pipeline.
    feature_config : dict
        The whole feature-settings dict (stored in the model and its metadata).
    required_columns : list of str
        The columns the estimator was trained on, in order.
    name : str, default='model'
        The model's name in the run.
    label : str, default='severity'
        The column it predicts.
    example_table : pandas.DataFrame or None, default=None
        Training rows; its first rows become the input example.
    register : str or None, default=None
        Also register the model under this name in the model registry.
    alias : str, default='current'
        Alias set on the registered version.

    Returns
    -------
    str
        ``models:/<name>@<alias>`` when registered, else the logged model's URI.
    """
    import mlflow

    settings = json.loads(json.dumps(feature_config, default=repr))
    model = SeverityModel(estimator, settings, required_columns, label=label)
    example = None
    if example_table is not None:
        example = example_table.loc[:, list(required_columns)].head(2).astype(float).reset_index(drop=True)
    pred = model.predict(None, example) if example is not None else None
    logger = logging.getLogger("mlflow.pyfunc")
    quiet = _Quiet()
    with tempfile.TemporaryDirectory() as tmp:
        artifacts = {}
        if example_table is not None:
            raw = _raw_example(settings, example_table)
            path = os.path.join(tmp, f"{_RAW_EXAMPLE}.json")
            raw.assign(signal=raw["signal"].map(np.ndarray.tolist)).to_json(path, orient="split", index=False)
            artifacts[_RAW_EXAMPLE] = path
        # the source folder is pipeline/, the import name gearpipe: log the code under that name
        code = os.path.join(tmp, "gearpipe")
        shutil.copytree(Path(__file__).resolve().parents[1], code,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"))
        logger.addFilter(quiet)
        try:
            info = mlflow.pyfunc.log_model(
                name=name, python_model=model, pip_requirements=model_requirements(),
                signature=model_signature(required_columns, pred), input_example=example,
                artifacts=artifacts or None, code_paths=[code],
                metadata={"gearpipe": {"label": label, "features": settings,
                                       "required_columns": list(required_columns)}})
        finally:
            logger.removeFilter(quiet)
    if register:
        return register_model(info.model_uri, register, alias=alias)
    return info.model_uri


def register_model(model_uri: str, name: str, *, alias: str = "current") -> str:
    """Register a logged model under ``name`` with ``alias`` on the new version; return ``models:/name@alias``.

    Parameters
    ----------
    model_uri : str
        URI of the logged model (``models:/m-...`` or ``runs:/...``).
    name : str
        Registered model name.
    alias : str, default='current'
        Alias set on the new version.

    Returns
    -------
    str
    """
    import contextlib
    import io

    import mlflow

    said = io.StringIO()
    with contextlib.redirect_stderr(said):  # MLflow prints its registry notes with print(file=stderr)
        version = mlflow.register_model(model_uri, name)
    logging.getLogger("gearpipe").info("%s", said.getvalue().strip())
    mlflow.MlflowClient().set_registered_model_alias(name, alias, version.version)
    return f"models:/{name}@{alias}"


def model_settings(pyfunc_model: Any) -> dict[str, Any]:
    """The gearpipe metadata of a loaded pyfunc model: ``label``, ``features`` and ``required_columns``.

    Parameters
    ----------
    pyfunc_model : mlflow.pyfunc.PyFuncModel
        A model loaded with :func:`mlflow.pyfunc.load_model`.

    Returns
    -------
    dict
        Empty for models logged without it.
    """
    meta = getattr(pyfunc_model, "metadata", None)
    return dict((getattr(meta, "metadata", None) or {}).get("gearpipe", {}))
