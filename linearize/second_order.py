"""Second-order fits of a channel's impulse or step response, thesis §3.2 step 1.

The thesis approximates each closed-loop channel by the spring-mass-damper

.. math:: G(s) \\approx \\frac{K\\,\\omega_n^2}{s^2 + 2\\zeta\\omega_n s + \\omega_n^2}
    \\qquad (3.10)

found from the crests and troughs of its impulse response (Fig. 3.15). Three estimates are
offered: the thesis's logarithmic decrement, a least-squares fit of the whole response, and the
exact dominant pole pair of the channel's minimal transfer function.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import find_peaks

from recoilctl.linearize.transfer import Polynomials, TransferEntry, impulse, step

RESPONSES = ("impulse", "step")
EXTREMUM_FLOOR = 1e-8
"""Swings between extrema smaller than this times the largest are rounding noise."""
MARGINAL_TOL = 1e-9
"""A pole with real part above ``-MARGINAL_TOL * max|p|`` counts as marginally stable."""
SETTLING_TIME_CONSTANTS = 8.0
MIN_PERIODS = 2.0
MAX_TIME_CONSTANTS = 40.0
SAMPLES_PER_PERIOD = 200
MAX_SAMPLES = 20001


class FitError(ValueError):
    """A channel has no meaningful second-order fit (zero, unstable or marginal, first order)."""


@dataclass(frozen=True)
class SecondOrderFit:
    """Parameters of Eq. (3.10) fitted to one channel.

    Parameters
    ----------
    gain : float
        :math:`K` [output unit per input unit] (DC gain of the fitted model).
    wn : float
        Natural frequency :math:`\\omega_n` [rad/s].
    zeta : float
        Damping ratio :math:`\\zeta` [1].
    wd : float
        Damped frequency :math:`\\omega_n\\sqrt{1 - \\zeta^2}` [rad/s], 0 when
        :math:`\\zeta \\ge 1`.
    fit_error : float
        :math:`\\|y - \\hat y\\|_2 / \\|y\\|_2` over the samples fitted [1]; ``nan`` when the
        fit used no samples (:func:`dominant_pair`).
    method : str
        ``"log_decrement"``, ``"least_squares"`` or ``"dominant_pair"``.
    """

    gain: float
    wn: float
    zeta: float
    wd: float
    fit_error: float
    method: str

    def evaluate(self, t: np.ndarray, *, response: str = "impulse") -> np.ndarray:
        """The fitted model's ``"impulse"`` or ``"step"`` response at times ``t`` [s]."""
        _check_response(response)
        return self.gain * _unit_response(np.asarray(t, float), self.wn, self.zeta, response)

    def as_dict(self) -> dict[str, float]:
        """``gain, wn, zeta, wd, fit_error`` as plain floats."""
        return {"gain": self.gain, "wn": self.wn, "zeta": self.zeta, "wd": self.wd,
                "fit_error": self.fit_error}


def _make_fit(gain: float, wn: float, zeta: float, fit_error: float, method: str
              ) -> SecondOrderFit:
    wd = wn * np.sqrt(1.0 - zeta**2) if zeta < 1.0 else 0.0
    return SecondOrderFit(gain=float(gain), wn=float(wn), zeta=float(zeta), wd=float(wd),
                          fit_error=float(fit_error), method=method)


