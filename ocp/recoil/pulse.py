"""Recoil pulses: force-time profiles of a launcher with an exactly known impulse.

A :class:`Pulse` starts at ``t = 0`` and is zero outside ``[0, duration]``; callers shift time to
the firing instant. Analytic shapes come from :func:`pulse`, measured force- or pressure-time
tables from :func:`pulse_from_table` (or :func:`pulse_from_samples` for arrays).
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass
from typing import IO, Any

import casadi as ca
import numpy as np

ANALYTIC_SHAPES = ("parabola", "rectangle", "half-sine")
SHAPES = ANALYTIC_SHAPES + ("table",)
KINDS = ("force", "pressure")

# Peak force of each analytic shape as a multiple of the mean force impulse/duration.
_PEAK_OVER_MEAN = {"parabola": 1.5, "rectangle": 1.0, "half-sine": math.pi / 2}

# Table header units accepted per column, as factors to SI; anything else is rejected so that
# e.g. a time column in ms can never be read as seconds.
_UNITS = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "force": {"N": 1.0, "kN": 1e3},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "psi": 6894.757293168361},
}
_COLUMN = re.compile(r"^([A-Za-z]+)\s*(?:[_\[(]\s*([A-Za-z]+)\s*[\])]?)?$")

# Relative tolerance between a table's stated impulse and its trapezoid integral.
_IMPULSE_RTOL = 1e-9


class RecoilError(ValueError):
    """A pulse, table or launcher input is invalid; the message names the offending value."""


def check_number(name: str, value: Any, unit: str, *, minimum: float = 0.0,
                 strict: bool = True) -> float:
    """Return ``value`` as a float after checking it is a finite number above ``minimum``.

    Raises
    ------
    RecoilError
        E.g. ``"impulse: must be > 0 N*s (got -1.0)"``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise RecoilError(f"{name}: must be a number (got {value!r})")
    v = float(value)
    if not math.isfinite(v):
        raise RecoilError(f"{name}: must be finite (got {v!r})")
    if v < minimum or (strict and v == minimum):
        raise RecoilError(f"{name}: must be {'>' if strict else '>='} {minimum:g} {unit} "
                          f"(got {v!r})")
    return v


def _unit_force(shape: str, tau: Any, sin: Any) -> Any:
    """Force of an analytic shape over ``tau = t / T`` in [0, 1], relative to its peak."""
    if shape == "parabola":
        return 4 * tau * (1 - tau)
    if shape == "half-sine":
        return sin(math.pi * tau)
    return 1 + 0 * tau


def _unit_impulse(shape: str, tau: np.ndarray) -> np.ndarray:
    """Impulse delivered by ``tau = t / T`` in [0, 1], relative to the total (antiderivative)."""
    if shape == "parabola":
        return tau**2 * (3 - 2 * tau)
    if shape == "half-sine":
        return (1 - np.cos(math.pi * tau)) / 2
    return tau


def _scalar_or_array(value: np.ndarray, like: Any) -> float | np.ndarray:
    return value if np.ndim(like) else float(value)


