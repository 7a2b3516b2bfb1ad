"""Thesis §3.2 steps 1-3: sweep ``(kp_theta, kd_theta)`` and fit Eq. (3.10) at every point.

The planar PID law is affine in its gains, so the closed-loop matrix is

.. math:: A(k_p, k_d) = A_0 + k_p A_{k_p} + k_d A_{k_d}

(three AD linearisations give the basis exactly) and a grid of ``10^4`` points costs one
batched eigen-decomposition. At each point the channel's second-order analogue
:math:`K\\omega_n^2 / (s^2 + 2\\zeta\\omega_n s + \\omega_n^2)` is found twice: by the
thesis's route (crests and troughs of the sampled impulse response, logarithmic decrement) and
exactly (the dominant pole pair), each with its equivalent spring–mass–damper

.. math:: I_{eq} = \\frac{1}{K\\omega_n^2},\\quad k_{eq} = I_{eq}\\,\\omega_n^2,\\quad
          c_{eq} = 2\\zeta\\omega_n I_{eq}

so that :math:`I_{eq}\\ddot\\theta + c_{eq}\\dot\\theta + k_{eq}\\theta = \\tau` has the fitted
response to a torque impulse.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np

from recoilctl.design.laws.pid import GAIN_UNITS, planar_pid
from recoilctl.linearize.linear_model import linearize
from recoilctl.linearize.second_order import (EXTREMUM_FLOOR, MARGINAL_TOL, MAX_SAMPLES,
                                              MIN_PERIODS, SETTLING_TIME_CONSTANTS)
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal, index_of
from recoilctl.ocp.plants.trim import OperatingPoint

SAMPLES = 2048
"""Default number of impulse-response samples per grid point."""
MAX_TIME_CONSTANTS = 20.0
"""Longest impulse record, in time constants of the slowest visible pole."""
VISIBLE_TOL = 1e-8
"""A mode whose residue in the channel is at most this times the largest is cancelled."""
_CHUNK = 128  # rows per batch: 128 x 2048 samples x 8 B = 2 MB arrays stay in cache
_ANY_RATE_HZ = 1.0  # the continuous law that linearize() closes does not use the sample rate


@dataclass(frozen=True)
class ClosedLoopBasis:
    """One channel of the closed loop as an affine function of ``(kp_theta, kd_theta)``.

    Parameters
    ----------
    A0, A_kp, A_kd : numpy.ndarray
        :math:`A = A_0 + k_p A_{k_p} + k_d A_{k_d}` over all closed-loop states.
    b, c : numpy.ndarray
        The channel's input column of :math:`B` and output row of :math:`C`.
    states : tuple of Signal
        Closed-loop states (plant, then controller).
    keep : numpy.ndarray
        States both structurally reachable from ``b`` and observable from ``c`` through the
        sparsity of :math:`A` at any gains; the others cannot appear in the channel.
    input, output : Signal
        The channel.
    """

    A0: np.ndarray
    A_kp: np.ndarray
    A_kd: np.ndarray
    b: np.ndarray
    c: np.ndarray
    states: tuple[Signal, ...]
    keep: np.ndarray
    input: Signal
    output: Signal

    def A(self, kp: Any, kd: Any, *, reduced: bool = False) -> np.ndarray:
        """:math:`A(k_p, k_d)`, stacked over the broadcast shape of ``kp`` and ``kd``."""
        kp, kd = (np.asarray(v, float)[..., None, None] for v in (kp, kd))
        a = self.A0 + kp * self.A_kp + kd * self.A_kd
        return a[..., self.keep, :][..., self.keep] if reduced else a


def _closure(pattern: np.ndarray, start: np.ndarray) -> np.ndarray:
    seen = start.copy()
    while True:
        grown = seen | (pattern.astype(int) @ seen.astype(int) > 0)
        if np.array_equal(grown, seen):
            return seen
        seen = grown


def closed_loop_basis(model: PlantModel, op: OperatingPoint, *, base_gains: Mapping[str, float],
                      channel: tuple[str, str] = ("tau", "theta")) -> ClosedLoopBasis:
    """Linearise the planar PID loop at three gain points to get the affine basis of :math:`A`.

    With every other gain from ``base_gains``, :math:`A_0 = A(0, 0)`,
    :math:`A_{k_p} = A(1, 0) - A_0` and :math:`A_{k_d} = A(0, 1) - A_0`; this is exact because
    the law of :func:`recoilctl.design.laws.pid.planar_pid` is linear in its gains.

    Parameters
    ----------
    model : PlantModel
        Any planar plant with controls ``F1``, ``F2``.
    op : OperatingPoint
        Its trim.
    base_gains : Mapping[str, float]
        The fixed gains (``kp_theta``/``kd_theta`` in it are ignored).
    channel : tuple of str
        ``(disturbance input, output)`` names.

    Raises
    ------
    ValueError
        If the channel is zero, has a direct feedthrough, or its ``b``/``c`` depend on the
        gains.
    """
    lins = [linearize(model, op, controller=planar_pid(
        model, op, gains={**base_gains, "kp_theta": kp, "kd_theta": kd}, rate_hz=_ANY_RATE_HZ))
        for kp, kd in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))]
    lin = lins[0]
    j, i = index_of(lin.inputs, channel[0]), index_of(lin.outputs, channel[1])
    if any(not (np.array_equal(x.B, lin.B) and np.array_equal(x.C, lin.C)
                and np.array_equal(x.D, lin.D)) for x in lins) or lin.D[i, j] != 0.0:
        raise ValueError(f"{channel[0]} -> {channel[1]} must be strictly proper with input and "
                         "output maps independent of the gains")
    a0 = lin.A
    a_kp, a_kd = lins[1].A - a0, lins[2].A - a0
    b, c = lin.B[:, j], lin.C[i, :]
    pattern = (a0 != 0) | (a_kp != 0) | (a_kd != 0)
    keep = _closure(pattern, b != 0) & _closure(pattern.T, c != 0)
    if not keep.any():
        raise ValueError(f"{channel[0]} -> {channel[1]} is identically zero")
    return ClosedLoopBasis(A0=a0, A_kp=a_kp, A_kd=a_kd, b=b, c=c, states=lin.states, keep=keep,
                           input=lin.inputs[j], output=lin.outputs[i])


@dataclass(frozen=True)
class AnalogyFit:
    """Eq. (3.10) and its spring–mass–damper at every grid point, by one method.

    Arrays have shape ``(len(kp_values), len(kd_values))`` and are ``nan`` where ``valid`` is
    false (unstable channel, no pole pair, or no decaying oscillation to measure).

    Parameters
    ----------
    method : str
        ``"log_decrement"`` (thesis route) or ``"dominant_pair"`` (exact).
    zeta, wn, wd : numpy.ndarray
        Damping ratio [1], natural and damped frequency [rad/s].
    gain : numpy.ndarray
        :math:`K` [output unit per input unit].
    i_eq, k_eq, c_eq : numpy.ndarray
        Equivalent inertia, stiffness and damping [input unit s^2, input unit, input unit s,
        per output unit].
    fit_error : numpy.ndarray
        :math:`\\|y - \\hat y\\|_2/\\|y\\|_2` on the sampled response [1], :math:`\\hat y` the
        fitted Eq. (3.10) (for the exact route the dominant pair's own response; ``nan`` for
        an exactly double pole).
    valid : numpy.ndarray
        Where the fit exists.
    """

    method: str
    zeta: np.ndarray
    wn: np.ndarray
    wd: np.ndarray
    gain: np.ndarray
    i_eq: np.ndarray
    k_eq: np.ndarray
    c_eq: np.ndarray
    fit_error: np.ndarray
    valid: np.ndarray


def _fit(method: str, shape: tuple[int, ...], ok: np.ndarray, **values: np.ndarray
         ) -> AnalogyFit:
    """Scatter per-point values (for the ``ok`` points) into read-only grids."""
    def grid(v: np.ndarray | None, fill: float = np.nan) -> np.ndarray:
        out = np.full(ok.size, fill)
        if v is not None:
            out[ok] = v
        out = out.reshape(shape)
        out.setflags(write=False)
        return out

    zeta, wn, gain = values["zeta"], values["wn"], values["gain"]
    i_eq = 1.0 / (gain * wn**2)
    valid = ok.reshape(shape).copy()
    valid.setflags(write=False)
    return AnalogyFit(method=method, zeta=grid(zeta), wn=grid(wn),
                      wd=grid(wn * np.sqrt(np.clip(1.0 - zeta**2, 0.0, None))),
                      gain=grid(gain), i_eq=grid(i_eq), k_eq=grid(i_eq * wn**2),
                      c_eq=grid(2.0 * zeta * wn * i_eq), fit_error=grid(values.get("fit_error")),
                      valid=valid)


def channel_modes(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> dict[str, np.ndarray]:
    """Poles, residues and the dominant pair of :math:`c(sI - A)^{-1}b` for a stack of ``A``.

    The vectorised :func:`recoilctl.linearize.dominant_pair` of each channel's minimal form:
    modes whose residue :math:`r_i = (c v_i)(w_i b)` is at most ``VISIBLE_TOL`` times the
    row's largest are cancelled; a row is ``stable`` when its visible poles have real parts
    below ``-MARGINAL_TOL`` times their largest modulus; its pair is the rightmost visible
    pole and its conjugate, or the two rightmost visible real poles (``paired`` false when
    there is no real partner). With the numerator
    :math:`N(s) = c\\,\\mathrm{adj}(sI - A)\\,b = \\det(sI - A + bc) - \\det(sI - A)`,

    .. math:: R(p_1) = \\frac{\\det(p_1 I - A + b c)}{\\prod_{k \\ne 1, 2} (p_1 - p_k)},\\qquad
              K = \\pm\\frac{|R(p_1)|}{\\omega_n^2}

    signed by :math:`\\mathrm{Re}\\,R(p_1)`, which stays finite for a double pair.

    Parameters
    ----------
    A : numpy.ndarray
        Stack of state matrices, shape ``(N, n, n)``.
    b, c : numpy.ndarray
        Input column and output row, shape ``(n,)``.

    Returns
    -------
    dict
        Per row: ``poles``, ``residues`` ``(N, n)``, ``visible`` ``(N, n)``; ``stable``,
        ``paired``; ``zeta, wn, gain`` (``nan`` unless ``stable & paired``), ``pair``
        :math:`(p_1, p_2)`; ``sigma_slow``, the slowest visible decay rate [1/s], and
        ``omega_max``, the fastest visible oscillation [rad/s].
    """
    lam, v = np.linalg.eig(A)
    left = np.linalg.solve(v, np.broadcast_to(b, lam.shape)[..., None])[..., 0]
    res = (c @ v) * left
    mag = np.abs(res)
    visible = mag > VISIBLE_TOL * mag.max(axis=1, keepdims=True)
    re = np.where(visible, lam.real, -np.inf)
    rightmost = re.max(axis=1)
    radius = np.where(visible, np.abs(lam), 0.0).max(axis=1)
    stable = visible.any(axis=1) & (rightmost < -MARGINAL_TOL * radius)
    rows = np.arange(lam.shape[0])
    i1 = re.argmax(axis=1)
    p1 = lam[rows, i1]
    complex1 = p1.imag != 0.0
    partner = np.where(visible & (lam.imag == 0.0), lam.real, -np.inf)
    partner[rows, i1] = -np.inf
    i2 = np.where(complex1, np.abs(lam - np.conj(p1)[:, None]).argmin(axis=1),
                  partner.argmax(axis=1))
    paired = complex1 | np.isfinite(partner.max(axis=1))
    p2 = lam[rows, i2]
    good = stable & paired
    rest = p1[:, None] - lam
    rest[rows, i1] = rest[rows, i2] = 1.0
    eye = np.eye(A.shape[-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        big_r = np.linalg.det(p1[:, None, None] * eye - A + np.outer(b, c)) / rest.prod(axis=1)
        wn = np.where(good, np.sqrt(np.abs((p1 * p2).real)), np.nan)
        zeta = -(p1 + p2).real / (2.0 * wn)
        gain = np.where(big_r.real < 0.0, -1.0, 1.0) * np.abs(big_r) / wn**2
    return {"poles": lam, "residues": res, "visible": visible, "stable": stable,
            "paired": paired, "zeta": zeta, "wn": wn, "gain": gain, "pair": (p1, p2),
            "sigma_slow": -rightmost,
            "omega_max": np.where(visible, np.abs(lam.imag), 0.0).max(axis=1)}


def _powers(lam: np.ndarray, dt: np.ndarray, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """:math:`z^k = e^{\\lambda k\\,dt}` for ``k = m l + j < samples`` as ``(N, n, L)`` block
    starts :math:`z^{m l}` and ``(N, n, m)`` offsets :math:`z^j`, so that a response is one
    small matrix product instead of ``N n samples`` exponentials."""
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
    starts, offsets = _powers(lam, dt, samples)
    y = np.matmul(np.swapaxes(starts * res[..., None], 1, 2), offsets).real
    return y.reshape(lam.shape[0], -1)[:, :samples]


def _slopes(k: np.ndarray, v: np.ndarray, use: np.ndarray) -> np.ndarray:
    """Least-squares slope of ``v`` against ``k`` over the ``use`` entries of each row."""
    n = use.sum(axis=1)
    k, v = np.where(use, k, 0.0), np.where(use, v, 0.0)
    sk, sv = k.sum(axis=1), v.sum(axis=1)
    return (n * (k * v).sum(axis=1) - sk * sv) / (n * (k * k).sum(axis=1) - sk**2)


def log_decrements(dt: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`recoilctl.linearize.fit_log_decrement` on every row of ``y`` at once.

    The same steps and formulas: crests and troughs (strict local extrema) refined by a
    parabola through three samples, swings :math:`s_k` up to the first one below
    ``EXTREMUM_FLOOR`` times the largest, straight lines through :math:`\\ln s_k` and the
    extremum times, then

    .. math:: \\zeta = \\frac{\\delta}{\\sqrt{4\\pi^2 + \\delta^2}},\\quad
              \\omega_d = \\frac{2\\pi}{T_d},\\quad
              \\omega_n = \\frac{\\omega_d}{\\sqrt{1-\\zeta^2}}

    and :math:`K` the least-squares gain of the unit Eq. (3.10) impulse response.

    Parameters
    ----------
    dt : numpy.ndarray
        Sample spacing of each row [s], shape ``(N,)``; samples start at ``t = 0``.
    y : numpy.ndarray
        Impulse responses, shape ``(N, T)``.

    Returns
    -------
    dict
        ``ok`` (a decaying oscillation was found) and ``zeta, wn, gain, fit_error`` per row,
        ``nan`` where not ``ok``.
    """
    n_rows = y.shape[0]
    rise = np.diff(y, axis=1)
    up, down = rise > 0.0, rise < 0.0
    is_ext = (up[:, :-1] & down[:, 1:]) | (down[:, :-1] & up[:, 1:])
    rows, idx = np.nonzero(is_ext)
    idx = idx + 1
    y0, y1, y2 = y[rows, idx - 1], y[rows, idx], y[rows, idx + 1]
    curv = y0 - 2.0 * y1 + y2
    shift = np.divide(0.5 * (y0 - y2), curv, out=np.zeros_like(curv), where=curv != 0.0)
    count = is_ext.sum(axis=1)
    rank = np.arange(rows.size) - np.repeat(np.cumsum(count) - count, count)
    width = max(int(count.max(initial=0)), 2)
    te, ye = np.full((n_rows, width), np.nan), np.full((n_rows, width), np.nan)
    te[rows, rank] = idx + shift
    ye[rows, rank] = y1 - 0.25 * (y0 - y2) * shift
    swings = np.abs(np.diff(ye, axis=1))
    k = np.broadcast_to(np.arange(width - 1, dtype=float), swings.shape)
    exists = k < (count - 1)[:, None]
    top = np.where(exists, swings, 0.0).max(axis=1, keepdims=True)
    bad = ~exists | ~(swings > EXTREMUM_FLOOR * top)
    n = np.where(bad.any(axis=1), bad.argmax(axis=1), width - 1)
    ok = n >= 2
    with np.errstate(invalid="ignore", divide="ignore"):
        delta = -2.0 * _slopes(k, np.log(np.where(exists, swings, 1.0)), k < n[:, None])
        ok &= delta > 0.0
        kt = np.broadcast_to(np.arange(width, dtype=float), te.shape)
        half_period = _slopes(kt, np.nan_to_num(te), kt < (n + 1)[:, None]) * dt
        zeta = np.where(ok, delta / np.sqrt(4.0 * np.pi**2 + delta**2), np.nan)
        wd = np.pi / half_period
        wn = wd / np.sqrt(1.0 - zeta**2)
        lam = (-zeta * wn + 1j * wd)[:, None]
        starts, offsets = _powers(np.where(ok[:, None], lam, 0.0), dt, y.shape[1])
        g = np.matmul(starts[:, 0, :, None], offsets[:, 0, None, :]).imag
        g = (wn**2 / wd)[:, None] * g.reshape(n_rows, -1)[:, :y.shape[1]]
        yg, gg, yy = (np.einsum("ij,ij->i", a, b) for a, b in ((y, g), (g, g), (y, y)))
        gain = yg / gg
        # At the least-squares K, ||y - K g||^2 = ||y||^2 (1 - cos^2): err resolved to ~1e-8.
        err = np.sqrt(np.clip(1.0 - yg * gain / yy, 0.0, None))
    return {"ok": ok, "zeta": zeta, "wn": np.where(ok, wn, np.nan),
            "gain": np.where(ok, gain, np.nan), "fit_error": np.where(ok, err, np.nan)}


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


