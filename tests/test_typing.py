"""Every public function, class and method carries type hints that resolve (``pipeline/py.typed`` promises them).

The public API is the one of tests/test_docstrings.py: the names in ``__all__``
of each stage package (and of ``gearpipe.plots``), and the public methods and
properties those classes define themselves (what they inherit from
scikit-learn, torch or the standard library is typed there, or not, upstream).

For each function, ``__init__``, method and property getter:

- every parameter is annotated, except ``self``/``cls`` of a method and the
  catch-alls ``*args``/``**kwargs`` (they pass options through to another
  callable, e.g. an estimator's keyword arguments, whose hints live there);
- the return is annotated (``-> None`` for ``__init__`` and procedures);
- ``typing.get_type_hints`` resolves every hint: the modules use
  ``from __future__ import annotations``, so a hint naming something that the
  module does not import at run time (a ``TYPE_CHECKING``-only import, a typo)
  is only a string until this evaluates it.

A record type (a dataclass or NamedTuple) gets its ``__init__`` from its
fields: their hints must resolve as well.
"""
from __future__ import annotations

import dataclasses
import inspect
import typing

import pytest

from test_docstrings import _is_record, _resolve, public_api


def _annotation_problems(func, *, is_method):
    """What is missing or unresolvable in the hints of ``func`` (a list of messages)."""
    func = inspect.unwrap(func)
    problems = []
    params = list(inspect.signature(func).parameters.values())
    if is_method and params and params[0].name in ("self", "cls"):
        params = params[1:]
    hints = func.__annotations__
    for p in params:
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if p.name not in hints:
            problems.append(f"parameter {p.name!r} is not annotated")
    if "return" not in hints:
        problems.append("the return is not annotated")
    try:
        typing.get_type_hints(func)
    except Exception as err:  # NameError for an unimported name, TypeError, SyntaxError for a bad string
        problems.append(f"get_type_hints fails: {type(err).__name__}: {err}")
    return problems


def public_callables():
    """(path, callable, is_method) of every public function, ``__init__``, method and property getter."""
    items = []
    for path in public_api():
        obj = _resolve(path)
        if inspect.isclass(obj):
            if "__init__" in vars(obj) and not _is_record(obj) and not issubclass(obj, BaseException):
                items.append((f"{path}.__init__", obj.__init__, True))
            continue
        owner_path, _, name = path.rpartition(".")
        owner = _resolve(owner_path) if owner_path.count(".") > 1 else None  # 'gearpipe.stage.Class'
        if not inspect.isclass(owner):
            items.append((path, obj, False))  # a function of the stage package
            continue
        value = vars(owner)[name]
        if isinstance(value, property):
            items.append((path, value.fget, True))
        elif isinstance(value, staticmethod):
            items.append((path, value.__func__, False))
        elif isinstance(value, classmethod):
            items.append((path, value.__func__, True))
        else:
            items.append((path, value, True))
    return items


def public_records():
    """(path, class) of every public dataclass and NamedTuple."""
    return [(path, obj) for path in public_api() if inspect.isclass(obj := _resolve(path)) and _is_record(obj)]


def test_public_callables_are_found():
    paths = [path for path, _, _ in public_callables()]
    # a check that found nothing would pass vacuously: the API has a few hundred callables
    assert len(paths) > 300
    for path in ("gearpipe.simulate.generate_batch", "gearpipe.features.UnitRangeScaler.transform",
                 "gearpipe.features.UnitRangeScaler.__init__", "gearpipe.io.SignalBatch.n_signals",
                 "gearpipe.plots.plot_spectrum"):
        assert path in paths
    assert "gearpipe.io.SignalBatch" in [path for path, _ in public_records()]


def test_check_catches_a_missing_or_unresolvable_hint():
    """The check would fail on a parameter or a return without a hint, and on a hint that does not resolve."""

    def unannotated(x, fs: float, *, axis: int = -1, **options):
        return x

    def unresolvable(x: NotImportedAnywhere) -> None:  # noqa: F821
        return None

    def complete(x: int, *args, **kwargs) -> int:
        return x

    problems = _annotation_problems(unannotated, is_method=False)
    assert any("'x'" in p for p in problems) and any("return" in p for p in problems)
    assert not any("options" in p or "'fs'" in p or "'axis'" in p for p in problems)
    assert any("NameError" in p for p in _annotation_problems(unresolvable, is_method=False))
    assert _annotation_problems(complete, is_method=False) == []


def test_every_public_callable_is_annotated():
    failures = [f"{path}: {problem}" for path, func, is_method in public_callables()
                for problem in _annotation_problems(func, is_method=is_method)]
    assert not failures, f"{len(failures)} typing problems:\n" + "\n".join(failures)


@pytest.mark.parametrize("path, cls", public_records(), ids=lambda v: v if isinstance(v, str) else "")
def test_record_fields_resolve(path, cls):
    hints = typing.get_type_hints(cls)
    fields = [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else list(cls._fields)
    assert set(fields) <= set(hints), f"{path}: fields without a hint: {sorted(set(fields) - set(hints))}"
