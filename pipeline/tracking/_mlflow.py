"""MLflow tracking, configured explicitly: a :class:`Tracker` carries the store and experiment.

The default store is an SQLite file ``mlflow.db`` in the working directory
(embedded, no server; ``mlflow ui --backend-store-uri sqlite:///mlflow.db``
shows the runs).  A run that raises ends FAILED (MLflow's run context does
that), never RUNNING.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import subprocess
import tempfile
import warnings
from pathlib import Path
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
import pandas as pd

from .. import __version__
from .._validation import GearpipeError
from ..io._dataset import SignalBatch

__all__ = ["Tracker", "TrackingError", "default_tracking_uri", "dataset_hash", "code_version", "flatten_params"]


class TrackingError(GearpipeError, RuntimeError):
    """The tracking store cannot be opened or written."""


def default_tracking_uri(workdir: str | Path | None = None) -> str:
    """``sqlite:///<workdir>/mlflow.db`` (the working directory by default).

    Parameters
    ----------
    workdir : str, Path or None, default=None
        Folder of the store; None is the current working directory.

    Returns
    -------
    str
        The tracking URI.
    """
    root = Path.cwd() if workdir is None else Path(workdir)
    return f"sqlite:///{(root / 'mlflow.db').resolve()}"


def dataset_hash(path_or_batch: str | Path | SignalBatch) -> str:
    """SHA-256 (first 16 hex digits) of a dataset's signals, metadata and manifest.

    Parameters
    ----------
    path_or_batch : str, Path or SignalBatch
        A dataset directory, or a batch in memory (hash of its arrays and table).
    """
    h = hashlib.sha256()
    if isinstance(path_or_batch, (str, Path)):
        root = Path(path_or_batch)
        for name in ("manifest.json", "meta.csv", "signals.npy", "speed.npy"):
            f = root / name
            if f.is_file():
                with open(f, "rb") as fh:
                    for block in iter(lambda: fh.read(1 << 20), b""):
                        h.update(block)
    else:
        h.update(np.ascontiguousarray(path_or_batch.signals).tobytes())
        h.update(path_or_batch.meta.to_csv(index=False).encode())
    return h.hexdigest()[:16]


def code_version() -> str:
    """The package version and, when run from a git checkout, the commit (``+dirty`` if modified)."""
    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return f"{__version__}+{commit}{'.dirty' if dirty else ''}"
    except (OSError, subprocess.SubprocessError):
        return __version__


def flatten_params(params: dict[str, Any], prefix: str = "") -> dict[str, str]:
    """Flatten nested dicts into ``{'a.b': value}`` with values MLflow can store (str, <= 6000 chars).

    Parameters
    ----------
    params : dict
        Parameters, possibly nested.
    prefix : str, default=''
        Prefix of every key (used in the recursion).

    Returns
    -------
    dict of str to str
    """
    out = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten_params(value, prefix=f"{name}."))
        else:
            if hasattr(value, "get_params") and not isinstance(value, type):
                value = type(value).__name__
            text = value if isinstance(value, str) else json.dumps(value, default=str)
            out[name] = text[:6000]
    return out


_CONNECT_TIMEOUT = 5.0  # s: an unreachable tracking server fails within seconds, not after minutes of retries


def _check_server(uri):
    """Raise TrackingError unless the server of an http(s) URI accepts a connection within seconds."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(uri)
    port = parts.port or (443 if parts.scheme == "https" else 80)
    try:
        with socket.create_connection((parts.hostname, port), timeout=_CONNECT_TIMEOUT):
            pass
    except OSError as err:
        reason = (f"no answer within {_CONNECT_TIMEOUT:g} s" if isinstance(err, socket.timeout)
                  else (err.strerror or str(err)))
        raise TrackingError(f"Cannot reach the tracking server {uri!r} ({reason}); "
                            "start it, or pass another --tracking-uri.") from None


