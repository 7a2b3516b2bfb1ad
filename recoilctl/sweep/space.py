"""The points of a sweep: axes over study keys, crossed on a grid or sampled by a Latin
hypercube.

An axis is a study key (``controller.gains.kp_theta``, ``controller.horizon``, any key ``--set``
takes) with a range ``LO:HI`` -- ``N`` points (default :data:`GRID_POINTS`), evenly spaced,
or evenly in the logarithm with ``log``, rounded to integers with ``int`` -- or with a list of
values. A grid crosses the axes' values, the first axis varying slowest. A Latin hypercube of
``n`` points cuts each axis into ``n`` equal strata (equal in the logarithm on a ``log``
range, by index on a list) and puts exactly one point in each stratum of each axis
(:class:`scipy.stats.qmc.LatinHypercube`, scrambled within the strata by the seed). A point
reaches the study as ``--set`` overrides.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from scipy.stats import qmc

from recoilctl.study import StudyError

GRID_POINTS = 5
"""Grid points on a range that gives no count."""


@dataclass(frozen=True)
class Axis:
    """One swept study key.

    Parameters
    ----------
    key : str
        Dotted study key, as ``--set`` takes it.
    flag : str
        The option as given (``--param KEY=...`` or ``--values KEY=...``), named in errors.
    low, high : float or None
        The range [the key's unit]; None on a list axis.
    count : int or None
        Grid points on the range (None with a Latin hypercube, or on a list axis).
    log : bool
        Spaced evenly in the logarithm.
    integer : bool
        Values rounded to the nearest integer (sample counts such as a horizon).
    values : tuple
        A list axis's values as TOML reads them (empty on a range).
    """

    key: str
    flag: str
    low: float | None = None
    high: float | None = None
    count: int | None = None
    log: bool = False
    integer: bool = False
    values: tuple[Any, ...] = ()

    def grid(self) -> tuple[Any, ...]:
        """The axis's grid values (a rounded range without repeats)."""
        if self.values:
            return self.values
        return _distinct(self._scale(np.linspace(0.0, 1.0, self.count)))

    def at(self, u: np.ndarray) -> list[Any]:
        """The values at unit coordinates ``u`` in ``[0, 1)`` (a list by its index)."""
        if self.values:
            return [self.values[min(int(c * len(self.values)), len(self.values) - 1)]
                    for c in u]
        return self._scale(u)

    def _scale(self, u: np.ndarray) -> list[Any]:
        if self.log:
            raw = np.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            raw = self.low + u * (self.high - self.low)
        return [int(round(v)) if self.integer else float(v) for v in raw]

    def describe(self) -> dict[str, Any]:
        """The axis as JSON-ready data."""
        if self.values:
            return {"key": self.key, "values": list(self.values)}
        return {"key": self.key, "low": self.low, "high": self.high, "count": self.count,
                "log": self.log, "integer": self.integer}


def _distinct(values: list[Any]) -> tuple[Any, ...]:
    return tuple(dict.fromkeys(values))


def _toml_value(text: str) -> Any:
    """A value as ``--set`` reads it: TOML, else the text as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _key(spec: str, flag: str, form: str) -> tuple[str, str]:
    key, sep, rest = spec.partition("=")
    if not sep or not key.strip() or not rest.strip():
        raise StudyError(f"{flag} {spec}: expected {form}")
    return key.strip(), rest.strip()


def parse_range(spec: str, *, lhs: bool = False) -> Axis:
    """An axis from ``--param KEY=LO:HI[:N][:log][:int]`` (with ``lhs``, no ``N``).

    Raises
    ------
    StudyError
        Naming ``--param`` and the key: a malformed spec, an empty or non-finite range, a count
        below 2, a count with ``--lhs``, a logarithmic range that does not stay above zero.
    """
    flag = f"--param {spec}"
    key, rest = _key(spec, "--param", "KEY=LO:HI[:N][:log][:int]")
    low_text, _, tail = rest.partition(":")
    high_text, _, tail = tail.partition(":")
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        raise StudyError(f"{flag}: LO and HI must be numbers (expected "
                         "KEY=LO:HI[:N][:log][:int])") from None
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise StudyError(f"{flag}: the range must be finite with LO < HI")
    count, log, integer = None, False, False
    for token in tail.split(":") if tail else ():
        if token in ("log", "int"):
            log, integer = log or token == "log", integer or token == "int"
        elif token.isdigit() and count is None:
            count = int(token)
        else:
            raise StudyError(f"{flag}: {token!r} is neither a point count nor log or int")
    if lhs and count is not None:
        raise StudyError(f"{flag}: a point count is for a grid; with --lhs every axis gets "
                         "the hypercube's points")
    if count is not None and count < 2:
        raise StudyError(f"{flag}: a range needs at least 2 points (use --set for one value)")
    if log and low <= 0.0:
        raise StudyError(f"{flag}: a log range must stay above zero (LO > 0)")
    return Axis(key=key, flag=flag, low=low, high=high, log=log, integer=integer,
                count=None if lhs else count or GRID_POINTS)


def parse_values(spec: str) -> Axis:
    """An axis from ``--values KEY=A,B,...`` (each value read as ``--set`` reads one).

    Raises
    ------
    StudyError
        Naming ``--values`` and the key, for a malformed spec, a value that is not a scalar
        or a repeated value.
    """
    key, rest = _key(spec, "--values", "KEY=A,B,...")
    texts = [t.strip() for t in rest.split(",")]
    if any(not t for t in texts):
        raise StudyError(f"--values {spec}: an empty value (expected KEY=A,B,...)")
    values = tuple(_toml_value(t) for t in texts)
    if not all(isinstance(v, (bool, int, float, str)) for v in values):
        raise StudyError(f"--values {spec}: each value must be a number, true/false or a "
                         "string (sweep a table's entries by their own keys)")
    if len(set(map(repr, values))) < len(values):
        raise StudyError(f"--values {spec}: a value is repeated")
    return Axis(key=key, flag=f"--values {spec}", values=values)


@dataclass(frozen=True)
class Point:
    """One point of a sweep.

    Parameters
    ----------
    index : int
        Its row in the sweep's table.
    values : dict
        Each swept key's value [the key's unit].
    """

    index: int
    values: dict[str, Any]

    def overrides(self) -> tuple[str, ...]:
        """The point as ``--set`` assignments."""
        return tuple(f"{key}={_toml_text(value)}" for key, value in self.values.items())


def _toml_text(value: Any) -> str:
    # A float that is an integer goes as a TOML integer, so that a range landing on whole
    # numbers also sets a key that takes only integers (a horizon in samples).
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and value.is_integer() and abs(value) < 2 ** 53:
        return str(int(value))
    if isinstance(value, (int, float)):
        return repr(value)
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'


def check_axes(axes: Sequence[Axis]) -> None:
    """Refuse no axes, or a key swept twice.

    Raises
    ------
    StudyError
        Naming the flag.
    """
    if not axes:
        raise StudyError("--param: give at least one --param or --values axis to sweep")
    seen: dict[str, str] = {}
    for axis in axes:
        if axis.key in seen:
            raise StudyError(f"{axis.flag}: {axis.key} is already swept by {seen[axis.key]}")
        seen[axis.key] = axis.flag


def grid(axes: Sequence[Axis]) -> list[Point]:
    """Every combination of the axes' grid values, the first axis varying slowest."""
    check_axes(axes)
    return [Point(index=i, values=dict(zip((a.key for a in axes), combo)))
            for i, combo in enumerate(itertools.product(*(a.grid() for a in axes)))]


def latin_hypercube(axes: Sequence[Axis], points: int, *, seed: int = 0) -> list[Point]:
    """``points`` points of a Latin hypercube over the axes (module docstring).

    Raises
    ------
    StudyError
        For fewer than one point, a negative seed or no axes.
    """
    check_axes(axes)
    if points < 1:
        raise StudyError(f"--lhs: must be at least 1 point (got {points})")
    if seed < 0:
        raise StudyError(f"--seed: must be a non-negative integer (got {seed})")
    unit = qmc.LatinHypercube(d=len(axes), rng=seed).random(points)
    columns = [axis.at(unit[:, j]) for j, axis in enumerate(axes)]
    return [Point(index=i, values={a.key: col[i] for a, col in zip(axes, columns)})
            for i in range(points)]