@dataclass(frozen=True)
class Pulse:
    """A recoil force pulse :math:`F(t)` on ``[0, duration]``, zero elsewhere.

    Parameters
    ----------
    shape : str
        ``"parabola"``, ``"rectangle"``, ``"half-sine"`` or ``"table"``.
    impulse : float
        :math:`\\int_0^T F\\,dt` [N*s].
    duration : float
        :math:`T` [s].
    times : tuple of float
        Table knots [s], strictly increasing from 0 to ``duration``; empty for analytic shapes.
    forces : tuple of float
        Table forces at ``times`` [N], >= 0, linearly interpolated; empty for analytic shapes.
    """

    shape: str
    impulse: float
    duration: float
    times: tuple[float, ...] = ()
    forces: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise RecoilError(f"shape: must be one of {', '.join(SHAPES)} (got {self.shape!r})")
        check_number("impulse", self.impulse, "N*s")
        check_number("duration", self.duration, "s")
        if self.shape != "table":
            if self.times or self.forces:
                raise RecoilError(f"times/forces: only a 'table' pulse has samples "
                                  f"(shape {self.shape!r})")
            return
        t, f = np.asarray(self.times, dtype=float), np.asarray(self.forces, dtype=float)
        if t.ndim != 1 or t.shape != f.shape or t.size < 2:
            raise RecoilError(f"times/forces: need two equal-length sequences of at least 2 "
                              f"samples (got {t.size} and {f.size})")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
            raise RecoilError("times/forces: samples must be finite")
        if t[0] != 0.0 or t[-1] != self.duration:
            raise RecoilError(f"times: must run from 0 to duration {self.duration!r} s "
                              f"(got {t[0]!r} to {t[-1]!r})")
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0)) + 1
            raise RecoilError(f"times: must be strictly increasing (sample {k}: {t[k]!r} after "
                              f"{t[k - 1]!r})")
        if np.any(f < 0):
            k = int(np.argmax(f < 0))
            raise RecoilError(f"forces: must be >= 0 N (sample {k}: {f[k]!r})")
        area = float(np.sum(np.diff(t) * (f[1:] + f[:-1]) / 2))
        if not math.isclose(area, self.impulse, rel_tol=_IMPULSE_RTOL):
            raise RecoilError(f"impulse: {self.impulse!r} N*s differs from the table's "
                              f"trapezoid integral {area!r} N*s")

    def scaled(self, *, impulse: float, duration: float) -> "Pulse":
        """The same shape stretched to ``duration`` [s] and scaled to ``impulse`` [N*s].

        .. math:: F'(t) = \\frac{I'}{I}\\,\\frac{T}{T'}\\,F\\!\\left(t\\,\\frac{T}{T'}\\right)

        (a round whose charge or barrel differs from the nominal one).
        """
        impulse = check_number("impulse", impulse, "N*s")
        duration = check_number("duration", duration, "s")
        if self.shape != "table":
            return Pulse(self.shape, impulse, duration)
        stretch, gain = duration / self.duration, (impulse / self.impulse) * (self.duration
                                                                            / duration)
        times = tuple(float(t * stretch) for t in self.times[:-1]) + (duration,)
        return Pulse("table", impulse, duration, times, tuple(float(f * gain)
                                                             for f in self.forces))

    def unit(self) -> tuple[str, tuple[float, ...], tuple[float, ...]]:
        """The shape alone, :math:`F(\\tau T) T / I` on :math:`\\tau \\in [0, 1]`: equal for
        pulses that differ only by :meth:`scaled`."""
        if self.shape != "table":
            return self.shape, (), ()
        return ("table", tuple(round(t / self.duration, 12) for t in self.times),
                tuple(round(f * self.duration / self.impulse, 12) for f in self.forces))

    @property
    def peak(self) -> float:
        """Maximum force [N]; ``1.5 I/T`` (parabola), ``I/T`` (rectangle), ``pi I/(2T)``."""
        if self.shape == "table":
            return max(self.forces)
        return _PEAK_OVER_MEAN[self.shape] * self.impulse / self.duration

    def force(self, t: Any) -> float | np.ndarray:
        """Force at times ``t`` [s] -> [N], zero outside ``[0, duration]``.

        .. math::
            F_\\text{parabola}(t) = \\hat F\\,\\frac{4 t (T - t)}{T^2}, \\quad
            F_\\text{half-sine}(t) = \\hat F \\sin\\frac{\\pi t}{T}, \\quad
            F_\\text{rectangle}(t) = \\frac{I}{T}

        (the parabola is thesis Fig. 4.22); a table is interpolated linearly between knots.
        """
        ts = np.asarray(t, dtype=float)
        inside = (ts >= 0) & (ts <= self.duration)
        if self.shape == "table":
            value = np.interp(ts, self.times, self.forces)
        else:
            value = self.peak * _unit_force(self.shape, ts / self.duration, np.sin)
        return _scalar_or_array(np.where(inside, value, 0.0), t)

    def _cumulative(self, t: np.ndarray) -> np.ndarray:
        """Impulse delivered by time ``t``, :math:`\\int_0^t F\\,ds` [N*s]."""
        tc = np.clip(t, 0.0, self.duration)
        if self.shape != "table":
            return self.impulse * _unit_impulse(self.shape, tc / self.duration)
        knots, f = np.asarray(self.times), np.asarray(self.forces)
        h = np.diff(knots)
        at_knots = np.concatenate(([0.0], np.cumsum(h * (f[1:] + f[:-1]) / 2)))
        k = np.clip(np.searchsorted(knots, tc, side="right") - 1, 0, knots.size - 2)
        dt = tc - knots[k]
        return at_knots[k] + f[k] * dt + (f[k + 1] - f[k]) * dt**2 / (2 * h[k])

    def impulse_between(self, a: Any, b: Any) -> float | np.ndarray:
        """Exact impulse :math:`\\int_a^b F\\,dt` [N*s] (negative if ``b < a``), vectorised.

        Closed-form antiderivatives for the analytic shapes; for a table the exact integral of
        the piecewise-linear interpolant (a trapezoid sum plus the partial end segments).
        """
        a_, b_ = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        value = self._cumulative(b_) - self._cumulative(a_)
        return _scalar_or_array(value, a_ + b_)

    def breakpoints(self) -> np.ndarray:
        """Times [s] where the force is not smooth: 0 and ``duration``, plus the table knots."""
        return np.asarray(self.times) if self.shape == "table" else np.array([0.0, self.duration])

    def casadi_force(self, t: Any) -> Any:
        """The force of :meth:`force` as a CasADi expression in ``t`` (SX, MX, DM or number).

        Built from ``ca.if_else`` so it can be sampled or differentiated inside a symbolic OCP.
        """
        if not isinstance(t, (ca.SX, ca.MX, ca.DM)):
            t = ca.DM(t)
        if self.shape != "table":
            unit = _unit_force(self.shape, t / self.duration, ca.sin)
            return ca.if_else(ca.logic_and(t >= 0, t <= self.duration), self.peak * unit, 0)
        knots, f = self.times, self.forces
        expr = 0
        for k in range(len(knots) - 1):
            # Half-open segments [t_k, t_k+1) so a knot belongs to exactly one; the last is closed.
            upper = t <= knots[k + 1] if k == len(knots) - 2 else t < knots[k + 1]
            slope = (f[k + 1] - f[k]) / (knots[k + 1] - knots[k])
            expr += ca.if_else(ca.logic_and(t >= knots[k], upper), f[k] + slope * (t - knots[k]), 0)
        return expr


