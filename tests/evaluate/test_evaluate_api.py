"""The public surface of gearpipe.evaluate: names, docstrings with Parameters, doctests."""
import doctest
import inspect

import pytest

import gearpipe.evaluate as evaluate
from gearpipe.evaluate import _metrics


def test_public_names():
    for name in evaluate.__all__:
        assert hasattr(evaluate, name), name


@pytest.mark.parametrize("name", evaluate.__all__)
def test_functions_document_their_parameters(name):
    func = getattr(evaluate, name)
    doc = inspect.getdoc(func)
    assert doc and "Returns" in doc and "Parameters" in doc, name
    for p in inspect.signature(func).parameters:
        assert p in doc, f"{name}: parameter {p!r} is not documented"


def test_doctests():
    result = doctest.testmod(_metrics, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
