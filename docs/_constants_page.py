"""Write ``api/_constants/<stage>.rst``: the constants in each stage's ``__all__`` with their values.

autodoc documents functions and classes from ``__all__`` but not the tuples
and dicts beside them (they have no docstring of their own), while the
docstrings refer to them (:data:`FEATURE_NAMES`, :data:`DEFAULT_SEVERITY`).
Each stage page includes its file under "Constants"; the values are read from
the package at build time, so they cannot go stale.
"""
import importlib
import inspect
import pprint
import textwrap


def _display(value):
    """The value with classes shown by name (``{'crack': RootCrack}``, not ``<class ...>``)."""
    if inspect.isclass(value):
        return _Name(value.__name__)
    if isinstance(value, dict):
        return {k: _display(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return type(value)(_display(v) for v in value)
    return value


class _Name(str):
    def __repr__(self):
        return str(self)


def constants(stage):
    """``(name, value)`` of every non-callable name in ``gearpipe.<stage>.__all__``, in that order."""
    module = importlib.import_module(f"gearpipe.{stage}")
    return [(name, getattr(module, name)) for name in module.__all__
            if not (inspect.isclass(getattr(module, name)) or callable(getattr(module, name)))]


def constants_page(stage):
    """The reStructuredText of one stage's constants (empty when it has none)."""
    blocks = []
    for name, value in constants(stage):
        text = pprint.pformat(_display(value), width=88, sort_dicts=False)
        blocks.append(f".. py:data:: {name}\n   :module: gearpipe.{stage}\n   :type: {type(value).__name__}\n\n"
                      f"   .. code-block:: python\n\n{textwrap.indent(text, '      ')}\n")
    return "\n".join(blocks)


def write_constants_pages(folder, stages):
    """Write one file per stage into ``folder`` (rewritten only when its text changes)."""
    folder.mkdir(exist_ok=True)
    for stage in stages:
        path = folder / f"{stage}.rst"
        text = constants_page(stage) or "This stage exports no constants.\n"
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
