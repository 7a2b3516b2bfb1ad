"""The spreads a campaign draws the true world from, and the defaults a user gets without any.

A campaign (``[campaign]`` in a study) names study keys and how each varies from sample to
sample. A value may be written as

* ``{normal = [mean, std]}``, ``{uniform = [low, high]}``,
  ``{truncnormal = [mean, std, low, high]}``, ``{lognormal = [median, sigma]}`` (of the
  logarithm: the median times :math:`e^{\\sigma Z}`),
* a list of values to draw from with equal probability,
* a spread about the study's own value, uniform: ``"±10 %"`` (relative) or ``"±0.01"``
  (absolute, in the key's SI unit),
* a number: the value for every sample.

Every key is drawn from its own stream under the sample's seed: the ``sample``-th child of
``SeedSequence(seed).spawn`` (``spawn_key=(sample,)``), extended by the key's SHA-256 words,
so a sample's world does not depend on how many samples there are or on which worker draws it,
and no two keys share a stream.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from scipy.stats import norm, truncnorm

KINDS = ("normal", "uniform", "truncnormal", "lognormal")
_ARITY = {"normal": 2, "uniform": 2, "truncnormal": 4, "lognormal": 2}
PLANNED_MASS = 0.99
"""Probability inside the interval :meth:`Distribution.span` gives an unbounded distribution."""
_SPREAD = re.compile(r"^\s*(?:±|\+/-|\+-)\s*([0-9.eE+-]+)\s*(%?)\s*$")


class DistributionError(ValueError):
    """A distribution is malformed; the message says why (the caller adds the key)."""


@dataclass(frozen=True)
class Distribution:
    """How one study key varies over a campaign's samples (module docstring).

    Parameters
    ----------
    kind : str
        ``normal``, ``uniform``, ``truncnormal``, ``lognormal``, ``choice``, ``spread`` (about
        the study's value) or ``fixed``.
    args : tuple of float
        The kind's numbers: mean and std; low and high; mean, std, low and high; median and
        sigma; the values to choose from; the half-width; the value.
    relative : bool
        For a spread: the half-width is a fraction of the study's value.
    source : str
        Where the numbers come from (the defaults cite theirs).
    """

    kind: str
    args: tuple[float, ...]
    relative: bool = False
    source: str = ""

    def draw(self, rng: np.random.Generator, nominal: float) -> float:
        """One value, with the study's value ``nominal`` for spreads."""
        a = self.args
        if self.kind == "fixed":
            return a[0]
        if self.kind == "choice":
            return a[int(rng.integers(len(a)))]
        if self.kind == "spread":
            half = a[0] * abs(nominal) if self.relative else a[0]
            return float(rng.uniform(nominal - half, nominal + half))
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.kind == "lognormal":
            return float(a[0] * math.exp(a[1] * rng.standard_normal()))
        mean, std, low, high = a
        return float(truncnorm.rvs((low - mean) / std, (high - mean) / std, loc=mean,
                                   scale=std, random_state=rng))

    def span(self, nominal: float) -> tuple[float, float]:
        """The interval a design plans against: the support, or the central
        :data:`PLANNED_MASS` of an unbounded distribution (``nominal`` for spreads)."""
        a = self.args
        if self.kind == "fixed":
            return a[0], a[0]
        if self.kind == "choice":
            return min(a), max(a)
        if self.kind == "spread":
            half = a[0] * abs(nominal) if self.relative else a[0]
            return nominal - half, nominal + half
        if self.kind in ("uniform", "truncnormal"):
            return a[-2], a[-1]
        z = float(norm.ppf((1.0 + PLANNED_MASS) / 2.0))
        if self.kind == "normal":
            return a[0] - z * a[1], a[0] + z * a[1]
        return a[0] * math.exp(-z * a[1]), a[0] * math.exp(z * a[1])

    def describe(self) -> str:
        """The distribution as it was written (for reports and records)."""
        if self.kind == "spread":
            return f"±{self.args[0] * 100:g} %" if self.relative else f"±{self.args[0]:g}"
        if self.kind == "fixed":
            return f"{self.args[0]:g}"
        if self.kind == "choice":
            return "one of " + ", ".join(f"{v:g}" for v in self.args)
        return f"{self.kind}({', '.join(f'{v:g}' for v in self.args)})"


def _numbers(values: Any, count: int | None, kind: str) -> tuple[float, ...]:
    if not isinstance(values, list) or (count is not None and len(values) != count) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in values):
        need = f"{count} numbers" if count else "numbers"
        raise DistributionError(f"{kind} takes a list of {need} (got {values!r})")
    return tuple(float(v) for v in values)