def pulse(shape: str, *, impulse: float, duration: float) -> Pulse:
    """Analytic pulse of the given ``impulse`` [N*s] and ``duration`` [s].

    .. math::
        I_\\text{parabola} = \\tfrac{2}{3}\\hat F T, \\quad
        I_\\text{half-sine} = \\tfrac{2}{\\pi}\\hat F T, \\quad
        I_\\text{rectangle} = \\hat F T

    Parameters
    ----------
    shape : str
        ``"parabola"`` (inverted parabola, thesis Fig. 4.22), ``"rectangle"`` or ``"half-sine"``.
    """
    if shape not in ANALYTIC_SHAPES:
        raise RecoilError(f"shape: must be one of {', '.join(ANALYTIC_SHAPES)} (got {shape!r}); "
                          "use pulse_from_table for measured data")
    return Pulse(shape, check_number("impulse", impulse, "N*s"),
                 check_number("duration", duration, "s"))


def pulse_from_samples(times: Any, forces: Any, *, impulse: float | None = None) -> Pulse:
    """Table pulse from force samples [N] at strictly increasing ``times`` [s].

    Times are shifted so the first sample is at 0; the duration is the last shifted time. With
    ``impulse`` [N*s] the forces are scaled so the trapezoid integral equals it exactly.
    """
    t = np.asarray(times, dtype=float)
    f = np.asarray(forces, dtype=float)
    if t.ndim != 1 or t.shape != f.shape or t.size < 2:
        raise RecoilError(f"times/forces: need two equal-length sequences of at least 2 samples "
                          f"(got {t.size} and {f.size})")
    t = t - t[0]
    area = float(np.sum(np.diff(t) * (f[1:] + f[:-1]) / 2))
    if impulse is not None:
        target = check_number("impulse", impulse, "N*s")
        if not area > 0:
            raise RecoilError(f"forces: table impulse is {area!r} N*s, cannot rescale")
        f, area = f * (target / area), target
    return Pulse("table", area, float(t[-1]), tuple(map(float, t)), tuple(map(float, f)))


def _column(cell: str, where: str) -> tuple[str, float]:
    """Parse a header cell such as ``time_s`` or ``pressure [MPa]`` -> (quantity, SI factor)."""
    match = _COLUMN.match(cell)
    quantity = match.group(1).lower() if match else ""
    if quantity not in _UNITS:
        return "", 1.0
    unit = match.group(2)
    if unit is None:
        return quantity, 1.0
    if unit not in _UNITS[quantity]:
        raise RecoilError(f"{where}: column {cell!r} has unknown unit {unit!r} (use one of "
                          f"{', '.join(_UNITS[quantity])})")
    return quantity, _UNITS[quantity][unit]


