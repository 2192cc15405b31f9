"""A raw-signal 1-D CNN baseline in the spirit of WDCNN (Zhang et al., 2017).

WDCNN ("deep convolutional neural network with wide first-layer kernels")
reads the raw vibration window: a wide first convolution (kernel 64, stride
16) that acts as a learned filter bank (to which the authors credit its
robustness to noise), then small 3-tap convolutions, each followed by batch normalisation, ReLU and
max pooling by 2, and a small dense head. It needs no hand-made features,
which makes it the natural deep baseline next to the feature pipelines of
gearpipe.

torch is imported only when a network is built or run, so importing
:mod:`gearpipe.models` stays cheap.
"""
from __future__ import annotations

import contextlib
import copy
import numbers

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from .._sklearn import Interval, StrOptions, fit_context as _fit_context
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, column_or_1d
from numpy.typing import ArrayLike

from .._validation import ParameterError, as_signal, ensure_int
from ._chance import warn_if_near_chance
from ._early_stopping import early_stopping_split

__all__ = ["WDCNNClassifier", "wdcnn_min_length"]

#: Windows are standardised with ``std`` floored at this value (constant windows become 0).
_STD_FLOOR = 1e-12
#: Windows per forward pass in ``predict_proba``.
_PREDICT_BATCH = 1024


def wdcnn_min_length(*, first_kernel: int = 64, first_stride: int = 16, n_pools: int = 5) -> int:
    """Shortest input accepted by a WDCNN of the given shape, in samples.

    The wide first convolution (padding ``(first_kernel - first_stride) // 2``)
    gives ``floor((n_times + 2 * pad - first_kernel) / first_stride) + 1``
    samples; each of the ``n_pools`` max-pooling layers halves that (the small
    convolutions keep the length), and at least one sample must remain.

    Parameters
    ----------
    first_kernel : int, default=64
        Kernel size of the first convolution, in samples.
    first_stride : int, default=16
        Stride of the first convolution, in samples.
    n_pools : int, default=5
        Number of max-pooling layers (one per convolution block).

    Returns
    -------
    int
        The minimum ``n_times``.

    Raises
    ------
    ParameterError
        If an argument is below 1, or ``first_stride > first_kernel``.
    TypeError
        If an argument is not an integer.

    Examples
    --------
    >>> wdcnn_min_length()
    512
    >>> wdcnn_min_length(n_pools=3)
    128
    """
    first_kernel = ensure_int("first_kernel", first_kernel, minimum=1)
    first_stride = ensure_int("first_stride", first_stride, minimum=1)
    n_pools = ensure_int("n_pools", n_pools, minimum=1)
    if first_stride > first_kernel:
        raise ParameterError(
            f"'first_stride' ({first_stride}) must not exceed 'first_kernel' ({first_kernel}); "
            "otherwise the first convolution skips samples."
        )
    pad = (first_kernel - first_stride) // 2
    return (2**n_pools - 1) * first_stride + first_kernel - 2 * pad


@contextlib.contextmanager
def _torch_threads(n_threads):
    """Run torch with ``n_threads`` intra-op threads, then restore the previous setting."""
    import torch

    if n_threads is None:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(int(n_threads))
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def _standardise(X, normalize):
    """(n, c, t) float64 -> float32, each window and channel to zero mean and unit std if asked."""
    if normalize == "window":
        mean = X.mean(axis=-1, keepdims=True)
        std = X.std(axis=-1, keepdims=True)
        X = (X - mean) / np.maximum(std, _STD_FLOOR)
    return np.ascontiguousarray(X, dtype=np.float32)


