"""Shared parameter text of the features stage, filled into docstrings.

As in ``mne/utils/docs.py::fill_doc``: a docstring writes ``%(x)s`` and
:func:`fill_doc` substitutes the entry of :data:`docdict`, so that one
parameter is described once.
"""
from __future__ import annotations

from .._docs import make_fill_doc

__all__ = ["docdict", "fill_doc"]

docdict = {}

docdict["x"] = """x : array_like of shape (..., n_times)
    Signal(s); time is along ``axis``, any other axes are a batch.
    Integer input is converted to float64; floating input keeps its dtype
    in the result (the computation itself runs in float64)."""

docdict["axis"] = """axis : int, default=-1
    Axis of ``x`` along which time runs."""

docdict["returns_reduced"] = """ndarray of shape (...) or float
    One value per signal: the input shape without the time axis (a NumPy
    scalar for 1-D input), in the floating dtype of ``x``."""

docdict["raises_signal"] = """ParameterError
    If ``x`` holds NaN or inf (the message gives the first index), or is
    shorter than the minimum number of samples along ``axis``.
TypeError
    If ``x`` is not numeric."""

docdict["components"] = """components : array_like of shape (n_components, ..., n_times)
    Components of a decomposition (for example the output of
    :func:`gearpipe.decompose.decompose`): component 1, the highest-frequency
    one, first; time along the last axis; any middle axes are a batch.
    ``n_components >= 2``."""

docdict["method"] = """method : {'emd', 'eemd', 'ceemdan', 'lmd', 'wpt'}, default='emd'
    Decomposition method passed to :func:`gearpipe.decompose.decompose`."""

docdict["n_components"] = """n_components : int, default=4
    Number of components of the decomposition (at least 2: features use
    components 1 and 2 and the energy entropy of all of them)."""

docdict["random_state"] = """random_state : None, int or numpy.random.Generator, default=0
    Seed of the noise-assisted decompositions ('eemd', 'ceemdan'). Every
    signal gets its own seed, derived from ``random_state`` and the signal's
    position by :class:`numpy.random.SeedSequence` (``spawn_key=(index,)``),
    so results do not depend on ``n_jobs``, ``chunk_size`` or the cluster.
    ``None`` draws fresh entropy (recorded in the result); a Generator is
    drawn from once."""

docdict["n_jobs"] = """n_jobs : int or None, default=1
    Number of worker processes on this machine (joblib semantics: ``None``
    means 1, ``-1`` all cores, ``-2`` all but one), each limited to one
    BLAS thread. On Linux, when the calling process runs no other thread,
    the workers are forked (no start-up cost); otherwise joblib's default
    backend starts them (loky: about 1-2 s at the first call, then reused;
    ``joblib.parallel_config`` applies). Ignored when ``client`` is given."""

docdict["chunk_size"] = """chunk_size : int or None, default=None
    Signals per task. ``None`` picks 16 in serial runs; in parallel ones
    ``ceil(remaining / (4 * n_workers))`` signals, between 4 and 64, so
    that the tasks shrink towards the end and no worker waits long for the
    last one. The result does not depend on it."""

docdict["decompose_options"] = """decompose_options : dict or None, default=None
    Extra keyword options of :func:`gearpipe.decompose.decompose`, passed
    unchanged for every signal."""

docdict["clip"] = """clip : bool, default=False
    Clip transformed values to [0, 1]. Values outside the fitted range are
    reported (warning, :meth:`out_of_range_report`) whether or not they are
    clipped; clipping is never silent."""

docdict["tol"] = """tol : float, default=1e-9
    Tolerance on the unit range: a transformed value counts as out of range
    when it is below ``-tol`` or above ``1 + tol``."""


docdict["tsa"] = """tsa : array_like of shape (..., N)
    Time-synchronous average(s) of one revolution of the shaft of the gear
    under test, ``N`` samples per revolution (e.g. from
    :func:`gearpipe.order.time_synchronous_average`); leading axes are a
    batch. Integer input is converted to float64; floating input keeps its
    dtype in the result."""

docdict["z"] = """z : int
    Teeth of the gear under test: the mesh harmonics are the orders
    ``k * z``, ``k = 1, 2, ...`` up to the Nyquist order ``N // 2``."""

docdict["axis_angle"] = """axis : int, default=-1
    Axis along which the angle runs."""

docdict["refs_zakrajsek_lebold"] = """.. [1] Zakrajsek, J. J. (1993). An investigation of gear mesh failure
   prediction techniques. NASA TM-102340.
.. [2] Lebold, M., McClintic, K., Campbell, R., Byington, C., Maynard, K.
   (2000). Review of vibration analysis methods for gearbox diagnostics
   and prognostics. Proc. 54th Meeting of the Society for Machinery
   Failure Prevention Technology, 623-634."""


fill_doc = make_fill_doc(docdict)
