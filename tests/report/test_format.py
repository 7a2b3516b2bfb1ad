"""The report's one number format and the cells it builds from nested settings."""

from __future__ import annotations

import pytest

from recoilctl.report.format import flatten, format_value, polynomial


@pytest.mark.parametrize("value, text", [
    (0.047829, "0.0478"), (10.343, "10.3"), (1455.14, "1455"), (0.05, "0.0500"),
    (-2.5728, "-2.57"), (20000.0, "2.00e+04"), (0.00059285, "5.93e-04"), (0.0, "0"),
    (-0.0, "0"), (5, "5"), (True, "yes"), (False, "no"), (None, "\u2014"), ("ok", "ok")])
def test_number_format_has_three_significant_digits(value, text):
    assert format_value(value) == text


def test_flatten_names_each_leaf_by_its_path():
    data = {"a": {"b": 1.5, "c": [1, None]}, "d": {}}
    assert flatten(data) == [("a.b", "1.50"), ("a.c", "[1, \u2014]"), ("d", "{}")]
    assert flatten(data, leaf=repr) == [("a.b", "1.5"), ("a.c", "[1, None]"), ("d", "{}")]


@pytest.mark.parametrize("coeffs, text", [
    ([0.459, 22.9, -291.0, 1455.0], "0.459 s^3 + 22.9 s^2 - 291 s + 1455"),
    ([-1.0, 0.0, 2.0], "-1.00 s^2 + 2.00"), ([0.0, 0.0], "0")])
def test_polynomial_reads_highest_power_first(coeffs, text):
    assert polynomial(coeffs) == text