def _build_network(n_channels_in, n_times, n_classes, *, channels, first_kernel, first_stride, kernel_size,
                   hidden, dropout):
    """The WDCNN as a torch ``nn.Sequential`` (uses torch's global RNG for the initial weights)."""
    from torch import nn

    pad = (first_kernel - first_stride) // 2
    layers = [
        nn.Conv1d(n_channels_in, channels[0], first_kernel, stride=first_stride, padding=pad),
        nn.BatchNorm1d(channels[0]),
        nn.ReLU(),
        nn.MaxPool1d(2),
    ]
    length = ((n_times + 2 * pad - first_kernel) // first_stride + 1) // 2
    for c_in, c_out in zip(channels[:-1], channels[1:]):
        layers += [
            nn.Conv1d(c_in, c_out, kernel_size, padding=kernel_size // 2),
            nn.BatchNorm1d(c_out),
            nn.ReLU(),
            nn.MaxPool1d(2),
        ]
        length = (length + 2 * (kernel_size // 2) - kernel_size + 1) // 2
    layers += [
        nn.Flatten(),
        nn.Linear(channels[-1] * length, hidden),
        nn.ReLU(),
        nn.Dropout(dropout),
        nn.Linear(hidden, n_classes),
    ]
    return nn.Sequential(*layers)


class WDCNNClassifier(ClassifierMixin, BaseEstimator):
    """Raw-signal 1-D CNN with a wide first-layer kernel (WDCNN), as a scikit-learn classifier.

    The network: a convolution with ``channels[0]`` filters of
    ``first_kernel`` samples and stride ``first_stride``, then one block per
    further entry of ``channels`` with ``kernel_size``-sample filters; every
    convolution is followed by batch normalisation, ReLU and max pooling by
    2. A dense layer of ``hidden`` units (ReLU, dropout) and a linear output
    layer give the class scores. Trained with Adam on the cross-entropy.
    The defaults follow WDCNN [1]_: kernel 64 with stride 16, then four 3-tap
    layers, with 16, 32, 64, 64 and 64 filters, and 100 hidden units.

    Parameters
    ----------
    normalize : {'window', 'none'}, default='window'
        ``'window'`` standardises each window (and channel) to zero mean and
        unit standard deviation before the network, so the model cannot
        classify on the signal level alone (on GFD channel ``a1`` the level
        is confounded with the class, see ``data/cards/gfd.md``);
        ``'none'`` feeds the raw values.
    channels : tuple of int, default=(16, 32, 64, 64, 64)
        Filters of the first (wide) convolution, then of each small
        convolution block. Its length is the number of pooling layers and
        sets the minimum input length (:func:`wdcnn_min_length`).
    first_kernel : int, default=64
        Kernel size of the first convolution, in samples.
    first_stride : int, default=16
        Stride of the first convolution, in samples.
    kernel_size : int, default=3
        Kernel size of the other convolutions, in samples (odd, so that they
        keep the length).
    hidden : int, default=100
        Units of the dense layer.
    dropout : float, default=0.2
        Dropout probability before the output layer, in [0, 1).
    learning_rate : float, default=3e-3
        Step size of Adam (3e-3 learnt the synthetic tests in fewer epochs
        and more reliably than 1e-3).
    weight_decay : float, default=0.0
        L2 penalty of Adam.
    batch_size : int, default=64
        Windows per optimisation step.
    max_epochs : int, default=30
        Maximum passes over the training data.
    early_stopping : bool, default=True
        Hold out ``validation_fraction`` of the training data, stop when its
        loss has not improved for ``patience`` epochs and keep the weights of
        the best epoch. The hold-out is stratified by class; with
        ``groups`` it consists of whole groups (recordings) of every class
        that has two or more, and of the last block of windows of a class
        with a single recording (with a warning naming those classes);
        without ``groups`` of random windows, which is right only when the
        windows are independent: windows cut from one recording are
        near-copies, so pass ``groups``. The split is shared with
        :class:`~gearpipe.models.MLPClassifierTorch`
        (:func:`~gearpipe.models._early_stopping.early_stopping_split`).
        ``False`` trains on all the data for ``max_epochs``.
    validation_fraction : float, default=0.2
        Fraction of the groups (or windows) of each class held out, in (0, 1).
    patience : int, default=10
        Epochs without improvement of the validation loss before stopping.
        On small training sets (a few batches per epoch) the validation
        loss in evaluation mode can rise for several epochs while batch
        normalisation's running statistics catch up with the weights: with
        5, one of 8 GFD fits on a single load stopped at epoch 1 with
        chance accuracy (``benchmarks/one_recording_per_class.py``).
    random_state : None, int or numpy.random.Generator, default=None
        Seeds the initial weights, the shuffling, dropout and the
        validation split, through ``np.random.default_rng(random_state)``;
        an int gives the same model on every run. torch's global random
        state is saved and restored around ``fit``.
    n_threads : int or None, default=1
        torch intra-op threads used by ``fit`` and ``predict_proba``; torch's
        setting is restored afterwards. The network is small, so one thread
        is about as fast as several on an idle machine and much faster on a
        busy one, and it keeps results independent of the core count.
        ``None`` uses torch's current setting. The setting is process-wide
        while it lasts: do not run other torch work in parallel threads.
    verbose : int, default=0
        Print the losses of every epoch when > 0.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
        The class labels.
    n_channels_in_ : int
        Channels per window seen in ``fit`` (1 for 2-D input).
    n_times_in_ : int
        Samples per window seen in ``fit``; ``predict`` requires the same.
    min_length_ : int
        The minimum input length of this architecture.
    module_ : torch.nn.Sequential
        The trained network (in evaluation mode, on the CPU).
    loss_curve_ : list of float
        Mean training loss of each epoch.
    validation_loss_curve_ : list of float
        Validation loss of each epoch (empty without validation).
    validation_score_curve_ : list of float
        Validation accuracy of each epoch (empty without validation).
    n_epochs_ : int
        Epochs run.
    best_epoch_ : int
        Epoch (from 1) whose weights were kept.
    validation_groups_ : ndarray or None
        The groups with windows held out for early stopping, when ``groups``
        was given.
    validation_indices_ : ndarray of int or None
        Rows of ``fit``'s ``X`` held out for early stopping (None without).

    See Also
    --------
    wdcnn_min_length : the minimum input length of an architecture.
    gearpipe.models._raw_stats.RawStatsTransformer : the plain baseline's features.

    Notes
    -----
    ``check_estimator`` of scikit-learn is not run on this model: its checks
    feed 2-column arrays, far below the minimum input length of a CNN. The
    contracts that matter are tested instead (clone, parameters, pickling,
    determinism, error messages).

    Training is deterministic for an int ``random_state`` on one machine
    with a fixed number of torch threads (``n_threads``).

    Differences from [1]_: every small convolution is zero-padded (the
    paper's last one is not), dropout is added before the output layer, the
    learning rate is 3e-3, and any input length from :attr:`min_length_` on
    is accepted (the paper used 2048 samples; gearpipe's windows are
    usually 1024).

    References
    ----------
    .. [1] W. Zhang, G. Peng, C. Li, Y. Chen and Z. Zhang, "A new deep
       learning model for fault diagnosis with good anti-noise and domain
       adaptation ability on raw vibration signals", Sensors 17(2):425, 2017.
       doi:10.3390/s17020425

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.standard_normal((40, 512))
    >>> X[20:, ::64] += 8.0                    # class 1: impulses every 64 samples
    >>> y = np.repeat([0, 1], 20)
    >>> clf = WDCNNClassifier(max_epochs=5, early_stopping=False, random_state=0).fit(X, y)
    >>> clf.predict_proba(X).shape
    (40, 2)
    """

    _parameter_constraints = {
        "normalize": [StrOptions({"window", "none"})],
        "channels": [tuple, list],
        "first_kernel": [Interval(numbers.Integral, 1, None, closed="left")],
        "first_stride": [Interval(numbers.Integral, 1, None, closed="left")],
        "kernel_size": [Interval(numbers.Integral, 1, None, closed="left")],
        "hidden": [Interval(numbers.Integral, 1, None, closed="left")],
        "dropout": [Interval(numbers.Real, 0, 1, closed="left")],
        "learning_rate": [Interval(numbers.Real, 0, None, closed="neither")],
        "weight_decay": [Interval(numbers.Real, 0, None, closed="left")],
        "batch_size": [Interval(numbers.Integral, 1, None, closed="left")],
        "max_epochs": [Interval(numbers.Integral, 1, None, closed="left")],
        "early_stopping": ["boolean"],
        "validation_fraction": [Interval(numbers.Real, 0, 1, closed="neither")],
        "patience": [Interval(numbers.Integral, 1, None, closed="left")],
        "random_state": [None, numbers.Integral, np.random.Generator],
        "n_threads": [None, Interval(numbers.Integral, 1, None, closed="left")],
        "verbose": ["verbose"],
    }

    def __init__(
        self,
        *,
        normalize: str = "window",
        channels: tuple[int, ...] = (16, 32, 64, 64, 64),
        first_kernel: int = 64,
        first_stride: int = 16,
        kernel_size: int = 3,
        hidden: int = 100,
        dropout: float = 0.2,
        learning_rate: float = 3e-3,
        weight_decay: float = 0.0,
        batch_size: int = 64,
        max_epochs: int = 30,
        early_stopping: bool = True,
        validation_fraction: float = 0.2,
        patience: int = 10,
        random_state: int | np.random.Generator | None = None,
        n_threads: int | None = 1,
        verbose: int = 0,
    ) -> None:
        self.normalize = normalize
        self.channels = channels
        self.first_kernel = first_kernel
        self.first_stride = first_stride
        self.kernel_size = kernel_size
        self.hidden = hidden
        self.dropout = dropout
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.early_stopping = early_stopping
        self.validation_fraction = validation_fraction
        self.patience = patience
        self.random_state = random_state
        self.n_threads = n_threads
        self.verbose = verbose

    # ------------------------------------------------------------ validation

    def _channels(self):
        channels = list(self.channels)
        if not channels or not all(isinstance(c, numbers.Integral) and not isinstance(c, bool) and c >= 1
                                   for c in channels):
            raise ParameterError(
                f"'channels' must be a non-empty tuple of positive integers (filters per convolution), "
                f"got {self.channels!r}."
            )
        return tuple(int(c) for c in channels)

    def _architecture(self):
        """Validated architecture parameters and the minimum input length."""
        channels = self._channels()
        if self.kernel_size % 2 == 0:
            raise ParameterError(
                f"'kernel_size' must be odd so that the small convolutions keep the length, got {self.kernel_size}."
            )
        min_length = wdcnn_min_length(first_kernel=self.first_kernel, first_stride=self.first_stride,
                                      n_pools=len(channels))
        return channels, min_length

    def _check_X(self, X, min_length, *, fitting):
        """(n, c, t) float64 from (n, t) or (n, c, t) input, checked."""
        if hasattr(X, "to_numpy"):
            X = X.to_numpy()
        if hasattr(X, "toarray") or hasattr(X, "tocsr"):
            raise TypeError("WDCNNClassifier does not accept sparse input; pass a dense array of windows.")
        arr = np.asarray(X)
        if arr.ndim not in (2, 3):
            raise ParameterError(
                f"'X' must be of shape (n_windows, n_times) or (n_windows, n_channels, n_times), got an "
                f"array of shape {arr.shape}. Reshape a single window with x.reshape(1, -1)."
            )
        if arr.shape[0] == 0:
            raise ParameterError(f"'X' holds no windows (shape {arr.shape}); at least one is needed.")
        n_times = arr.shape[-1]
        if n_times < min_length:
            raise ParameterError(
                f"'X' has {n_times} samples per window, but WDCNNClassifier needs at least {min_length} "
                f"(minimum input length for first_kernel={self.first_kernel}, first_stride="
                f"{self.first_stride} and {len(self._channels())} pooling layers, channels={self.channels!r}). "
                "Use longer windows, or fewer entries in 'channels' or a smaller 'first_stride'."
            )
        arr = as_signal(arr, "X", min_samples=min_length, dtype=np.float64)
        if arr.ndim == 2:
            arr = arr[:, np.newaxis, :]
        if not fitting:
            if arr.shape[-1] != self.n_times_in_:
                raise ParameterError(
                    f"'X' has {arr.shape[-1]} samples per window, but WDCNNClassifier was fitted on windows "
                    f"of {self.n_times_in_} samples; its dense layer requires the same length. Cut windows "
                    f"of {self.n_times_in_} samples (gearpipe.io.window_batch)."
                )
            if arr.shape[1] != self.n_channels_in_:
                raise ParameterError(
                    f"'X' has {arr.shape[1]} channel(s), but WDCNNClassifier was fitted on "
                    f"{self.n_channels_in_}."
                )
        return arr

    # ------------------------------------------------------------ training

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: ArrayLike, y: ArrayLike, groups: ArrayLike | None = None) -> WDCNNClassifier:
        """Train the network on raw windows.

        Parameters
        ----------
        X : array_like of shape (n_windows, n_times) or (n_windows, n_channels, n_times)
            Raw windows, finite, at least :attr:`min_length_` samples long.
        y : array_like of shape (n_windows,)
            Class labels (at least two classes).
        groups : array_like of shape (n_windows,) or None, default=None
            Group (recording id) of each window. With ``early_stopping``, the
            validation set is made of whole groups, so that windows of one
            recording never sit on both sides, except for a class with a
            single group (the last block of its windows, rows in time
            order). Ignored otherwise.

        Returns
        -------
        self : WDCNNClassifier
            The fitted classifier.

        Raises
        ------
        ParameterError
            If ``X`` is too short for the architecture (naming the minimum
            length), not 2-D or 3-D, empty or non-finite; if ``y`` or
            ``groups`` do not match ``X``; if ``y`` has one class; or if the
            architecture parameters are inconsistent.

        Warns
        -----
        EarlyStoppingWarning
            When a class has a single training group.
        NearChanceWarning
            When the training accuracy stays near chance.
        """
        import torch

        channels, min_length = self._architecture()
        X = self._check_X(X, min_length, fitting=True)
        y = column_or_1d(np.asarray(y), warn=False)
        if y.shape[0] != X.shape[0]:
            raise ParameterError(f"'y' has {y.shape[0]} labels but 'X' has {X.shape[0]} windows.")
        check_classification_targets(y)
        classes, y_idx = np.unique(y, return_inverse=True)
        if classes.size < 2:
            raise ParameterError(f"'y' must hold at least 2 classes, got only {classes.tolist()}.")
        if groups is not None:
            groups = np.asarray(groups)
            if groups.shape != (X.shape[0],):
                raise ParameterError(
                    f"'groups' must have one entry per window ({X.shape[0]},), got shape {groups.shape}."
                )
            if groups.dtype == object or groups.dtype.kind in "US":
                groups = groups.astype(str)

        rng = np.random.default_rng(self.random_state)
        owner = f"{type(self).__name__}.fit"
        train_idx, val_idx, single = np.arange(X.shape[0]), None, []
        if self.early_stopping:
            train_idx, val_idx, single = early_stopping_split(
                y_idx, groups, float(self.validation_fraction), rng, classes=classes, owner=owner)
        torch_seed, shuffle_seed = (int(s) for s in rng.integers(0, 2**63 - 1, size=2))

        Xs = torch.from_numpy(_standardise(X, self.normalize))
        yt = torch.from_numpy(y_idx.astype(np.int64))
        gen = torch.Generator().manual_seed(shuffle_seed)

        with _torch_threads(self.n_threads), torch.random.fork_rng(devices=[]):  # both restored on exit
            torch.manual_seed(torch_seed)
            module = _build_network(
                X.shape[1], X.shape[-1], classes.size, channels=channels, first_kernel=self.first_kernel,
                first_stride=self.first_stride, kernel_size=self.kernel_size, hidden=self.hidden,
                dropout=float(self.dropout))
            history = self._train(module, Xs, yt, train_idx, val_idx, gen)
            module.eval()
            fitted = self._predict_idx(module, Xs[torch.from_numpy(train_idx)])
        warn_if_near_chance(y_idx[train_idx], fitted, owner=owner, X=Xs.numpy()[train_idx],
                            single_recording_classes=single, best_epoch=history[4], n_epochs=history[3],
                            max_epochs=self.max_epochs)
        self.module_ = module
        self.classes_ = classes
        self.n_channels_in_ = X.shape[1]
        self.n_times_in_ = X.shape[-1]
        self.min_length_ = min_length
        self.loss_curve_, self.validation_loss_curve_, self.validation_score_curve_ = history[:3]
        self.n_epochs_, self.best_epoch_ = history[3:]
        self.validation_groups_ = (None if groups is None or val_idx is None
                                   else np.unique(groups[val_idx]))
        self.validation_indices_ = val_idx
        return self

    def _train(self, module, X, y, train_idx, val_idx, gen):
        import torch
        from torch import nn

        opt = torch.optim.Adam(module.parameters(), lr=float(self.learning_rate),
                               weight_decay=float(self.weight_decay))
        loss_fn = nn.CrossEntropyLoss()
        Xtr, ytr = X[torch.from_numpy(train_idx)], y[torch.from_numpy(train_idx)]
        n = Xtr.shape[0]
        bs = int(self.batch_size)
        losses, val_losses, val_scores = [], [], []
        best_loss, best_state, best_epoch, stale = np.inf, None, 0, 0
        epoch = 0
        for epoch in range(1, self.max_epochs + 1):
            module.train()
            perm = torch.randperm(n, generator=gen)
            starts = list(range(0, n, bs))
            if len(starts) > 1 and n - starts[-1] < 2:  # batch norm cannot train on one window
                starts.pop()
            total = 0.0
            for s in starts:
                idx = perm[s: s + bs] if s != starts[-1] else perm[s:]
                opt.zero_grad()
                loss = loss_fn(module(Xtr[idx]), ytr[idx])
                loss.backward()
                opt.step()
                total += float(loss.detach()) * idx.numel()
            losses.append(total / n)
            msg = f"epoch {epoch:3d}  train loss {losses[-1]:.4f}"
            if val_idx is not None:
                vl, vs = self._evaluate(module, X[torch.from_numpy(val_idx)], y[torch.from_numpy(val_idx)], loss_fn)
                val_losses.append(vl)
                val_scores.append(vs)
                msg += f"  validation loss {vl:.4f}  accuracy {vs:.3f}"
                if vl < best_loss:
                    best_loss, best_epoch, stale = vl, epoch, 0
                    best_state = copy.deepcopy(module.state_dict())
                else:
                    stale += 1
            if self.verbose > 0:
                print(msg)
            if val_idx is not None and stale >= self.patience:
                break
        if best_state is not None:
            module.load_state_dict(best_state)
        else:
            best_epoch = epoch
        return losses, val_losses, val_scores, epoch, best_epoch

    @staticmethod
    def _logits(module, X):
        import torch

        module.eval()
        with torch.no_grad():
            return torch.cat([module(X[i: i + _PREDICT_BATCH]) for i in range(0, X.shape[0], _PREDICT_BATCH)])

    @classmethod
    def _evaluate(cls, module, X, y, loss_fn):
        logits = cls._logits(module, X)
        return float(loss_fn(logits, y)), float((logits.argmax(1) == y).float().mean())

    @classmethod
    def _predict_idx(cls, module, X):
        return cls._logits(module, X).argmax(1).numpy()

    # ------------------------------------------------------------ prediction

    def predict_proba(self, X: ArrayLike) -> np.ndarray:
        """Class probabilities of each window.

        Parameters
        ----------
        X : array_like of shape (n_windows, n_times) or (n_windows, n_channels, n_times)
            Windows of the length and channel count seen in ``fit``.

        Returns
        -------
        proba : ndarray of shape (n_windows, n_classes)
            Softmax of the network's outputs, float64, columns in the order
            of :attr:`classes_`.

        Raises
        ------
        ParameterError
            If ``X`` has another length or channel count than in ``fit``,
            or holds NaN or inf.
        """
        import torch

        check_is_fitted(self)
        X = self._check_X(X, self.min_length_, fitting=False)
        Xs = torch.from_numpy(_standardise(X, self.normalize))
        with _torch_threads(self.n_threads), torch.no_grad():
            out = [torch.softmax(self.module_(Xs[i: i + _PREDICT_BATCH]), dim=1)
                   for i in range(0, Xs.shape[0], _PREDICT_BATCH)]
        return torch.cat(out).numpy().astype(np.float64)

    def predict(self, X: ArrayLike) -> np.ndarray:
        """Most probable class of each window.

        Parameters
        ----------
        X : array_like of shape (n_windows, n_times) or (n_windows, n_channels, n_times)
            Windows of the length and channel count seen in ``fit``.

        Returns
        -------
        y_pred : ndarray of shape (n_windows,)
            Labels from :attr:`classes_`.

        Raises
        ------
        ParameterError
            As in :meth:`predict_proba`.
        """
        check_is_fitted(self)
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        tags.non_deterministic = self.random_state is None
        return tags
