"""A design's status: how its single shot went and which later scenarios failed; a design
whose later scenario failed is drawn as the stable design it was through the single shot."""

from __future__ import annotations

import copy

import pytest

from recoilctl.report import attitude_figure, parse_status


@pytest.mark.parametrize("text, ok, held, later", [
    ("ok", True, True, ()), ("unstable", False, False, ()), ("failed", False, False, ()),
    (None, False, False, ()), ("failed: burst", False, True, ("burst",)),
    ("failed: jitter 5 ms, burst", False, True, ("jitter 5 ms", "burst"))])
def test_status_says_whether_the_single_shot_held(text, ok, held, later):
    status = parse_status(text)
    assert (status.ok, status.single_shot_held, status.failed_scenarios) == (ok, held, later)


@pytest.mark.parametrize("status, style", [("failed: burst", "-"), ("unstable", "--")])
def test_a_later_failure_is_drawn_solid_an_unstable_shot_dashed(results, status, style):
    data = copy.deepcopy(results)
    data["designs"]["mpc_preview"]["status"] = status
    (ax,) = attitude_figure(data, every=True).axes
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "mpc_preview"]
    assert line.get_linestyle() == style
