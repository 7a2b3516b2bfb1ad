"""Thesis Fig. 5.6 presets: structure and ratios kept, scaled from an SI reference."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.design.controller import ControllerError
from recoilctl.design.laws.presets import (PRESETS, THESIS_CONFIGURATIONS, preset_gains,
                                           reference_gains)

REF = {"kp_theta": 2.0, "kd_theta": 0.5, "ki_theta": 1.0, "kp_x": 0.4, "kd_x": 0.3,
       "kp_y": 19.6}


def test_six_configurations_with_the_published_results():
    assert [c.experiment for c in THESIS_CONFIGURATIONS] == [1, 2, 3, 4, 5, 6]
    assert [c.precision_deg for c in THESIS_CONFIGURATIONS] == [8.5, 8.0, 5.166, 3.044, 3.348,
                                                                3.025]
    assert [c.settling_time_s for c in THESIS_CONFIGURATIONS] == [1.7, 1.8, 1.8, 1.9, 0.5, 0.41]


def test_configuration_6_reproduces_the_reference():
    assert preset_gains("thesis-pid-pdx-6", REF) == REF


def test_presets_keep_the_thesis_ratios_and_structure():
    pd1 = preset_gains("thesis-pd-1", REF)
    assert pd1["kp_theta"] == pytest.approx(REF["kp_theta"] * 10 / 100)
    assert pd1["kd_theta"] == pytest.approx(REF["kd_theta"] * 0.1 / 0.5)
    assert pd1["ki_theta"] == pd1["kp_x"] == pd1["kd_x"] == 0.0
    assert pd1["kp_y"] == REF["kp_y"]  # loops the thesis rig did not have pass through
    pid3 = preset_gains("thesis-pid-3", REF)
    assert pid3["ki_theta"] == pytest.approx(REF["ki_theta"] * 0.005 / 0.05)
    px5 = preset_gains("thesis-pid-px-5", REF)
    assert px5["kp_x"] == REF["kp_x"] and px5["kd_x"] == 0.0


def test_unknown_preset_and_incomplete_reference_are_rejected():
    with pytest.raises(ControllerError, match="unknown PID preset"):
        preset_gains("thesis-7", REF)
    with pytest.raises(ControllerError, match="kd_x"):
        preset_gains("thesis-pd-1", {k: v for k, v in REF.items() if k != "kd_x"})


def test_reference_gains_closed_form():
    inertia, g = 0.0331, 9.81
    ref = reference_gains(2.0, 0.5, inertia=inertia, g=g)
    w = np.sqrt(2.0 / inertia)
    assert ref["ki_theta"] == pytest.approx(0.1 * w * 2.0, rel=1e-12)
    # the outer loop x'' = -g (kp_x x + kd_x x') / kp_theta is critically damped at w/5
    a = g / 2.0
    wn = np.sqrt(a * ref["kp_x"])
    assert wn == pytest.approx(w / 5, rel=1e-12)
    assert a * ref["kd_x"] / (2 * wn) == pytest.approx(1.0, rel=1e-12)
    assert set(PRESETS) >= {"thesis-pd-1", "thesis-pid-pdx-6"}
