"""Multilayer perceptron classifier in torch, with early stopping and fine-tuning for transfer."""
from __future__ import annotations

import contextlib
import copy
import math
from numbers import Integral, Real

import numpy as np
import torch
from scipy.special import softmax
from sklearn.base import BaseEstimator, ClassifierMixin
from .._sklearn import Interval, fit_context as _fit_context
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, check_range, ensure_int, validate_type
from ._chance import warn_if_near_chance
from ._early_stopping import early_stopping_split

__all__ = ["MLPClassifierTorch", "FINE_TUNE_MODES"]

#: Modes of :meth:`MLPClassifierTorch.fine_tune`.
FINE_TUNE_MODES = ("all", "head")

_DTYPE = torch.float64
_PREDICT_CHUNK = 65536


@contextlib.contextmanager
def _torch_threads(n_threads):
    """Run with ``n_threads`` torch intra-op threads, restoring the previous number on exit."""
    if n_threads is None:
        yield
        return
    previous = torch.get_num_threads()
    if previous == n_threads:
        yield
        return
    torch.set_num_threads(n_threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


class _Net(torch.nn.Module):
    """Linear layers with ReLU; dropout drawn from an explicit generator.

    ``torch.nn.Dropout`` draws its masks from torch's global generator; here
    the masks come from the generator passed to :meth:`forward`, so a fit
    depends on nothing but its own seed and leaves the global state alone.
    """

    def __init__(self, sizes, dropout, device):
        super().__init__()
        # skip_init: build without drawing the default init from the global RNG.
        self.layers = torch.nn.ModuleList(
            torch.nn.utils.skip_init(torch.nn.Linear, a, b, dtype=_DTYPE, device=device)
            for a, b in zip(sizes[:-1], sizes[1:])
        )
        self.dropout = float(dropout)

    def reset(self, generator):
        """torch's default init of Linear (Kaiming-uniform weights, uniform biases), from ``generator``."""
        with torch.no_grad():
            for layer in self.layers:
                torch.nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
                bound = 1.0 / math.sqrt(layer.weight.shape[1])
                torch.nn.init.uniform_(layer.bias, -bound, bound, generator=generator)

    def forward(self, x, generator=None, dropout=False):
        for layer in self.layers[:-1]:
            x = torch.relu(layer(x))
            if dropout and self.dropout > 0:
                keep = 1.0 - self.dropout
                mask = torch.bernoulli(torch.full_like(x, keep), generator=generator)
                x = x * mask / keep
        return self.layers[-1](x)


def _train(net, params, X, y, *, X_val, y_val, epochs, lr, weight_decay, batch_size, patience, generator,
           dropout):
    """Adam on the cross-entropy; early stopping on the validation loss when there is a validation set.

    Returns (loss curve, validation loss curve, best epoch, epochs run); the
    net ends with the weights of the best epoch (the last one without
    validation).
    """
    optimizer = torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    loss_fn = torch.nn.CrossEntropyLoss()
    n = X.shape[0]
    losses, val_losses = [], []
    best, best_epoch, wait = math.inf, 0, 0
    best_state = None
    for epoch in range(epochs):
        net.train()
        order = torch.randperm(n, generator=generator, device="cpu").to(X.device)
        total = 0.0
        for start in range(0, n, batch_size):
            idx = order[start:start + batch_size]
            optimizer.zero_grad(set_to_none=True)
            loss = loss_fn(net(X[idx], generator=generator, dropout=dropout), y[idx])
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * idx.shape[0]
        losses.append(total / n)
        if X_val is None:
            best_epoch = epoch
            continue
        net.eval()
        with torch.no_grad():
            val = float(loss_fn(net(X_val), y_val))
        val_losses.append(val)
        if val < best - 1e-12:
            best, best_epoch, wait = val, epoch, 0
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        else:
            wait += 1
            if wait >= patience:
                break
    if best_state is not None:
        net.load_state_dict(best_state)
    net.eval()
    return losses, val_losses, best_epoch + 1, len(losses)


class MLPClassifierTorch(ClassifierMixin, BaseEstimator):
    """Multilayer perceptron classifier (torch), early-stopped on a validation split by recording.

    Fully connected ReLU layers with dropout, a softmax output, trained with
    Adam on the cross-entropy. A share ``validation_fraction`` of the
    training data is held out; training stops when its loss has not improved
    for ``patience`` epochs, and the weights of the best epoch are kept.
    When ``fit`` gets ``groups`` (recording ids), the validation split is
    stratified by class and grouped by recording: every class with two or
    more recordings has whole recordings on both sides, and a class with a
    single recording gives a contiguous block of its windows, with a
    warning (:func:`~gearpipe.models._early_stopping.early_stopping_split`).
    A fit whose training accuracy stays near chance warns
    (:class:`~gearpipe.models._chance.NearChanceWarning`) with the likely
    causes.

    Parameters
    ----------
    hidden : tuple of int, default=(64, 64)
        Widths of the hidden layers (may be empty: multinomial logistic
        regression).
    dropout : float in [0, 1), default=0.1
        Dropout rate after every hidden layer during training.
    lr : float, default=1e-3
        Adam learning rate.
    weight_decay : float, default=1e-4
        L2 penalty (Adam's ``weight_decay``).
    max_epochs : int, default=200
        Maximum number of passes over the training data.
    batch_size : int, default=64
        Minibatch size.
    patience : int, default=20
        Epochs without improvement of the validation loss before stopping.
    validation_fraction : float in [0, 1), default=0.2
        Share of the training data held out for early stopping: of the
        recordings of each class with ``groups`` (of the windows of a class
        with one recording), of the windows without; 0 trains for
        ``max_epochs`` on everything. Without groups the split is of random
        windows, stratified by class when every class has two or more.
    random_state : None, int or numpy.random.Generator, default=None
        Seed of the validation split, the initial weights, the batch order
        and the dropout masks (through a ``torch.Generator`` seeded from
        ``numpy.random.default_rng(random_state)``; torch's global
        generator is neither used nor changed). With a seed, two fits give
        identical models on the same machine and thread count.
    device : str, default='cpu'
        Torch device of the network.
    n_threads : int or None, default=1
        Torch intra-op threads while fitting and predicting; the previous
        number is restored afterwards (``torch.set_num_threads`` is
        process-wide, so other threads of the process see it meanwhile).
        One thread is fastest for networks this small: on a busy machine
        more threads mostly wait for each other (10 times slower measured
        on 2 cores). ``None`` leaves torch's setting alone.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
        Class labels.
    module_ : torch.nn.Module
        The trained network (float64, in eval mode, on ``device``).
    loss_curve_ : list of float
        Mean training loss per epoch.
    validation_loss_curve_ : list of float
        Validation loss per epoch (empty without a validation split).
    best_epoch_ : int
        Epoch (from 1) whose weights were kept.
    n_iter_ : int
        Number of epochs run.
    validation_indices_ : ndarray of int or None
        Rows of ``fit``'s ``X`` held out for early stopping (None without).
    n_features_in_ : int
        Number of features seen in ``fit``.
    feature_names_in_ : ndarray of shape (n_features,)
        Feature names, when ``fit`` got a DataFrame with string column names.

    See Also
    --------
    ExtremeLearningMachine : a random hidden layer with closed-form output weights.

    Notes
    -----
    The network computes in float64: it is small, and float64 keeps the
    predictions of a sample independent of the batch it comes in. The
    fitted estimator pickles with its network.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-1, 1, (300, 2)); y = (X[:, 0] * X[:, 1] > 0).astype(int)
    >>> clf = MLPClassifierTorch(lr=1e-2, max_epochs=100, random_state=0).fit(X, y)
    >>> clf.predict_proba(X[:2]).shape
    (2, 2)
    """

    _parameter_constraints = {
        "hidden": [tuple, list],
        "dropout": [Interval(Real, 0, 1, closed="left")],
        "lr": [Interval(Real, 0, None, closed="neither")],
        "weight_decay": [Interval(Real, 0, None, closed="left")],
        "max_epochs": [Interval(Integral, 1, None, closed="left")],
        "batch_size": [Interval(Integral, 1, None, closed="left")],
        "patience": [Interval(Integral, 1, None, closed="left")],
        "validation_fraction": [Interval(Real, 0, 1, closed="left")],
        "random_state": [None, Interval(Integral, 0, None, closed="left"), np.random.Generator],
        "device": [str, torch.device],
        "n_threads": [None, Interval(Integral, 1, None, closed="left")],
    }

    def __init__(
        self,
        hidden: tuple[int, ...] = (64, 64),
        dropout: float = 0.1,
        lr: float = 1e-3,
        weight_decay: float = 1e-4,
        max_epochs: int = 200,
        batch_size: int = 64,
        patience: int = 20,
        validation_fraction: float = 0.2,
        random_state: int | np.random.Generator | None = None,
        device: str = "cpu",
        n_threads: int | None = 1,
    ) -> None:
        self.hidden = hidden
        self.dropout = dropout
        self.lr = lr
        self.weight_decay = weight_decay
        self.max_epochs = max_epochs
        self.batch_size = batch_size
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.random_state = random_state
        self.device = device
        self.n_threads = n_threads

    # ------------------------------------------------------------------ internals
    def _device(self):
        try:
            return torch.device(self.device)
        except (RuntimeError, TypeError) as err:
            raise ParameterError(f"Invalid value for the 'device' parameter: {self.device!r} ({err}).") from None

    def _tensor(self, X, device):
        # torch.tensor copies: the input may be read-only (a memmap), which torch.as_tensor warns about.
        return torch.tensor(np.asarray(X, dtype=np.float64), dtype=_DTYPE, device=device)

    def _encode(self, y, owner):
        y = np.asarray(y)
        known = np.isin(y, self.classes_)
        if not known.all():
            unknown = np.unique(y[~known])
            raise ParameterError(
                f"{owner}: y holds label(s) {list(unknown[:5])} that the fitted model does not know; its classes "
                f"are {list(self.classes_)}. Fine-tuning data must use the classes of fit (a subset is fine)."
            )
        return np.searchsorted(self.classes_, y)

    @staticmethod
    def _generator(rng):
        return torch.Generator(device="cpu").manual_seed(int(rng.integers(0, 2**63 - 1)))

    # ------------------------------------------------------------------ API
    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: ArrayLike, y: ArrayLike, groups: ArrayLike | None = None) -> MLPClassifierTorch:
        """Train the network, early-stopped on a validation split.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Training features, finite.
        y : array_like of shape (n_samples,)
            Class labels.
        groups : array_like of shape (n_samples,) or None, default=None
            Recording ids; the validation split then keeps every recording
            on one side (:class:`~sklearn.model_selection.StratifiedGroupKFold`),
            but for classes with a single recording, whose validation part
            is the last block of their windows (rows in time order).

        Returns
        -------
        self : MLPClassifierTorch
            The fitted classifier.

        Raises
        ------
        ParameterError
            If ``hidden`` holds a non-positive width, ``groups`` has the
            wrong length, or ``device`` is not a torch device.
        ValueError
            If ``X`` holds NaN or inf, or ``y`` is not a classification
            target (scikit-learn's messages).

        Warns
        -----
        EarlyStoppingWarning
            When a class has a single training recording.
        NearChanceWarning
            When the training accuracy stays near chance.
        """
        owner = f"{type(self).__name__}.fit"
        hidden = [ensure_int("hidden", h, minimum=1) for h in self.hidden]
        device = self._device()
        X, y = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        self.classes_, y_idx = np.unique(y, return_inverse=True)
        rng = np.random.default_rng(self.random_state)
        split_seed = int(rng.integers(0, 2**31 - 1))
        generator = self._generator(rng)
        train, val, single = early_stopping_split(y_idx, groups, float(self.validation_fraction), split_seed,
                                                  classes=self.classes_, owner=owner)
        net = _Net([X.shape[1], *hidden, self.classes_.shape[0]], self.dropout, device)
        net.reset(generator)
        Xt = self._tensor(X, device)
        yt = torch.as_tensor(y_idx, dtype=torch.long, device=device)
        tr = torch.as_tensor(train, device=device)
        va = None if val is None else torch.as_tensor(val, device=device)
        with _torch_threads(self.n_threads):
            losses, val_losses, best_epoch, n_epochs = _train(
                net, net.parameters(), Xt[tr], yt[tr],
                X_val=None if va is None else Xt[va], y_val=None if va is None else yt[va],
                epochs=self.max_epochs, lr=self.lr, weight_decay=self.weight_decay, batch_size=self.batch_size,
                patience=self.patience, generator=generator, dropout=True,
            )
            with torch.no_grad():
                fitted = net(Xt[tr]).argmax(dim=1).cpu().numpy()
        warn_if_near_chance(y_idx[train], fitted, owner=owner, X=X[train], single_recording_classes=single,
                            best_epoch=best_epoch, n_epochs=n_epochs, max_epochs=self.max_epochs)
        self.module_ = net
        self.loss_curve_ = losses
        self.validation_loss_curve_ = val_losses
        self.best_epoch_ = best_epoch
        self.n_iter_ = n_epochs
        self.validation_indices_ = val
        return self

    def _logits(self, X):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        device = next(self.module_.parameters()).device
        with torch.no_grad(), _torch_threads(self.n_threads):
            parts = [
                self.module_(self._tensor(X[i:i + _PREDICT_CHUNK], device)).cpu().numpy()
                for i in range(0, X.shape[0], _PREDICT_CHUNK)
            ]
        return np.concatenate(parts, axis=0) if parts else np.empty((0, self.classes_.shape[0]))

    def predict_proba(self, X: ArrayLike) -> np.ndarray:
        """Softmax of the network's outputs.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Features.

        Returns
        -------
        proba : ndarray of shape (n_samples, n_classes)
            Class probabilities as the network estimates them, in the order
            of ``classes_``.
        """
        return softmax(self._logits(X), axis=1)

    def predict(self, X: ArrayLike) -> np.ndarray:
        """Class of the largest output.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Features.

        Returns
        -------
        y_pred : ndarray of shape (n_samples,)
            Predicted labels.
        """
        scores = self._logits(X)
        return self.classes_[np.argmax(scores, axis=1)]

    def fine_tune(self, X: ArrayLike, y: ArrayLike, *, mode: str = "all", epochs: int = 50, lr: float | None = None,
                  batch_size: int | None = None,
                  random_state: int | np.random.Generator | None = None) -> MLPClassifierTorch:
        """A copy of the model trained further on (few) target samples.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Target-condition features.
        y : array_like of shape (n_samples,)
            Their labels, among ``classes_`` (a subset is fine).
        mode : {'all', 'head'}, default='all'
            'all' trains every layer (with dropout); 'head' only the output
            layer, the hidden layers then acting as a fixed feature
            extractor (no dropout).
        epochs : int, default=50
            Passes over the target data; there is no early stopping, as few
            target samples leave no room for a validation split.
        lr : float or None, default=None
            Learning rate; None uses ``self.lr``.
        batch_size : int or None, default=None
            Minibatch size; None uses ``self.batch_size``.
        random_state : None, int or numpy.random.Generator, default=None
            Seed of the batch order and dropout; None uses the estimator's
            own ``random_state`` (so a seeded model fine-tunes reproducibly).

        Returns
        -------
        model : MLPClassifierTorch
            A fitted copy with the fine-tuned network; ``self`` is not
            changed. ``fine_tune_loss_curve_`` holds the training loss per
            epoch.

        Raises
        ------
        ParameterError
            If ``y`` holds a label unknown to the model, or an option is
            invalid.
        ValueError
            If ``X`` has another number of features than in ``fit`` or holds
            NaN or inf.
        """
        check_is_fitted(self)
        owner = f"{type(self).__name__}.fine_tune"
        validate_type("mode", mode, str)
        check_option("mode", mode, FINE_TUNE_MODES)
        epochs = ensure_int("epochs", epochs, minimum=1)
        lr = self.lr if lr is None else check_range("lr", lr, 0.0, None, low_inclusive=False)
        batch_size = self.batch_size if batch_size is None else ensure_int("batch_size", batch_size, minimum=1)
        X, y = validate_data(self, X, y, reset=False, dtype=np.float64)
        y_idx = self._encode(y, owner)
        rng = np.random.default_rng(self.random_state if random_state is None else random_state)
        generator = self._generator(rng)
        out = copy.deepcopy(self)
        net = out.module_
        device = next(net.parameters()).device
        for p in net.parameters():
            p.requires_grad_(mode == "all")
        head = net.layers[-1]
        for p in head.parameters():
            p.requires_grad_(True)
        params = [p for p in net.parameters() if p.requires_grad]
        with _torch_threads(self.n_threads):
            losses, _, _, _ = _train(
                net, params, self._tensor(X, device), torch.as_tensor(y_idx, dtype=torch.long, device=device),
                X_val=None, y_val=None, epochs=epochs, lr=lr, weight_decay=self.weight_decay,
                batch_size=batch_size, patience=1, generator=generator, dropout=(mode == "all"),
            )
        for p in net.parameters():
            p.requires_grad_(True)
        out.fine_tune_loss_curve_ = losses
        return out
