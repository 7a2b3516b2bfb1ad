"""The one definition of a campaign's statistics, against numpy and hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.validate.statistics import probability, quantile, statistics


def test_a_quantile_is_numpys_linear_interpolation_over_every_sample():
    rng = np.random.default_rng(2)
    for n in (1, 2, 7, 20, 101):
        v = rng.normal(size=n).tolist()
        for percent in (0.0, 5.0, 37.5, 50.0, 95.0, 100.0):
            assert quantile(v, percent) == pytest.approx(np.percentile(v, percent),
                                                         rel=1e-14, abs=1e-15)


def test_a_sample_without_a_value_ranks_above_every_value():
    """Four samples, one without a value, sorted 1, 2, 3, (missing): h = q * 3. The median
    (h = 1.5) lies between 2 and 3; the 60 % quantile (h = 1.8) too; the 70 % (h = 2.1)
    reaches the missing sample and is missing; h = 2 exactly is the largest value; the 5 %
    (h = 0.15) is 1.15."""
    v = [3.0, None, 1.0, 2.0]
    assert quantile(v, 50) == pytest.approx(2.5, rel=1e-15)
    assert quantile(v, 60) == pytest.approx(2.8, rel=1e-14)
    assert quantile(v, 100 * 2 / 3) == pytest.approx(3.0, rel=1e-14)
    assert quantile(v, 70) is None
    assert quantile([None, None], 5) is None and quantile([], 50) is None
    s = statistics(v)
    assert s == {"mean": 2.0, "std": pytest.approx(np.std([1.0, 2.0, 3.0]), rel=1e-15),
                 "p05": pytest.approx(1.15, rel=1e-14), "p50": pytest.approx(2.5, rel=1e-15),
                 "p95": None, "max": None, "n": 3}
    assert statistics([None]) is None


def test_a_probability_counts_a_sample_not_flown_as_a_miss():
    assert probability([True, False, None, True]) == 0.5
    assert probability([np.True_, np.False_]) == 0.5
    assert probability([]) is None
