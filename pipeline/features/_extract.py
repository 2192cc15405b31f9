"""Decomposition + feature vector over a batch of signals: serial, processes, Dask.

Every signal is decomposed on its own with a seed derived from
``(random_state, signal index)``, and its 20 features come from the same
code in every execution mode, so serial, multi-process and Dask runs give
bit-identical results whatever the chunking.
"""
from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, TransformerMixin
from .._sklearn import Interval, fit_context as _fit_context
from sklearn.utils.validation import FLOAT_DTYPES, check_is_fitted, validate_data
from numpy.typing import ArrayLike

from .._parallel import connect as _connect
from .._parallel import fork_is_safe as _fork_is_safe
from .._parallel import inherited as _inherited
from .._parallel import progress_bar as _progress_bar
from .._parallel import run_dask, run_pool
from .._parallel import start_fork_pool as _start_fork_pool
from .._validation import GearpipeError, ParameterError, check_option, ensure_int, validate_type
from ..decompose import METHODS
from ._docs import fill_doc
from ._spectral import _MIN_SPECTRAL_SAMPLES, DEFAULT_WINDOW
from ._vector import CONDITION_COLUMNS, FEATURE_NAMES, N_FEATURES, _feature_kernel
from ..io._dataset import SignalBatch

__all__ = ["METHODS", "FeatureExtractor", "extract_features", "FeatureExtractionError"]

_SERIAL_CHUNK = 16
_MAX_PARALLEL_CHUNK = 64
_MIN_PARALLEL_CHUNK = 4


class FeatureExtractionError(GearpipeError, RuntimeError):
    """The decomposition of a signal failed or gave unusable components."""


# --------------------------------------------------------------------------- seeds
def _entropy(random_state):
    """Root entropy (a non-negative int) of a run from ``random_state``."""
    if random_state is None:
        return int(np.random.SeedSequence().entropy)
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**63))
    if isinstance(random_state, numbers.Integral) and not isinstance(random_state, bool):
        return ensure_int("random_state", random_state, minimum=0)
    raise TypeError(
        f"'random_state' must be None, a non-negative int or a numpy.random.Generator, "
        f"got {random_state!r} ({type(random_state).__name__})."
    )


def _signal_seed(entropy, index):
    """Seed of signal ``index``: child ``index`` of ``SeedSequence(entropy)``.

    ``SeedSequence(entropy, spawn_key=(index,))`` is the ``index``-th child
    that ``SeedSequence(entropy).spawn`` would give, without spawning the
    ones before it. Returned as an int below 2**32, which every
    decomposition back end accepts.
    """
    child = np.random.SeedSequence(entropy, spawn_key=(int(index),))
    return int(child.generate_state(1, dtype=np.uint32)[0])


# --------------------------------------------------------------------------- work
def _with_index(err, index):
    """Return ``err`` rephrased to name the signal it came from."""
    prefix = f"signal {index}: "
    if isinstance(err, GearpipeError):
        try:
            return type(err)(prefix + str(err))
        except Exception:  # an exception class with another signature
            pass
    return FeatureExtractionError(f"{prefix}{type(err).__name__}: {err}")


def _features_chunk(signals, start, method, n_components, entropy, options, offset=0):
    """The (m, 20) features of ``signals`` (m, n_times), which start at index ``offset + start``.

    Runs in worker processes and on Dask workers: module level, arguments
    picklable, no state.
    """
    from ..decompose import decompose

    signals = np.asarray(signals, dtype=np.float64)
    n_times = signals.shape[-1]
    out = np.empty((signals.shape[0], N_FEATURES), dtype=np.float64)
    for j, x in enumerate(signals):
        index = offset + start + j
        try:
            comps = decompose(
                x, method, n_components=n_components, random_state=_signal_seed(entropy, index), **options
            )
        except Exception as err:
            raise _with_index(err, index) from err
        comps = np.asarray(comps, dtype=np.float64)
        if comps.shape != (n_components, n_times):
            raise FeatureExtractionError(
                f"signal {index}: decompose(method={method!r}, n_components={n_components}) returned "
                f"shape {comps.shape}, expected {(n_components, n_times)}."
            )
        if not np.all(np.isfinite(comps)):
            raise FeatureExtractionError(
                f"signal {index}: the {method!r} decomposition holds NaN or inf; cannot compute features."
            )
        out[j] = _feature_kernel(comps)
    return out


