"""One factory for every classifier of gearpipe: ELM, MLP and scikit-learn baselines."""
from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import check_option, validate_type
from ._elm import ExtremeLearningMachine
from ._mlp import MLPClassifierTorch

__all__ = ["CLASSIFIERS", "make_classifier"]

#: Names accepted by :func:`make_classifier`.
CLASSIFIERS = ("elm", "mlp", "logreg", "svm", "rf")


def _sklearn_seed(random_state):
    """scikit-learn takes None, an int or a RandomState, not a numpy Generator: draw an int from one."""
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**31 - 1))
    return random_state


def make_classifier(name: str, *, random_state: int | np.random.Generator | None = None, **params) -> Any:
    """An unfitted classifier by name, with gearpipe's defaults.

    Parameters
    ----------
    name : {'elm', 'mlp', 'logreg', 'svm', 'rf'}
        'elm': :class:`ExtremeLearningMachine`; 'mlp':
        :class:`MLPClassifierTorch`; 'logreg':
        :class:`~sklearn.linear_model.LogisticRegression` (``max_iter=1000``);
        'svm': :class:`~sklearn.svm.SVC` (RBF kernel) inside
        :class:`~sklearn.calibration.CalibratedClassifierCV` (Platt scaling
        on 5 folds, ``ensemble=False``), so that it has ``predict_proba``:
        what ``SVC(probability=True)`` did before scikit-learn 1.9
        deprecated it; ``**params`` go to the SVC; 'rf':
        :class:`~sklearn.ensemble.RandomForestClassifier`
        (``n_estimators=200``).
    random_state : None, int or numpy.random.Generator, default=None
        Passed to the estimator (for 'svm', to the SVC). The scikit-learn
        estimators do not take a Generator: one int is drawn from it
        instead. (LogisticRegression with its default solver does not use
        it.)
    **params
        Further parameters of the estimator; they override the defaults.

    Returns
    -------
    estimator : classifier
        An unfitted estimator with ``fit``, ``predict`` and ``predict_proba``.

    Raises
    ------
    ParameterError
        If ``name`` is unknown (with the allowed names and a close match).
    TypeError
        If a parameter is not one of the estimator's (scikit-learn's message).

    Examples
    --------
    >>> make_classifier("rf", random_state=0, n_estimators=50)
    RandomForestClassifier(n_estimators=50, random_state=0)
    """
    validate_type("name", name, str)
    check_option("name", name, CLASSIFIERS)
    if name == "elm":
        return ExtremeLearningMachine(random_state=random_state, **params)
    if name == "mlp":
        return MLPClassifierTorch(random_state=random_state, **params)
    seed = _sklearn_seed(random_state)
    if name == "logreg":
        from sklearn.linear_model import LogisticRegression

        return LogisticRegression(**{"max_iter": 1000, "random_state": seed, **params})
    if name == "svm":
        from sklearn.calibration import CalibratedClassifierCV
        from sklearn.svm import SVC

        svc = SVC(**{"kernel": "rbf", "random_state": seed, **params})
        return CalibratedClassifierCV(svc, method="sigmoid", cv=5, ensemble=False)
    from sklearn.ensemble import RandomForestClassifier

    return RandomForestClassifier(**{"n_estimators": 200, "random_state": seed, **params})
