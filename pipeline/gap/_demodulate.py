"""Mesh-harmonic demodulation of a simulation against a recording (McFadden), shared by the effects' guesses.

Both batches are resampled to the input-shaft angle, averaged synchronously,
and every mesh harmonic is shifted to order 0; the ratio of the recording's
common modulation to the simulation's is what :class:`ToothProfileErrors`
reads per tooth and :class:`ShaftModulation` at shaft orders 1 and 2.

References
----------
McFadden, P. D. (1986). Detecting fatigue cracks in gears by amplitude and
phase demodulation of the meshing vibration. J. Vib. Acoust. Stress Reliab.
Des. 108(2), 165-170.
"""
from __future__ import annotations

import numpy as np

from .._validation import ParameterError, validate_type

#: The (condition, class) columns of the diagnosis (see check_compatible): synchronous averages per group.
GROUP_COLUMNS = ("condition", "severity")


def tooth_count(batch, name):
    """Teeth z1 of the input gear for every signal, int array of shape (n_signals,).

    :func:`gearpipe.features._table._teeth`: ``meta['z1']``, the generator's
    pair, or ``mesh_hz / speed_hz`` rounded; one value for the whole batch.
    ``name`` (the effect's) starts the error message.
    """
    from ..features._table import _teeth

    try:
        z1 = _teeth(batch, None)
    except (ParameterError, KeyError, ValueError, TypeError) as err:
        raise ParameterError(f"{name} needs the number of teeth z1 of the input gear: {err}") from None
    if z1 < 2:
        raise ParameterError(f"{name} needs the number of teeth z1 of the input gear, an integer >= 2; the batch "
                             f"gives {z1}.")
    return np.full(batch.n_signals, z1, dtype=np.int64)


def demodulated_pair(sim_batch, real_batch, name, max_harmonics):
    """Both batches demodulated: ``(z1, S, n_harmonics, sim baseband, real baseband, groups)``, or None.

    ``S`` is the largest multiple of ``2 z1`` not above the input samples per
    revolution (tooth centres fall on samples); harmonics 1 to
    ``min(max_harmonics, 0.4 S / z1 - 1/2)`` (their bands below the
    anti-alias pass band of the resampling).  None when the batches carry no
    single common z1, no angle, or are too short for the angle domain.
    """
    from ..io import SignalBatch
    from ._features import input_samples_per_rev

    validate_type("sim_batch", sim_batch, SignalBatch)
    validate_type("real_batch", real_batch, SignalBatch)
    try:
        z_sim, z_real = np.unique(tooth_count(sim_batch, name)), np.unique(tooth_count(real_batch, name))
        spr_in = min(input_samples_per_rev(sim_batch).min(), input_samples_per_rev(real_batch).min())
    except (ParameterError, KeyError, ValueError, TypeError):  # no z1 or angle, malformed or empty meta
        return None
    if z_sim.size != 1 or z_real.size != 1 or z_sim[0] != z_real[0]:
        return None
    z1 = int(z_sim[0])
    spr = int(2 * z1 * np.floor(spr_in / (2 * z1)))
    n_max = min(int(max_harmonics), int(np.floor(0.4 * spr / z1 - 0.5))) if spr > 0 else 0
    if n_max < 1:
        return None
    try:
        sim_bb = mesh_baseband(sim_batch, z1, spr, n_max)
        real_bb = mesh_baseband(real_batch, z1, spr, n_max)
    except ParameterError:  # too short for the angle domain
        return None
    return z1, spr, n_max, sim_bb, real_bb, matched_groups(sim_batch.meta, real_batch.meta)