def parse(value: Any) -> Distribution:
    """A distribution from its TOML form (module docstring).

    Raises
    ------
    DistributionError
        For an unknown form, a wrong number of arguments, or parameters out of range.
    """
    if isinstance(value, bool):
        raise DistributionError(f"must be a distribution, a list, a spread or a number "
                                f"(got {value!r})")
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise DistributionError(f"must be finite (got {value!r})")
        return Distribution("fixed", (float(value),))
    if isinstance(value, list):
        if not value:
            raise DistributionError("a list to draw from needs at least one value")
        return Distribution("choice", _numbers(value, None, "a list to draw from"))
    if isinstance(value, str):
        match = _SPREAD.match(value)
        try:
            half = float(match.group(1)) if match else math.nan
        except ValueError:
            half = math.nan
        if not match or not half >= 0:
            raise DistributionError(f"a spread reads \"±10 %\" or \"±0.01\" (got {value!r})")
        relative = match.group(2) == "%"
        return Distribution("spread", (half / 100 if relative else half,), relative=relative)
    if not isinstance(value, dict) or len(value) != 1 or next(iter(value)) not in KINDS:
        raise DistributionError(f"must be one of {{{' | '.join(f'{k} = [...]' for k in KINDS)}}},"
                                f" a list, a spread or a number (got {value!r})")
    kind, raw = next(iter(value.items()))
    args = _numbers(raw, _ARITY[kind], kind)
    if kind in ("normal", "lognormal") and not args[1] > 0:
        raise DistributionError(f"{kind}: the spread must be > 0 (got {args[1]!r})")
    if kind == "lognormal" and not args[0] > 0:
        raise DistributionError(f"lognormal: the median must be > 0 (got {args[0]!r})")
    if kind == "uniform" and not args[0] <= args[1]:
        raise DistributionError(f"uniform: low must not exceed high (got {list(args)})")
    if kind == "truncnormal" and not (args[1] > 0 and args[2] < args[3]):
        raise DistributionError(f"truncnormal: needs std > 0 and low < high (got {list(args)})")
    return Distribution(kind, args)


def sample_rng(seed: int, sample: int, key: str) -> np.random.Generator:
    """The stream ``key`` of sample ``sample`` (module docstring)."""
    # The key enters as its whole SHA-256 digest (eight 32-bit words): keys that share a
    # prefix, such as plant.params.m and plant.params.I, draw independent streams.
    words = np.frombuffer(hashlib.sha256(key.encode()).digest(), dtype="<u4").tolist()
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(sample, *words)))


def draw(distributions: Mapping[str, Distribution], nominal: Mapping[str, float], *,
         seed: int, sample: int) -> dict[str, float]:
    """Sample ``sample``'s value of every key (``nominal`` holds the study's values)."""
    return {key: dist.draw(sample_rng(seed, sample, key), nominal[key])
            for key, dist in sorted(distributions.items())}


def scenario_seed(seed: int, sample: int) -> int:
    """The seed of sample ``sample``'s own scenario (its trigger jitter and sensor noise)."""
    return int(sample_rng(seed, sample, "scenario.seed").integers(2 ** 31))