def _features_of_inherited(stop, start, *args):
    """:func:`_features_chunk` of ``signals[start:stop]``, the signals a fork-pool worker inherited.

    A task then carries two indices instead of the chunk's samples (up to
    0.5 MB copied, pickled and passed through the pool's 64 kB pipes by the
    parent's feeder thread), and a memory-mapped dataset is read by the workers.
    """
    return _features_chunk(np.ascontiguousarray(_inherited()[start:stop], dtype=np.float64), start, *args)


def _chunks(n, size):
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def _guided_chunks(n, workers):
    """Chunks of ``ceil(remaining / (4 workers))`` signals within [4, 64]: short tasks last, a short tail."""
    chunks, a = [], 0
    while a < n:
        size = min(_MAX_PARALLEL_CHUNK, max(_MIN_PARALLEL_CHUNK, math.ceil((n - a) / (4 * workers))))
        chunks.append((a, min(a + size, n)))
        a += size
    return chunks


def _run_serial(get, chunks, args, bar):
    out = []
    for a, b in chunks:
        out.append(_features_chunk(get(a, b), a, *args))
        bar.update(b - a)
    return out


def _run_joblib(get, chunks, args, n_jobs, bar):
    from joblib import Parallel, delayed

    tasks = (delayed(_features_chunk)(get(a, b), a, *args) for a, b in chunks)
    out = []
    for (a, b), result in zip(chunks, Parallel(n_jobs=n_jobs, return_as="generator")(tasks)):
        out.append(result)
        bar.update(b - a)
    return out


# --------------------------------------------------------------------------- validation
def _check_params(method, n_components, n_jobs, chunk_size, decompose_options):
    validate_type("method", method, str)
    check_option("method", method, METHODS)
    n_components = ensure_int("n_components", n_components, minimum=2)
    n_jobs = 1 if n_jobs is None else ensure_int("n_jobs", n_jobs)
    if n_jobs == 0:
        raise ParameterError("'n_jobs' must not be 0: use 1 for serial runs, N > 1 for N processes, -1 for all cores.")
    if chunk_size is not None:
        chunk_size = ensure_int("chunk_size", chunk_size, minimum=1)
    options = {} if decompose_options is None else decompose_options
    validate_type("decompose_options", options, dict)
    clash = sorted({"x", "method", "n_components", "random_state"} & set(options))
    if clash:
        raise ParameterError(
            f"'decompose_options' must not set {clash}: pass them as the parameters of their own name."
        )
    return method, n_components, n_jobs, chunk_size, dict(options)


def _decompose_config(method, n_components, options):
    """Validate the decomposition settings once (fast) and return their manifest record."""
    from ..decompose import decomposition_config, min_length

    config = decomposition_config(method, n_components=n_components, **options)
    return config, max(_MIN_SPECTRAL_SAMPLES, min_length(method, n_components))


def _select_channel(signals, channels, channel):
    """Return (signals of shape (n, n_times), channel name or index or None)."""
    if signals.ndim == 2:
        if channel is not None and channel not in (0, -1, "0", *(channels or ())):
            raise ParameterError(
                f"Invalid value for the 'channel' parameter: the signals have one channel "
                f"{list(channels) if channels else '(index 0)'}, but got {channel!r}."
            )
        return signals, (channels[0] if channels else None)
    if signals.ndim != 3:
        raise ParameterError(
            f"The signals must have shape (n_signals, n_times) or (n_signals, n_channels, n_times), "
            f"got shape {signals.shape}. For one signal use x[np.newaxis, :]."
        )
    n_ch = signals.shape[1]
    names = list(channels) if channels else list(range(n_ch))
    if channel is None:
        if n_ch == 1:
            return signals[:, 0], names[0]
        raise ParameterError(
            f"The signals have {n_ch} channels {names}; pick one with channel=<name or index> "
            "(--channel on the command line)."
        )
    if isinstance(channel, str) and channel not in names and channel.strip().lstrip("-").isdigit():
        channel = int(channel)  # an index given as text, e.g. from a command line
    if isinstance(channel, str):
        if channels:
            check_option("channel", channel, names)
        else:
            raise ParameterError(
                f"Channel {channel!r} given by name, but these signals have no channel names; "
                f"use an index in 0..{n_ch - 1}."
            )
        k = names.index(channel)
    else:
        k = ensure_int("channel", channel)
        if not -n_ch <= k < n_ch:
            raise ParameterError(f"'channel' index must lie in 0..{n_ch - 1} ({names}), got {k}.")
        k %= n_ch
    return signals[:, k], names[k]