def _numeric(cells: list[str]) -> bool:
    try:
        [float(c) for c in cells]
    except ValueError:
        return False
    return True


def _read_table(stream: IO[str], name: str, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Read (time [s], force or pressure [SI]) columns of a CSV with an optional header row."""
    reader = csv.reader(stream)
    # (time column, value column, time factor, value factor, row width); set by the first row.
    layout: tuple[int, int, float, float, int] | None = None
    time: list[float] = []
    value: list[float] = []
    for row in reader:
        cells = [c.strip() for c in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        where = f"{name}:{reader.line_num}"
        if layout is None and _numeric(cells):
            layout = (0, 1, 1.0, 1.0, 2)
        elif layout is None:
            columns = {q: (i, s) for i, (q, s) in
                       enumerate(_column(c, where) for c in cells) if q}
            for needed in ("time", kind):
                if needed not in columns:
                    raise RecoilError(f"{where}: missing column {needed!r} in header "
                                      f"{','.join(cells)!r}")
            layout = (columns["time"][0], columns[kind][0], columns["time"][1],
                      columns[kind][1], len(cells))
            continue
        i_t, i_v, s_t, s_v, width = layout
        if len(cells) != width:
            raise RecoilError(f"{where}: expected {width} columns (time, {kind}), got {len(cells)}")
        try:
            t, v = float(cells[i_t]) * s_t, float(cells[i_v]) * s_v
        except ValueError:
            raise RecoilError(f"{where}: not a number in {','.join(cells)!r}") from None
        if not (math.isfinite(t) and math.isfinite(v)):
            raise RecoilError(f"{where}: values must be finite (got {','.join(cells)!r})")
        if v < 0:
            raise RecoilError(f"{where}: {kind} must be >= 0 (got {v!r})")
        if time and t <= time[-1]:
            raise RecoilError(f"{where}: time must be strictly increasing ({t!r} s after "
                              f"{time[-1]!r} s)")
        time.append(t)
        value.append(v)
    if len(time) < 2:
        raise RecoilError(f"{name}: needs at least 2 data rows (got {len(time)})")
    return np.array(time), np.array(value)


def pulse_from_table(path_or_file: str | os.PathLike[str] | IO[str], *, kind: str = "force",
                     bore_area: float | None = None, impulse: float | None = None) -> Pulse:
    """Table pulse from a measured force-time or pressure-time CSV file.

    Two columns, time and force [N] (``kind="force"``) or time and gauge pressure [Pa]
    (``kind="pressure"``), with an optional header such as ``time_s,force_N`` or
    ``time_s,pressure_Pa``; header units ``ms``/``us``, ``kN`` and ``kPa``/``MPa``/``bar``/``psi``
    are converted to SI, and with a header the columns are found by name. Blank lines and lines
    starting with ``#`` are skipped.

    .. math::
        F(t) = p(t)\\,A_\\text{bore}

    Parameters
    ----------
    path_or_file : str, path or text file
        The CSV.
    kind : str
        ``"force"`` or ``"pressure"``.
    bore_area : float, optional
        Bore cross-section :math:`A_\\text{bore}` [m^2]; required for ``kind="pressure"``.
    impulse : float, optional
        Rescale the forces so the pulse delivers exactly this impulse [N*s].

    Raises
    ------
    RecoilError
        Naming the file (and line) of a malformed table.
    """
    name = getattr(path_or_file, "name", "<stream>") if hasattr(path_or_file, "read") \
        else os.fspath(path_or_file)
    if kind not in KINDS:
        raise RecoilError(f"{name}: kind must be 'force' or 'pressure' (got {kind!r})")
    if kind == "pressure":
        if bore_area is None:
            raise RecoilError(f"{name}: bore_area [m^2] is required for a pressure table")
        area = check_number("bore_area", bore_area, "m^2")
    elif bore_area is not None:
        raise RecoilError(f"{name}: bore_area applies only to kind='pressure'")
    if hasattr(path_or_file, "read"):
        time, value = _read_table(path_or_file, name, kind)
    else:
        try:
            with open(path_or_file, newline="", encoding="utf-8") as stream:
                time, value = _read_table(stream, name, kind)
        except OSError as exc:
            raise RecoilError(f"{name}: cannot read file ({exc.strerror})") from None
    force = value * area if kind == "pressure" else value
    try:
        return pulse_from_samples(time, force, impulse=impulse)
    except RecoilError as exc:
        raise RecoilError(f"{name}: {exc}") from None