def mesh_ratio(sim_bb, real_bb, groups, n_harmonics):
    """``R = M_real / M_sim`` per harmonic, shape (n_harmonics, S), groups combined, and its variance per harmonic.

    Groups are weighted by the smaller side's number of signals.
    """
    (d_s, m_s), (d_r, m_r) = sim_bb, real_bb
    ratio, var, total = 0.0, 0.0, 0
    for rows_s, rows_r in groups:
        M_s, v_s = common_modulation(d_s[rows_s, :n_harmonics], m_s[rows_s, :n_harmonics])
        M_r, v_r = common_modulation(d_r[rows_r, :n_harmonics], m_r[rows_r, :n_harmonics])
        n = min(rows_s.sum(), rows_r.sum())
        ratio, var, total = ratio + n * M_r / M_s, var + n**2 * (v_s + v_r), total + n
    return ratio / total, np.maximum(var / total**2, 1e-300)


def mesh_baseband(batch, z1, samples_per_rev, n_harmonics):
    """Mesh harmonics 1 .. n_harmonics of every signal's synchronous average, shifted to order 0.

    Returns
    -------
    d : complex ndarray of shape (n_signals, n_harmonics, samples_per_rev)
        ``A(theta) exp(i phi(theta))`` of each harmonic over one revolution
        (orders ``h z1 -+ z1/2`` moved to ``-+ z1/2``).
    m : complex ndarray of shape (n_signals, n_harmonics)
        The mesh lines (order ``h z1``), the mean of ``d`` over the revolution.

    Raises
    ------
    ParameterError
        If the signals are too short for the angle domain.
    """
    from ..order import time_synchronous_average
    from ._features import _angle_domain, _channel, input_samples_per_rev

    xa = _angle_domain(_channel(batch, 0), input_samples_per_rev(batch), samples_per_rev)
    tsa, _ = time_synchronous_average(xa, samples_per_rev)
    spec = np.fft.fft(tsa, axis=-1) / samples_per_rev  # complex amplitude at each integer order
    k = np.arange(-(z1 // 2), z1 // 2 + 1)
    w = np.ones(k.size)
    if z1 % 2 == 0:  # orders h z1 -+ z1/2 lie halfway to the neighbouring harmonics: share them
        w[0] = w[-1] = 0.5
    base = np.zeros((tsa.shape[0], n_harmonics, samples_per_rev), dtype=complex)
    for i, h in enumerate(range(1, n_harmonics + 1)):
        np.add.at(base, (slice(None), i, np.mod(k, samples_per_rev)), w * spec[:, h * z1 + k])
    return np.fft.ifft(base, axis=-1) * samples_per_rev, base[..., 0]


def matched_groups(meta_sim, meta_real, columns=GROUP_COLUMNS):
    """Boolean row masks (sim, real) of the groups of ``columns`` values both metas hold (all rows when none)."""
    cols = [c for c in columns if c in meta_sim.columns and c in meta_real.columns]
    key_s = list(zip(*(meta_sim[c] for c in cols))) if cols else [()] * len(meta_sim)
    key_r = list(zip(*(meta_real[c] for c in cols))) if cols else [()] * len(meta_real)
    shared = sorted(set(key_s) & set(key_r), key=str)
    if not shared:
        return [(np.ones(len(key_s), dtype=bool), np.ones(len(key_r), dtype=bool))]
    return [(np.array([k == g for k in key_s]), np.array([k == g for k in key_r])) for g in shared]


def common_modulation(d, m):
    """Common modulation ``M`` (n_harmonics, S) of signals ``d`` with lines ``m``, and its variance per harmonic.

    ``M = sum conj(m_i) d_i / sum |m_i|**2``: signals keep their own mesh
    phase, which the simulator draws at random.
    """
    power = np.sum(np.abs(m) ** 2, axis=0)
    M = np.sum(np.conj(m)[..., None] * d, axis=0) / power[:, None]
    # scatter of the signals about their common modulation (additive noise, the simulator's own
    # modulation at each signal's random mesh phase), then the variance of the weighted mean
    sigma2 = np.sum(np.abs(d - m[..., None] * M) ** 2, axis=0).mean(axis=-1) / max(len(m) - 1, 1)
    return M, sigma2 / power