def _check_signals(signals, ids=None, *, min_samples=_MIN_SPECTRAL_SAMPLES, method=None, block=4096):
    """Raise, naming the signal and sample, if ``signals`` is too short or not finite."""
    if signals.dtype == object or not np.issubdtype(signals.dtype, np.number):
        raise TypeError(f"The signals must be numeric, got dtype {signals.dtype}.")
    n, n_times = signals.shape
    if n == 0:
        raise ParameterError("There are no signals (n_signals = 0).")
    if n_times < min_samples:
        why = f"method={method!r} and the spectrum entropies" if method else "the spectrum entropies"
        raise ParameterError(
            f"The signals are too short: {n_times} samples, at least {min_samples} needed "
            f"({why}). Use longer signals (windows) or another method."
        )
    for a in range(0, n, block):
        bad = ~np.isfinite(signals[a:a + block])
        if bad.any():
            row, col = (int(i) for i in np.argwhere(bad)[0])
            label = f" (signal_id {ids[a + row]!r})" if ids is not None else ""
            raise ParameterError(
                f"Signal {a + row}{label} holds a non-finite value ({signals[a + row, col]!r}) at sample {col}; "
                "NaN and inf cannot be decomposed. Repair or drop that signal."
            )


# --------------------------------------------------------------------------- driver
def _extract_array(signals, *, method, n_components, entropy, n_jobs, client, progress, chunk_size, options, desc,
                   offset=0):
    """Features (n, 20) of validated ``signals`` (n, n_times), any array-like with slicing.

    Signal ``i`` takes the seed of index ``offset + i``.
    """
    from joblib import effective_n_jobs

    n = signals.shape[0]
    owned = False
    pool = None
    if client is not None:
        client, owned = _connect(client)
    try:
        if client is not None:
            workers = max(sum(client.nthreads().values()), 1)
        else:
            workers = effective_n_jobs(n_jobs)
        if chunk_size is not None:
            chunks = _chunks(n, chunk_size)
        else:
            chunks = _chunks(n, _SERIAL_CHUNK) if workers == 1 else _guided_chunks(n, workers)

        def get(a, b):
            return np.ascontiguousarray(signals[a:b], dtype=np.float64)

        args = (method, n_components, entropy, options, offset)
        # Fork the workers before the progress bar exists (tqdm runs a monitor thread);
        # they inherit the signals and are sent only the indices of their chunks.
        if client is None and workers > 1 and _fork_is_safe():
            pool = _start_fork_pool(workers, inherit=signals)
        with _progress_bar(progress, total=n, unit="signal", desc=desc, dynamic_ncols=True) as bar:
            if client is not None:
                parts = run_dask(_features_chunk, get, chunks, args, client, bar)
            elif workers == 1:
                parts = _run_serial(get, chunks, args, bar)
            elif pool is not None:
                parts = run_pool(_features_of_inherited, lambda a, b: b, chunks, args, pool, workers, bar)
            else:
                parts = _run_joblib(get, chunks, args, n_jobs, bar)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if owned:
            client.close()
    return np.concatenate(parts, axis=0) if parts else np.empty((0, N_FEATURES))


