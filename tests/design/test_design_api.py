"""The public surface of gearpipe.design: names, documented parameters, doctests."""
import doctest
import inspect

import pytest

import gearpipe.design as design
from gearpipe.design import _transmission_error


def test_public_names():
    for name in design.__all__:
        assert hasattr(design, name), name
    assert len(set(design.__all__)) == len(design.__all__)


@pytest.mark.parametrize("name", [n for n in design.__all__ if inspect.isfunction(getattr(design, n))])
def test_functions_document_their_parameters(name):
    func = getattr(design, name)
    doc = inspect.getdoc(func)
    assert doc and "Returns" in doc, name
    for p in inspect.signature(func).parameters:
        assert p in doc, f"{name}: parameter {p!r} is not documented"


def test_doctests():
    result = doctest.testmod(_transmission_error, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0 and result.attempted > 0