def _unit_response(t: np.ndarray, wn: float | np.ndarray, zeta: float, response: str
                   ) -> np.ndarray:
    """Impulse or step response of Eq. (3.10) with :math:`K = 1`, any :math:`\\zeta \\ge 0`.

    With the poles :math:`p_{1,2} = -\\zeta\\omega_n \\pm \\omega_n\\sqrt{\\zeta^2 - 1}`
    (:math:`p_1` the slower when real) and :math:`x = (p_2 - p_1) t`,

    .. math::
        h(t) = \\omega_n^2\\, t\\, e^{p_1 t} \\phi(x), \\qquad
        y_{step}(t) = 1 - e^{p_1 t}\\left(1 - p_1 t\\, \\phi(x)\\right), \\qquad
        \\phi(x) = \\frac{e^x - 1}{x}

    which is :math:`\\omega_n^2 e^{-\\zeta\\omega_n t}\\sin(\\omega_d t)/\\omega_d` for
    :math:`\\zeta < 1`, tends to :math:`\\omega_n^2 t e^{-\\omega_n t}` at :math:`\\zeta = 1`, and
    stays finite for :math:`\\zeta > 1` (no :math:`\\sinh` overflow) because
    :math:`\\mathrm{Re}\\,x \\le 0`. A column of ``wn`` gives one row per frequency.
    """
    root = wn * np.sqrt(complex(zeta**2 - 1.0))
    p1 = -zeta * wn + root
    x = -2.0 * root * t
    phi = np.ones_like(x)
    nz = x != 0
    phi[nz] = np.expm1(x[nz]) / x[nz]
    decay = np.exp(p1 * t)
    if response == "impulse":
        return (wn**2 * t * decay * phi).real
    return (1.0 - decay * (1.0 - p1 * t * phi)).real


def _check_response(response: str) -> None:
    if response not in RESPONSES:
        raise ValueError(f"response must be one of {', '.join(RESPONSES)} (got {response!r})")


def _check(t: np.ndarray, y: np.ndarray, response: str) -> tuple[np.ndarray, np.ndarray]:
    _check_response(response)
    t, y = np.asarray(t, float).ravel(), np.asarray(y, float).ravel()
    if t.shape != y.shape or t.size < 3:
        raise ValueError(f"t and y must be equally long with >= 3 samples (got {t.size}, "
                         f"{y.size})")
    if not (np.all(np.isfinite(y)) and np.any(y != 0.0)):
        raise ValueError("y must be finite and not identically zero")
    return t, y


def _relative_error(y: np.ndarray, yhat: np.ndarray) -> float:
    return float(np.linalg.norm(y - yhat) / np.linalg.norm(y))


def _best_gain(y: np.ndarray, g: np.ndarray) -> float:
    """Least-squares :math:`K` in :math:`y \\approx K g`."""
    gg = float(g @ g)
    return float(y @ g) / gg if gg > 0.0 else 0.0


