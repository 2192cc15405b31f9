"""The public surface of gearpipe.transfer: names, docstrings with Parameters, doctests."""
import doctest
import inspect

import pytest

import gearpipe.transfer as transfer
from gearpipe.transfer import _adapt, _curve, _domains


def test_public_names():
    for name in transfer.__all__:
        assert hasattr(transfer, name), name
    assert len(set(transfer.__all__)) == len(transfer.__all__)


@pytest.mark.parametrize("name", [n for n in transfer.__all__ if callable(getattr(transfer, n))])
def test_functions_document_their_parameters(name):
    func = getattr(transfer, name)
    doc = inspect.getdoc(func)
    assert doc and "Returns" in doc, name
    params = [p for p in inspect.signature(func).parameters if p not in ("columns", "options")]
    for p in params:
        assert p in doc, f"{name}: parameter {p!r} is not documented"


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("module", [_domains, _adapt, _curve], ids=lambda m: m.__name__)
def test_doctests(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0 and result.attempted > 0
