"""Impulse records of a channel over a gain grid: how long each lasts, how finely it is
sampled, and its exact samples synthesised from the channel's modes
(:func:`recoilctl.design.analogy.analogy_fits.channel_modes`).
"""

from __future__ import annotations

import numpy as np

from recoilctl.linearize.second_order import MAX_SAMPLES, MIN_PERIODS, SETTLING_TIME_CONSTANTS

MAX_TIME_CONSTANTS = 20.0
"""Longest impulse record, in time constants of the slowest visible pole."""


def mode_powers(lam: np.ndarray, dt: np.ndarray, samples: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """:math:`z^k = e^{\\lambda k\\,dt}` for ``k = m l + j < samples`` as ``(N, n, L)`` block
    starts :math:`z^{m l}` and ``(N, n, m)`` offsets :math:`z^j`, so that a response is one
    small matrix product instead of ``N n samples`` exponentials.

    Parameters
    ----------
    lam : numpy.ndarray
        Poles [1/s], shape ``(N, n)``.
    dt : numpy.ndarray
        Sample spacing per row [s], shape ``(N,)``.
    samples : int
        Powers needed per row, from :math:`k = 0`.
    """
    m = int(np.ceil(np.sqrt(samples)))
    blocks = -(-samples // m)

    def running(base: np.ndarray, count: int) -> np.ndarray:
        factors = np.broadcast_to(base[..., None], base.shape + (count,)).copy()
        factors[..., 0] = 1.0
        return np.cumprod(factors, axis=-1)

    z = np.exp(lam * dt[:, None])
    offsets = running(z, m)
    return running(offsets[..., -1] * z, blocks), offsets


def impulse_responses(lam: np.ndarray, res: np.ndarray, dt: np.ndarray, samples: int
                      ) -> np.ndarray:
    """Exact samples of :math:`c\\,e^{A t} b` at :math:`t = k\\,dt`, from the modes:

    .. math:: y_k = \\mathrm{Re}\\sum_i r_i e^{\\lambda_i k\\,dt}

    Synthesised from the modes already found for the exact route; ``scipy.linalg.expm`` on a
    stack loops in Python at 50-200 µs per matrix, more than the whole sweep's budget.

    Parameters
    ----------
    lam, res : numpy.ndarray
        Poles [1/s] and residues, shape ``(N, n)``.
    dt : numpy.ndarray
        Sample spacing per row [s], shape ``(N,)``.
    samples : int
        Samples per row, from ``t = 0``.

    Returns
    -------
    numpy.ndarray
        Shape ``(N, samples)`` [output unit per input unit·s].
    """
    starts, offsets = mode_powers(lam, dt, samples)
    y = np.matmul(np.swapaxes(starts * res[..., None], 1, 2), offsets).real
    return y.reshape(lam.shape[0], -1)[:, :samples]


def record_lengths(wn: np.ndarray, zeta: np.ndarray, sigma_slow: np.ndarray) -> np.ndarray:
    """Impulse-record length [s] for dominant pairs ``(wn, zeta)`` and slowest decay rates.

    As :func:`recoilctl.linearize.second_order.time_grid`, ``SETTLING_TIME_CONSTANTS`` time
    constants of the slowest pole and at least ``MIN_PERIODS`` damped periods of the pair,
    but never more than ``MAX_TIME_CONSTANTS``: as :math:`\\zeta \\to 1^-` the period grows
    without bound while the response has long decayed into rounding.
    """
    wd = wn * np.sqrt(np.clip(1.0 - zeta**2, 0.0, None))
    period = np.divide(2.0 * np.pi, wd, out=np.zeros_like(wd), where=wd > 0.0)
    return np.minimum(np.maximum(SETTLING_TIME_CONSTANTS, MIN_PERIODS * period * sigma_slow),
                      MAX_TIME_CONSTANTS) / sigma_slow


def record_steps(modes: dict[str, np.ndarray], *, t_end: float | None, dt: float | None,
                 samples: int) -> tuple[np.ndarray, int]:
    """Sample spacing per point [s] and the common number of samples.

    Parameters
    ----------
    modes : dict
        ``wn``, ``zeta``, ``sigma_slow`` and ``omega_max`` per point, as
        :func:`recoilctl.design.analogy.analogy_fits.channel_modes` gives them.
    t_end, dt, samples
        As :func:`recoilctl.design.analogy.grid.fit_grid`.

    Raises
    ------
    ValueError
        If ``dt`` needs more than ``MAX_SAMPLES`` samples per record.
    """
    ends = record_lengths(modes["wn"], modes["zeta"], modes["sigma_slow"])
    if dt is not None:
        n = int(np.ceil((np.max(ends, initial=0.0) if t_end is None else t_end) / dt)) + 1
        if n > MAX_SAMPLES:
            raise ValueError(f"dt = {dt:g} s needs {n} samples per record (at most "
                             f"{MAX_SAMPLES})")
        return np.full(ends.shape, float(dt)), n
    if t_end is not None:
        return np.full(ends.shape, float(t_end) / (samples - 1)), samples
    # Ten samples per half period of the fastest visible oscillation keep every mode far
    # from aliasing; the record is cut short when the samples do not reach its length.
    with np.errstate(divide="ignore"):
        return np.minimum(ends / (samples - 1), 0.1 * np.pi / modes["omega_max"]), samples