@fill_doc
def extract_features(
    data: SignalBatch | ArrayLike,
    *,
    method: str = "emd",
    n_components: int = 4,
    random_state: int | np.random.Generator | None = 0,
    n_jobs: int | None = 1,
    client: Any = None,
    progress: bool = True,
    chunk_size: int | None = None,
    channel: str | int | None = None,
    decompose_options: dict[str, Any] | None = None,
    signal_offset: int = 0,
) -> pd.DataFrame:
    """Decompose every signal and compute its 20 features.

    Parameters
    ----------
    data : SignalBatch or array_like of shape (n_signals, n_times) or (n_signals, n_channels, n_times)
        The signals. A :class:`gearpipe.io.SignalBatch` also brings its
        metadata (operating condition, labels, ids) into the result.
    %(method)s
    %(n_components)s
    %(random_state)s
    %(n_jobs)s
    client : None, distributed.Client or str, default=None
        Run on a Dask cluster: a connected client, or the address of a
        scheduler (``'tcp://host:8786'``), to which a client is opened and
        closed again. The workers need gearpipe importable.
    progress : bool, default=True
        Show a tqdm progress bar (on stderr), advancing per finished chunk.
    %(chunk_size)s
    channel : str, int or None, default=None
        For multichannel signals, the channel to use, by name (a
        SignalBatch's ``channels``) or index (an int, or its digits as
        text when no channel has that name); required when there are
        several channels.
    %(decompose_options)s
    signal_offset : int, default=0
        Position of the first signal in the seed rule: signal ``i`` is
        decomposed with the seed of index ``signal_offset + i``, so that a
        long run extracted in consecutive parts (each with the offset of its
        first signal) gives the features of one run in one piece.

    Returns
    -------
    features : pandas.DataFrame of shape (n_signals, 20 + n_meta)
        The 20 raw (unscaled) features, columns :data:`FEATURE_NAMES`, in
        float64; for a SignalBatch then the condition columns
        :data:`CONDITION_COLUMNS` (``speed_hz``, ``load``) and the other
        metadata columns, in their order. ``features.attrs["features"]``
        records the configuration (method, n_components, the root entropy
        of the seeds, options, channel) so a run can be repeated.

    Raises
    ------
    ParameterError
        For an invalid option (named, with the allowed values), signals that
        hold NaN or inf (naming the signal and sample), signals shorter than
        the method needs (16 samples for the EMD family and LMD; at least 4),
        or a multichannel input without ``channel``. All of these are
        checked before any decomposition starts.
    FeatureExtractionError
        When the decomposition of a signal fails (naming the signal).

    See Also
    --------
    FeatureExtractor : the same as a scikit-learn transformer on arrays.
    feature_vector : the features of already decomposed signals.

    Notes
    -----
    No step needs the sampling rate: a SignalBatch with ``fs=None`` (e.g.
    recorded data of unknown rate, or order-domain signals) works as is.
    Signals are decomposed in float64. Results are identical for any
    ``n_jobs``, ``chunk_size`` and cluster, because each signal's seed
    depends only on ``random_state`` and its position.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> df = extract_features(rng.standard_normal((3, 256)), method="wpt", progress=False)
    >>> df.shape
    (3, 20)
    """
    from ..io import SignalBatch

    method, n_components, n_jobs, chunk_size, options = _check_params(
        method, n_components, n_jobs, chunk_size, decompose_options
    )
    config, min_samples = _decompose_config(method, n_components, options)
    validate_type("progress", progress, (bool, np.bool_), "bool")
    signal_offset = ensure_int("signal_offset", signal_offset, minimum=0)
    entropy = _entropy(random_state)
    meta = None
    if isinstance(data, SignalBatch):
        signals, ch_name = _select_channel(data.signals, data.channels, channel)
        meta = data.meta.reset_index(drop=True)
        clash = [c for c in meta.columns if c in FEATURE_NAMES]
        if clash:
            raise ParameterError(f"The metadata has column(s) {clash} with the names of features; rename them.")
        ids = meta["signal_id"].tolist() if "signal_id" in meta.columns else None
    else:
        if isinstance(data, pd.DataFrame):
            raise TypeError(
                "'data' must be a SignalBatch or an array of signals, got a DataFrame. "
                "Load a dataset with gearpipe.io.load_dataset."
            )
        signals = data if isinstance(data, np.ndarray) else np.asarray(data)
        signals, ch_name = _select_channel(signals, None, channel)
        ids = None
    _check_signals(signals, ids, min_samples=min_samples, method=method)

    values = _extract_array(
        signals,
        method=method,
        n_components=n_components,
        entropy=entropy,
        n_jobs=n_jobs,
        client=client,
        progress=bool(progress),
        chunk_size=chunk_size,
        options=options,
        desc=f"features ({method})",
        offset=signal_offset,
    )
    df = pd.DataFrame(values, columns=list(FEATURE_NAMES))
    if meta is not None:
        cond = [c for c in CONDITION_COLUMNS if c in meta.columns]
        rest = [c for c in meta.columns if c not in cond]
        df = pd.concat([df, meta.loc[:, cond + rest]], axis=1)
    df.attrs["features"] = {
        "method": method,
        "n_components": n_components,
        "random_state_entropy": entropy,
        "seed_rule": "SeedSequence(random_state_entropy, spawn_key=(signal_index,)).generate_state(1, uint32)",
        "decompose_options": options,
        "decomposition": config,
        "spectral_window": DEFAULT_WINDOW,
        "channel": ch_name,
        "n_signals": int(values.shape[0]),
        "feature_names": list(FEATURE_NAMES),
    }
    return df