def _time_steps(modes: dict[str, np.ndarray], t_end: float | None, dt: float | None,
                samples: int) -> tuple[np.ndarray, int]:
    """Sample spacing per point [s] and the common number of samples."""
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


@dataclass(frozen=True)
class AnalogySweep:
    """Result of :func:`sweep`: thesis Fig. 3.16/3.17 data and the equivalent systems.

    Parameters
    ----------
    plant : str
        Plant name.
    operating_point : OperatingPoint
        Trim the loop was linearised about.
    input, output : Signal
        The channel (a torque impulse and the pitch, by default).
    base_gains : Mapping[str, float]
        The other gains, fixed over the grid.
    kp_values, kd_values : numpy.ndarray
        Grid of ``kp_theta`` [N*m/rad] (rows) and ``kd_theta`` [N*m*s/rad] (columns).
    stable : numpy.ndarray
        The channel's visible poles are all in the open left half-plane.
    loop_stable : numpy.ndarray
        Every closed-loop pole is (also those the channel cannot see).
    exact, thesis : AnalogyFit
        Dominant-pair and logarithmic-decrement fits.
    t_end : numpy.ndarray
        Impulse-record length per point [s] (``nan`` where not simulated).
    samples : int
        Samples per record.
    tau_motor : float
        The plant's motor time constant [s] (0 if it has none).
    """

    plant: str
    operating_point: OperatingPoint
    input: Signal
    output: Signal
    base_gains: Mapping[str, float]
    kp_values: np.ndarray
    kd_values: np.ndarray
    stable: np.ndarray
    loop_stable: np.ndarray
    exact: AnalogyFit
    thesis: AnalogyFit
    t_end: np.ndarray
    samples: int
    tau_motor: float = 0.0

    def units(self) -> dict[str, str]:
        """Units of the grids and of every :class:`AnalogyFit` array."""
        i, o = self.input.unit, self.output.unit
        per_i = f"({i})" if set(i) & set("*/") else i
        return {"kp_theta": GAIN_UNITS["kp_theta"], "kd_theta": GAIN_UNITS["kd_theta"],
                "zeta": "1", "wn": "rad/s", "wd": "rad/s", "gain": f"{o}/{per_i}",
                "i_eq": f"{i}*s^2/{o}", "k_eq": f"{i}/{o}", "c_eq": f"{i}*s/{o}",
                "fit_error": "1", "t_end": "s"}

    def fit(self, method: str) -> AnalogyFit:
        """``"thesis"`` (logarithmic decrement) or ``"exact"`` (dominant pair)."""
        if method not in ("thesis", "exact"):
            raise ValueError(f"method must be 'thesis' or 'exact' (got {method!r})")
        return getattr(self, method)

    def table(self, quantity: str, *, method: str = "thesis") -> list[list[Any]]:
        """One quantity over the grid as nested lists: a header row ``[label, *kd_values]``,
        then ``[kp, *values]`` per ``kp_theta``; ``None`` where the fit does not exist."""
        values = getattr(self.fit(method), quantity)
        u = self.units()
        header = [f"{quantity} [{u[quantity]}]: kp_theta [{u['kp_theta']}] (rows) \\ "
                  f"kd_theta [{u['kd_theta']}] (columns)"] + self.kd_values.tolist()
        return [header] + [[float(kp)] + [None if np.isnan(v) else float(v) for v in row]
                           for kp, row in zip(self.kp_values, values)]

    def table_zeta(self, *, method: str = "thesis") -> list[list[Any]]:
        """Damping ratio over the grid, thesis Fig. 3.16."""
        return self.table("zeta", method=method)

    def table_wd(self, *, method: str = "thesis") -> list[list[Any]]:
        """Damped frequency [rad/s] over the grid, thesis Fig. 3.17."""
        return self.table("wd", method=method)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: channel, grids, units, stability and both fits' arrays (``None`` = nan)."""
        def plain(a: np.ndarray) -> list[Any]:
            return [[None if (isinstance(v, float) and np.isnan(v)) else v for v in row]
                    for row in a.tolist()]

        fits = {m: {f.name: plain(getattr(self.fit(m), f.name)) for f in fields(AnalogyFit)
                    if f.name != "method"} for m in ("thesis", "exact")}
        return {"plant": self.plant, "channel": [self.input.name, self.output.name],
                "base_gains": dict(self.base_gains), "kp_theta": self.kp_values.tolist(),
                "kd_theta": self.kd_values.tolist(), "units": self.units(),
                "stable": self.stable.tolist(), "loop_stable": self.loop_stable.tolist(),
                "samples": self.samples, "t_end": plain(self.t_end), **fits}