@contextlib.contextmanager
def _bounded_http():
    """For the first request only: a short timeout and no retries, unless the user set MLflow's own."""
    bounds = {"MLFLOW_HTTP_REQUEST_TIMEOUT": str(int(_CONNECT_TIMEOUT)), "MLFLOW_HTTP_REQUEST_MAX_RETRIES": "0"}
    added = [k for k in bounds if k not in os.environ]
    os.environ.update({k: bounds[k] for k in added})
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _check_folder_store(uri):
    """Raise TrackingError unless the folder of a file store exists or can be made, and is writable."""
    from urllib.parse import unquote, urlsplit

    path = Path(unquote(urlsplit(uri).path)) if uri.startswith("file:") else Path(uri)
    probe = path
    while not probe.exists():
        probe = probe.parent
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".gearpipe-probe.", dir=probe))
    except OSError as err:
        raise TrackingError(f"Cannot open the tracking store {uri!r}: cannot write in {probe} "
                            f"({err.strerror or err}).") from None


class Tracker:
    """Where runs go: an MLflow tracking URI and an experiment name.

    Parameters
    ----------
    tracking_uri : str or None
        MLflow tracking URI; None uses :func:`default_tracking_uri`.
    experiment : str, default='gearpipe'
        Experiment name (created if missing).
    """

    def __init__(self, tracking_uri: str | None = None, experiment: str = "gearpipe") -> None:
        self.tracking_uri = tracking_uri
        self.experiment = experiment

    @property
    def uri(self) -> str:
        """The tracking URI in use (``tracking_uri``, or the default store)."""
        return default_tracking_uri() if self.tracking_uri is None else self.tracking_uri

    def client(self) -> Any:
        """An :class:`mlflow.MlflowClient` on the store; raises TrackingError if it cannot be opened."""
        import mlflow

        uri = self.uri
        if uri.startswith("sqlite:///"):
            folder = Path(uri[len("sqlite:///"):]).parent
            if not folder.is_dir():
                raise TrackingError(f"Cannot open the tracking store {uri}: folder {folder} does not exist.")
        elif uri.startswith(("http://", "https://")):
            _check_server(uri)
        elif uri.startswith("file:") or "://" not in uri:
            _check_folder_store(uri)
        try:
            with self._store_lock(), _bounded_http():  # MLflow creates the tables on first use; two at once clash
                client = mlflow.MlflowClient(tracking_uri=uri)
                client.search_experiments(max_results=1)
        except Exception as err:  # MLflow raises many kinds; report them as one
            raise TrackingError(f"Cannot open the tracking store {uri!r}: {' '.join(str(err).split())}") from err
        return client

    def _store_lock(self):
        """A lock on the folder of an SQLite store, held while tables or the experiment are created."""
        if self.uri.startswith("sqlite:///"):
            from ..io._atomic import folder_lock

            return folder_lock(Path(self.uri[len("sqlite:///"):]).parent)
        return contextlib.nullcontext()

    def _ensure_experiment(self):
        """Create the experiment with its artifacts beside an SQLite store (not in the cwd's ./mlruns)."""
        import mlflow

        client = mlflow.MlflowClient(tracking_uri=self.uri)
        if client.get_experiment_by_name(self.experiment) is not None:
            return
        location = None
        if self.uri.startswith("sqlite:///"):
            location = (Path(self.uri[len("sqlite:///"):]).parent / "mlruns").resolve().as_uri()
        with self._store_lock():
            if client.get_experiment_by_name(self.experiment) is None:  # another run may have made it meanwhile
                client.create_experiment(self.experiment, artifact_location=location)

    @contextlib.contextmanager
    def run(self, run_name: str, *, params: dict[str, Any] | None = None, tags: dict[str, Any] | None = None,
            nested: bool = False) -> Iterator[Any]:
        """Start a run (nested under the active one if ``nested``); yield the :class:`mlflow.ActiveRun`.

        Within the block the module-level MLflow functions act on this run.
        The previous tracking URI is restored afterwards.

        Parameters
        ----------
        run_name : str
            Name of the run.
        params : dict or None, default=None
            Parameters to log, possibly nested (:func:`flatten_params`).
        tags : dict or None, default=None
            Tags to set besides ``gearpipe.code_version``.
        nested : bool, default=False
            Start the run as a child of the active run.

        Yields
        ------
        mlflow.ActiveRun
            The active run.

        Raises
        ------
        TrackingError
            If the store cannot be opened.
        """
        import mlflow

        self.client()  # fail early, with a clear message
        previous = mlflow.get_tracking_uri() if not nested else None
        if not nested:
            mlflow.set_tracking_uri(self.uri)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", category=FutureWarning)
                self._ensure_experiment()
                exp = mlflow.set_experiment(self.experiment)
            all_tags = {"gearpipe.code_version": code_version()}
            all_tags.update(tags or {})
            with mlflow.start_run(run_name=run_name, nested=nested, tags=all_tags,
                                  experiment_id=exp.experiment_id) as active:
                if params:
                    mlflow.log_params(flatten_params(params))
                yield active
        finally:
            if previous is not None:
                mlflow.set_tracking_uri(previous)

    def load_model(self, model_uri: str) -> Any:
        """Load a logged model (``models:/...`` or ``runs:/...``) from this store as a pyfunc model.

        Parameters
        ----------
        model_uri : str
            URI of the model.

        Returns
        -------
        mlflow.pyfunc.PyFuncModel
            The loaded model.

        Raises
        ------
        TrackingError
            If the store cannot be opened or the model cannot be loaded.
        """
        import mlflow

        self.client()
        previous = mlflow.get_tracking_uri()
        mlflow.set_tracking_uri(self.uri)
        try:
            return mlflow.pyfunc.load_model(model_uri)
        except Exception as err:
            raise TrackingError(f"Cannot load model {model_uri!r} from {self.uri}: {err}") from err
        finally:
            mlflow.set_tracking_uri(previous)

    # --- helpers for the active run ------------------------------------------------
    @staticmethod
    def log_metrics(metrics: dict[str, float], step: int | None = None) -> None:
        """Log metrics to the active run, leaving out None and non-finite values.

        Parameters
        ----------
        metrics : dict of str to float
            Metric values by name.
        step : int or None, default=None
            Step of the values (an epoch, a k of a transfer curve).
        """
        import mlflow

        clean = {k: float(v) for k, v in metrics.items() if v is not None and np.isfinite(v)}
        mlflow.log_metrics(clean, step=step)

    @staticmethod
    def log_figure(fig: Any, name: str) -> None:
        """Log a matplotlib figure to the active run.

        Parameters
        ----------
        fig : matplotlib.figure.Figure
            The figure.
        name : str
            Artifact file name (its suffix gives the format, e.g. ``.png``).
        """
        import mlflow

        mlflow.log_figure(fig, name)

    @staticmethod
    def log_table(df: pd.DataFrame, name: str) -> None:
        """Log a DataFrame as CSV under ``name``.

        Parameters
        ----------
        df : DataFrame
            The table.
        name : str
            Artifact file name in the run.
        """
        import mlflow

        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, name)
            df.to_csv(path, index=False)
            mlflow.log_artifact(path)

    @staticmethod
    def log_array(array: ArrayLike, name: str) -> None:
        """Log an array as ``name`` (.npy).

        Parameters
        ----------
        array : array_like
            The array.
        name : str
            Artifact file name in the run.
        """
        import mlflow

        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, name)
            np.save(path, np.asarray(array))
            mlflow.log_artifact(path)

    @staticmethod
    def log_pickle(obj: Any, name: str) -> None:
        """Log a pickled object (e.g. a fitted scaler) as ``name``.

        Parameters
        ----------
        obj : object
            Any picklable object.
        name : str
            Artifact file name in the run.
        """
        import pickle

        import mlflow

        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, name)
            with open(path, "wb") as fh:
                pickle.dump(obj, fh)
            mlflow.log_artifact(path)