def _extrema(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of the crests and troughs, refined by a parabola through 3 samples."""
    idx = np.sort(np.concatenate([find_peaks(y)[0], find_peaks(-y)[0]]))
    y0, y1, y2 = y[idx - 1], y[idx], y[idx + 1]
    curv = y0 - 2.0 * y1 + y2
    shift = np.divide(0.5 * (y0 - y2), curv, out=np.zeros_like(curv), where=curv != 0.0)
    dt = t[idx + 1] - t[idx]
    return t[idx] + shift * dt, y1 - 0.25 * (y0 - y2) * shift


def fit_log_decrement(t: np.ndarray, y: np.ndarray, *, response: str = "impulse"
                      ) -> SecondOrderFit | None:
    """The thesis's estimate from crests and troughs (Fig. 3.15), by logarithmic decrement.

    Successive extrema of an impulse or step response of Eq. (3.10) are half a damped period
    :math:`T_d/2` apart, and the swings between them, :math:`s_k = |y(t_{k+1}) - y(t_k)|`,
    shrink by :math:`e^{-\\delta/2}` each half period, whatever the gain and the final value.
    A straight line through :math:`\\ln s_k` against :math:`k` gives :math:`-\\delta/2`, one
    through :math:`t_k` gives :math:`T_d/2`; then

    .. math::
        \\zeta = \\frac{\\delta}{\\sqrt{4\\pi^2 + \\delta^2}}, \\qquad
        \\omega_d = \\frac{2\\pi}{T_d}, \\qquad \\omega_n = \\frac{\\omega_d}{\\sqrt{1-\\zeta^2}}

    and :math:`K` is the least-squares gain of the resulting unit-gain response.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], increasing.
    y : numpy.ndarray
        Impulse or unit-step response at ``t``.
    response : str
        ``"impulse"`` or ``"step"``.

    Returns
    -------
    SecondOrderFit or None
        ``None`` when the response is not a decaying oscillation: fewer than three extrema
        (one damped period) with swings above ``EXTREMUM_FLOOR`` times the largest, or
        swings that do not shrink.
    """
    t, y = _check(t, y, response)
    te, ye = _extrema(t, y)
    swings = np.abs(np.diff(ye))
    if swings.size < 2:
        return None
    keep = swings > EXTREMUM_FLOOR * swings.max()
    # Stop at the first swing lost in rounding noise: later extrema are noise, not the mode.
    n = int(np.argmin(keep)) if not keep.all() else swings.size
    if n < 2:
        return None
    k = np.arange(n)
    delta = -2.0 * np.polyfit(k, np.log(swings[:n]), 1)[0]
    if delta <= 0.0:
        return None
    half_period = np.polyfit(np.arange(n + 1), te[:n + 1], 1)[0]
    zeta = delta / np.sqrt(4.0 * np.pi**2 + delta**2)
    wd = np.pi / half_period
    wn = wd / np.sqrt(1.0 - zeta**2)
    g = _unit_response(t, wn, zeta, response)
    gain = _best_gain(y, g)
    return _make_fit(gain, wn, zeta, _relative_error(y, gain * g), "log_decrement")


def _grid_start(t: np.ndarray, y: np.ndarray, response: str) -> np.ndarray:
    """Best (K, wn, zeta) on a coarse log grid, on at most ~1000 of the samples (a start only):
    frequencies from one per record to the (thinned) sample rate."""
    every = max(1, t.size // 1000)
    t, y = t[::every], y[::every]
    span, dt = t[-1] - t[0], float(np.min(np.diff(t)))
    wn = np.geomspace(1.0 / span, 1.0 / dt, 30)[:, None]
    best, start = np.inf, np.array([0.0, float(wn[0, 0]), 1.0])
    for zeta in np.geomspace(0.02, 10.0, 13):
        g = _unit_response(t, wn, zeta, response)
        gain = (g @ y) / np.maximum(np.einsum("ij,ij->i", g, g), np.finfo(float).tiny)
        err = np.linalg.norm(y - gain[:, None] * g, axis=1)
        k = int(np.argmin(err))
        if err[k] < best:
            best, start = err[k], np.array([gain[k], wn[k, 0], zeta])
    return start


def fit_least_squares(t: np.ndarray, y: np.ndarray, *, response: str = "impulse",
                      start: SecondOrderFit | None = None) -> SecondOrderFit:
    """Least-squares fit of Eq. (3.10)'s impulse or step response to the samples.

    Minimises :math:`\\|y - K\\,g(t;\\omega_n,\\zeta)\\|_2` over :math:`K`,
    :math:`\\omega_n > 0` and :math:`\\zeta \\ge 0` (under-, critically and over-damped
    alike) with ``scipy.optimize.least_squares``, from two starts: ``start`` and the best point
    of a log grid in :math:`(\\omega_n, \\zeta)`; the lower optimum wins (a multi-mode
    response has a local optimum near each mode).

    Parameters
    ----------
    t, y, response
        As for :func:`fit_log_decrement`.
    start : SecondOrderFit, optional
        Initial guess; default the log-decrement estimate (none when the response does not
        oscillate).
    """
    t, y = _check(t, y, response)
    if start is None:
        start = fit_log_decrement(t, y, response=response)
    starts = [_grid_start(t, y, response)]
    if start is not None:
        starts.insert(0, np.array([start.gain, start.wn, start.zeta]))
    scale = np.linalg.norm(y)

    def residual(v: np.ndarray) -> np.ndarray:
        return (v[0] * _unit_response(t, v[1], v[2], response) - y) / scale

    sol = min((least_squares(residual, x0, bounds=([-np.inf, 1e-12, 0.0], np.inf),
                             x_scale="jac", ftol=1e-14, xtol=1e-14, gtol=1e-14, max_nfev=2000)
               for x0 in starts), key=lambda s: s.cost)
    gain, wn, zeta = sol.x
    return _make_fit(gain, wn, zeta, float(np.linalg.norm(sol.fun)), "least_squares")


def _stable_poles(poly: Polynomials, what: str) -> np.ndarray:
    if poly.is_zero:
        raise FitError(f"{what} is identically zero")
    p = poly.poles()
    if p.size < 2:
        raise FitError(f"{what} has {p.size} pole(s); a second-order fit needs 2")
    worst = p[np.argmax(p.real)]
    if worst.real >= -MARGINAL_TOL * np.max(np.abs(p)):
        raise FitError(f"{what} is not asymptotically stable (pole at {worst:.6g} 1/s), so "
                       "its response has no decay to fit")
    return p


def dominant_pair(entry_or_den: TransferEntry | Polynomials | np.ndarray) -> SecondOrderFit:
    """Eq. (3.10) from the exact dominant pole pair of a channel's minimal form.

    The pair is the rightmost pole and its conjugate when complex, or the two rightmost real
    poles; :math:`\\omega_n = \\sqrt{p_1 p_2}` (:math:`|p|` for a complex pair) and
    :math:`\\zeta = -(p_1 + p_2) / (2\\omega_n)`. Writing
    :math:`G = \\frac{R(s)}{(s - p_1)(s - p_2)}` with :math:`R = N/Q` the rest of the
    function, the gain freezes :math:`R` at the dominant pole:
    :math:`K = \\pm|R(p_1)|/\\omega_n^2`, signed by :math:`\\mathrm{Re}\\,R(p_1)`, so the model's
    residue at :math:`p_1` has the channel's magnitude (DC matching would give
    :math:`K = 0` for channels with zeros at the origin, such as thesis Fig. 3.14).

    Parameters
    ----------
    entry_or_den : TransferEntry, Polynomials or array_like
        A channel (its minimal form is used), a rational function, or a bare denominator
        (then :math:`R \\equiv \\omega_n^2`, i.e. ``gain == 1``).

    Returns
    -------
    SecondOrderFit
        With ``method == "dominant_pair"`` and ``fit_error`` ``nan`` (no samples).

    Raises
    ------
    FitError
        If the function is zero, has fewer than two poles, is unstable or marginally stable,
        or its rightmost pole is real with no other real pole to pair with.
    """
    if isinstance(entry_or_den, TransferEntry):
        poly = entry_or_den.minimal
        what = f"{entry_or_den.input.name} -> {entry_or_den.output.name}"
    elif isinstance(entry_or_den, Polynomials):
        poly, what = entry_or_den, "the transfer function"
    else:
        poly, what = None, "the denominator"
    p = _stable_poles(poly or Polynomials(num=(1.0,), den=tuple(np.ravel(entry_or_den))), what)
    order = np.argsort(-p.real, kind="stable")
    p1 = p[order[0]]
    if p1.imag != 0.0:
        pair = [order[0], int(np.argmin(np.abs(p - np.conj(p1))))]
    else:
        real = [i for i in order[1:] if p[i].imag == 0.0]
        if not real:
            raise FitError(f"{what}: its rightmost pole {p1.real:.6g} 1/s is real and has no "
                           "real partner (first-order dominated)")
        pair = [order[0], real[0]]
    p2, rest = p[pair[1]], np.delete(p, pair)
    wn = float(np.sqrt((p1 * p2).real))
    zeta = float(-(p1 + p2).real / (2.0 * wn))
    gain = 1.0
    if poly is not None:
        r = np.polyval(poly.num, p1) / (poly.den[0] * np.prod(p1 - rest))
        gain = float(np.sign(r.real) or 1.0) * abs(r) / wn**2
    return _make_fit(gain, wn, zeta, np.nan, "dominant_pair")


@dataclass(frozen=True)
class SecondOrderResult:
    """The three Eq. (3.10) estimates of one channel and the response they were fitted to.

    Parameters
    ----------
    entry : TransferEntry
        The channel.
    response : str
        ``"impulse"`` or ``"step"``.
    t, y : numpy.ndarray
        Sample times [s] and response of the minimal form.
    thesis : SecondOrderFit or None
        Logarithmic decrement (thesis §3.2); ``None`` if the response does not oscillate.
    least_squares : SecondOrderFit
        Least-squares fit of the whole response (what reports quote).
    dominant : SecondOrderFit
        Dominant pole pair, with ``fit_error`` evaluated on ``t``.
    """

    entry: TransferEntry
    response: str
    t: np.ndarray
    y: np.ndarray
    thesis: SecondOrderFit | None
    least_squares: SecondOrderFit
    dominant: SecondOrderFit

    def as_dict(self) -> dict[str, float]:
        """The least-squares fit as ``{gain, wn, zeta, wd, fit_error}``."""
        return self.least_squares.as_dict()


def time_grid(entry: TransferEntry) -> np.ndarray:
    """Default samples for :func:`second_order` [s].

    The record lasts ``SETTLING_TIME_CONSTANTS`` (8) time constants of the slowest pole of the
    minimal form, and at least ``MIN_PERIODS`` (2) damped periods of the dominant pair but never
    more than ``MAX_TIME_CONSTANTS`` (40) time constants (a pair with zeta just below 1 has an
    enormous period but has long decayed by then), with
    ``SAMPLES_PER_PERIOD`` samples per damped period and at least 10 per time constant of the
    fastest pole, capped at ``MAX_SAMPLES``.

    Raises
    ------
    FitError
        As :func:`dominant_pair`.
    """
    dom = dominant_pair(entry)
    p = entry.minimal.poles()
    sigma = -float(np.max(p.real))
    period = 2.0 * np.pi / dom.wd if dom.wd > 0.0 else 0.0
    t_end = min(max(SETTLING_TIME_CONSTANTS / sigma, MIN_PERIODS * period),
                MAX_TIME_CONSTANTS / sigma)
    dt = 0.1 / float(np.max(np.abs(p)))
    if period:
        dt = min(dt, period / SAMPLES_PER_PERIOD)
    n = int(min(MAX_SAMPLES, max(1001, np.ceil(t_end / dt) + 1)))
    return np.linspace(0.0, t_end, n)


def second_order(entry: TransferEntry, *, response: str = "impulse",
                 t: np.ndarray | None = None) -> SecondOrderResult:
    """Fit Eq. (3.10) to a channel's impulse or step response three ways.

    Parameters
    ----------
    entry : TransferEntry
        The channel (its minimal form is simulated).
    response : str
        ``"impulse"`` (thesis §3.2) or ``"step"``.
    t : numpy.ndarray, optional
        Evenly spaced sample times from 0 [s]; default :func:`time_grid`.

    Returns
    -------
    SecondOrderResult
        Log-decrement, least-squares and dominant-pair fits; ``as_dict()`` is the
        least-squares one.

    Raises
    ------
    FitError
        If the channel is zero, unstable or marginally stable (e.g. every open-loop plant
        channel: the rigid-body poles sit at :math:`s = 0`), or first-order dominated.
    """
    _check_response(response)
    dom = dominant_pair(entry)
    t = time_grid(entry) if t is None else np.asarray(t, float)
    t, y = (impulse if response == "impulse" else step)(entry, t)
    thesis = fit_log_decrement(t, y, response=response)
    ls = fit_least_squares(t, y, response=response, start=thesis)
    dom = dataclasses.replace(
        dom, fit_error=_relative_error(y, dom.evaluate(t, response=response)))
    return SecondOrderResult(entry=entry, response=response, t=t, y=y, thesis=thesis,
                             least_squares=ls, dominant=dom)