def _responses(modes: dict[str, Any], sel: np.ndarray, steps: np.ndarray, n: int
               ) -> dict[str, np.ndarray]:
    """Log-decrement fits of the sampled responses of rows ``sel``, and the relative error
    of the dominant pair's own response on the same samples (``pair_error``)."""
    vis = modes["visible"][sel]
    # Only the visible modes, moved to the front of each row, make up the response.
    order = np.argsort(~vis, axis=1, kind="stable")
    width = int(vis.sum(axis=1).max(initial=0))
    lam = np.take_along_axis(modes["poles"][sel], order, axis=1)[:, :width]
    res = np.take_along_axis(np.where(vis, modes["residues"][sel], 0.0), order,
                             axis=1)[:, :width]
    p1, p2 = (p[sel] for p in modes["pair"])
    with np.errstate(invalid="ignore", divide="ignore"):
        r1 = modes["gain"][sel] * modes["wn"][sel]**2 / (p1 - p2)
    pair_lam, pair_res = np.stack([p1, p2], axis=1), np.stack([r1, -r1], axis=1)
    parts = []
    for lo in range(0, sel.size, _CHUNK):
        s = slice(lo, lo + _CHUNK)
        y = impulse_responses(lam[s], res[s], steps[s], n)
        est = log_decrements(steps[s], y)
        with np.errstate(invalid="ignore"):
            miss = y - impulse_responses(pair_lam[s], pair_res[s], steps[s], n)
            est["pair_error"] = np.sqrt(np.einsum("ij,ij->i", miss, miss)
                                        / np.einsum("ij,ij->i", y, y))
        parts.append(est)
    keys = ("ok", "zeta", "wn", "gain", "fit_error", "pair_error")
    if not parts:
        return {k: np.zeros(0, bool if k == "ok" else float) for k in keys}
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