@fill_doc
class FeatureExtractor(TransformerMixin, BaseEstimator):
    """Raw signals to their 20 features, as a scikit-learn transformer.

    Wraps :func:`extract_features` for arrays, so that decomposition and
    features are a step of a :class:`sklearn.pipeline.Pipeline` (followed by
    :class:`UnitRangeScaler`, say). It learns nothing: ``fit`` validates the
    parameters and records the signal length.

    Parameters
    ----------
    %(method)s
    %(n_components)s
    %(random_state)s
    %(n_jobs)s
    %(chunk_size)s
    %(decompose_options)s
    progress : bool, default=False
        Show a progress bar during ``transform``.

    Attributes
    ----------
    n_features_in_ : int
        Number of samples per signal (``n_times``) seen in ``fit``;
        ``transform`` requires the same, as energies depend on it.

    See Also
    --------
    extract_features : the function, with metadata and Dask support.

    Notes
    -----
    Seeds follow the position of a signal in the array passed to
    ``transform``; for the deterministic methods ('emd', 'lmd', 'wpt') the
    features of a signal do not depend on anything else.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.random.default_rng(0).standard_normal((5, 256))
    >>> FeatureExtractor(method="wpt").fit_transform(X).shape
    (5, 20)
    """

    _parameter_constraints = {
        "method": [str],
        "n_components": [Interval(numbers.Integral, 2, None, closed="left")],
        "random_state": [None, Interval(numbers.Integral, 0, None, closed="left"), np.random.Generator],
        "n_jobs": [None, numbers.Integral],
        "chunk_size": [None, Interval(numbers.Integral, 1, None, closed="left")],
        "decompose_options": [None, dict],
        "progress": ["boolean"],
    }

    def __init__(
        self,
        method: str = "emd",
        n_components: int = 4,
        random_state: int | np.random.Generator | None = 0,
        n_jobs: int | None = 1,
        chunk_size: int | None = None,
        decompose_options: dict[str, Any] | None = None,
        progress: bool = False,
    ) -> None:
        self.method = method
        self.n_components = n_components
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.chunk_size = chunk_size
        self.decompose_options = decompose_options
        self.progress = progress

    def _validated(self, X, reset):
        method, n_components, n_jobs, chunk_size, options = _check_params(
            self.method, self.n_components, self.n_jobs, self.chunk_size, self.decompose_options
        )
        _, min_samples = _decompose_config(method, n_components, options)
        X = validate_data(self, X, reset=reset, dtype=FLOAT_DTYPES, ensure_all_finite=False)
        _check_signals(X, min_samples=min_samples, method=method)
        return X, (method, n_components, n_jobs, chunk_size, options)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> FeatureExtractor:
        """Validate the parameters and record the signal length.

        Parameters
        ----------
        X : array_like of shape (n_signals, n_times)
            Signals.
        y : array_like or None, default=None
            Ignored.

        Returns
        -------
        self : FeatureExtractor
            The fitted transformer.
        """
        self._validated(X, reset=True)
        return self

    def transform(self, X: ArrayLike) -> np.ndarray:
        """Decompose each signal and compute its 20 features.

        Parameters
        ----------
        X : array_like of shape (n_signals, n_times)
            Signals of the length seen in ``fit``.

        Returns
        -------
        features : ndarray of shape (n_signals, 20)
            Raw features in the order of :data:`FEATURE_NAMES`, float64 (a
            DataFrame with ``set_output(transform="pandas")``).
        """
        check_is_fitted(self)
        X, (method, n_components, n_jobs, chunk_size, options) = self._validated(X, reset=False)
        return _extract_array(
            X,
            method=method,
            n_components=n_components,
            entropy=_entropy(self.random_state),
            n_jobs=n_jobs,
            client=None,
            progress=self.progress,
            chunk_size=chunk_size,
            options=options,
            desc=f"features ({method})",
        )

    def get_feature_names_out(self, input_features: ArrayLike | None = None) -> np.ndarray:
        """Names of the 20 output features.

        Parameters
        ----------
        input_features : array_like of str or None, default=None
            Ignored (the names do not depend on the input).

        Returns
        -------
        ndarray of str
            :data:`FEATURE_NAMES`.
        """
        check_is_fitted(self)
        return np.asarray(FEATURE_NAMES, dtype=object)
