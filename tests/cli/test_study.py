"""The study loader: the built-in default, overrides, and the launcher/scenario sections."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recoilctl.ocp.planar3dof import Planar3DofParams
from recoilctl.study import StudyError, load_study


def test_default_study_restates_the_documented_plant_defaults():
    study = load_study()
    assert study.plant.model == "planar3dof"
    assert study.plant.params == Planar3DofParams()
    assert study.source == "built-in default study"


def test_default_study_launcher_is_the_thesis_pistol_5cm_below():
    launcher = load_study().launcher
    assert launcher.preset == "thesis-32acp"
    assert launcher.offset == 0.05
    assert 1.2 < launcher.pulse.impulse < 1.45
    assert launcher.pulse.duration < 1e-3


def test_overrides_are_parsed_as_toml_values():
    study = load_study(None, ("plant.params.m=2.5", "controller.gains.ki_theta=0.1",
                              "scenario.shots=[0.2, 0.4]"))
    assert study.plant.params.m == 2.5
    assert study.controller.gains["ki_theta"] == 0.1
    assert study.scenario.shots == (0.2, 0.4)


def test_override_of_unknown_key_names_it():
    with pytest.raises(StudyError, match=r"^plant\.params\.mass: unknown key"):
        load_study(None, ("plant.params.mass=2",))


def test_override_without_value_is_rejected():
    with pytest.raises(StudyError, match="expected dotted.key=value"):
        load_study(None, ("plant.params.m",))


def test_explicit_pulse(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[plant]\nmodel = "planar3dof"\n[launcher]\nimpulse = 0.5\n'
                    'duration = 0.002\nshape = "half-sine"\noffset = 0.03\n')
    study = load_study(path)
    assert study.launcher.pulse.shape == "half-sine"
    np.testing.assert_allclose(study.launcher.pulse.impulse, 0.5, rtol=1e-12)
    assert study.controller is None


def test_table_pulse_is_resolved_relative_to_the_study(tmp_path):
    (tmp_path / "kick.csv").write_text("time_s,force_N\n0,0\n0.0002,3000\n0.0004,0\n")
    path = tmp_path / "s.toml"
    path.write_text('[plant]\nmodel = "planar3dof"\n[launcher]\nshape = "table"\n'
                    'table = "kick.csv"\n')
    np.testing.assert_allclose(load_study(path).launcher.pulse.impulse, 0.6, rtol=1e-12)


def test_study_values_are_immutable():
    study = load_study()
    with pytest.raises(dataclasses.FrozenInstanceError):
        study.plant = None  # type: ignore[misc]
    with pytest.raises(TypeError):
        study.controller.gains["kp_theta"] = 1.0  # type: ignore[index]