def _grid_values(name: str, values: Sequence[float]) -> np.ndarray:
    v = np.asarray(values, float).ravel()
    if v.size == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: must be a non-empty list of finite numbers")
    v.setflags(write=False)
    return v


def sweep(model: PlantModel, op: OperatingPoint, *, base_gains: Mapping[str, float],
          kp_values: Sequence[float], kd_values: Sequence[float],
          channel: tuple[str, str] = ("tau", "theta"), t_end: float | None = None,
          dt: float | None = None, samples: int = SAMPLES) -> AnalogySweep:
    """Thesis §3.2 steps 1-3 on a ``kp_theta`` x ``kd_theta`` grid (Fig. 3.16, 3.17).

    Parameters
    ----------
    model : PlantModel
        Any planar plant with controls ``F1``, ``F2`` (``planar3dof``, ``rig2d``, ...).
    op : OperatingPoint
        Its trim.
    base_gains : Mapping[str, float]
        Planar PID gains held fixed; ``kp_theta``/``kd_theta`` come from the grid.
    kp_values, kd_values : sequence of float
        Grid values [N*m/rad], [N*m*s/rad].
    channel : tuple of str
        ``(disturbance input, output)``; ``("F4", "theta")`` for ``rig2d``.
    t_end : float, optional
        Common impulse-record length [s].
    dt : float, optional
        Common sample spacing [s]; the record then lasts ``t_end`` or, without it, the longest
        of the :func:`record_lengths`.
    samples : int
        Samples per record when ``dt`` is not given. Without ``t_end`` and ``dt`` each point
        gets its :func:`record_lengths` with at least 10 samples per half period of its
        fastest visible oscillation, the record cut short when ``samples`` do not reach.

    Returns
    -------
    AnalogySweep
        Points where the channel is unstable have ``stable`` false and ``nan`` fits; both
        routes are also ``nan`` where the channel is first-order dominated (no pole pair),
        and the thesis route where the response does not oscillate.
    """
    if samples < 3:
        raise ValueError(f"samples: must be >= 3 (got {samples})")
    basis = closed_loop_basis(model, op, base_gains=base_gains, channel=channel)
    kp, kd = _grid_values("kp_values", kp_values), _grid_values("kd_values", kd_values)
    kp_flat, kd_flat = (g.ravel() for g in np.meshgrid(kp, kd, indexing="ij"))
    shape = (kp.size, kd.size)
    modes = channel_modes(basis.A(kp_flat, kd_flat, reduced=True), basis.b[basis.keep],
                          basis.c[basis.keep])
    poles = (modes["poles"] if basis.keep.all()
             else np.linalg.eigvals(basis.A(kp_flat, kd_flat)))
    loop_stable = poles.real.max(axis=1) < -MARGINAL_TOL * np.abs(poles).max(axis=1)
    good = modes["stable"] & modes["paired"]
    # A first-order dominated channel has no second-order analogue; there the log decrement
    # would only measure a minor, fast oscillation.
    sel = np.flatnonzero(good)
    steps, n = _time_steps({k: modes[k][sel] for k in ("wn", "zeta", "sigma_slow",
                                                        "omega_max")}, t_end, dt, samples)
    est = _responses(modes, sel, steps, n)
    exact = _fit("dominant_pair", shape, good, zeta=modes["zeta"][sel], wn=modes["wn"][sel],
                 gain=modes["gain"][sel], fit_error=est["pair_error"])
    ok = np.zeros(kp_flat.size, bool)
    ok[sel[est["ok"]]] = True
    thesis = _fit("log_decrement", shape, ok,
                  **{k: est[k][est["ok"]] for k in ("zeta", "wn", "gain", "fit_error")})
    record = np.full(kp_flat.size, np.nan)
    record[sel] = steps * (n - 1)
    frozen = [a.reshape(shape) for a in (modes["stable"], loop_stable, record)]
    for a in frozen:
        a.setflags(write=False)
    return AnalogySweep(plant=model.name, operating_point=op, input=basis.input,
                        output=basis.output, base_gains=MappingProxyType(dict(base_gains)),
                        kp_values=kp, kd_values=kd, stable=frozen[0], loop_stable=frozen[1],
                        exact=exact, thesis=thesis, t_end=frozen[2], samples=n,
                        tau_motor=float(getattr(model.params, "tau_motor", 0.0)))
