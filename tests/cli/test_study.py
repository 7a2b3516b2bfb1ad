"""The study loader: the built-in default, overrides, and the launcher/scenario sections."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from recoilctl.ocp.plants.planar3dof import Planar3DofParams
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


def _study(tmp_path, scenario: str, controller: str = ""):
    path = tmp_path / "s.toml"
    path.write_text('[plant]\nmodel = "planar3dof"\n[launcher]\npreset = "thesis-32acp"\n'
                    f'offset = 0.05\n{controller}[scenario]\n{scenario}')
    return load_study(path)


def test_burst_expands_into_shot_times(tmp_path):
    spec = _study(tmp_path, "t_end = 5.0\nburst = {start = 0.5, count = 10, interval = 0.4}\n"
                  ).scenario
    np.testing.assert_allclose(spec.shots, 0.5 + 0.4 * np.arange(10), rtol=1e-12)
    assert spec.burst["count"] == 10


@pytest.mark.parametrize("text, message", [
    ("burst = {start = 0.5, count = 3, interval = 0.4}\nshots = [0.5]\n",
     "scenario.burst: give either shots or burst"),
    ("burst = {start = 0.5, count = 0, interval = 0.4}\n",
     "scenario.burst.count: must be a positive integer"),
    ("burst = {start = 0.5, count = 20, interval = 0.4}\n",
     "scenario.burst: the last shot at 8.1 s is after t_end"),
    ("burst = {start = 0.5, interval = 0.4}\n", "scenario.burst.count: missing"),
    ("trigger_jitter = -0.001\n", "scenario.trigger_jitter: must be >= 0"),
    ("sensor_noise = {theta = -1.0}\n", "scenario.sensor_noise.theta: must be >= 0"),
    ("reference = {x_dot = 1.0}\n", "scenario.reference.x_dot: unknown key"),
    ("seed = 1.5\n", "scenario.seed: must be a non-negative integer"),
    ("shots = [0.5, 0.5]\n", "scenario.shots[1]: shot times must be in increasing order"),
])
def test_bad_scenarios_name_the_key(tmp_path, text, message):
    with pytest.raises(StudyError, match=re.escape(message)):
        _study(tmp_path, text)


def test_build_scenario_applies_initial_state_and_launcher(tmp_path):
    from recoilctl.ocp.plants.trim import operating_point
    from recoilctl.study.build import build_controller, build_plant, build_scenario

    study = _study(tmp_path, "initial = {theta_dot = 1.745}\ntrigger_jitter = 0.002\n",
                   '[controller]\nkind = "pid"\nrate_hz = 500\nsaturate = true\n'
                   '[controller.gains]\nkp_theta = 2.0\n')
    model = build_plant(study)
    op = operating_point(model)
    sc = build_scenario(study, model, op)
    assert sc.x0[model.state_index("theta_dot")] == 1.745
    assert sc.x0[model.state_index("F1_act")] == pytest.approx(op.u[0])
    np.testing.assert_allclose(sc.recoil_input, [0.0, 1.0, 0.05])
    assert sc.trigger_jitter == 0.002
    ctrl = build_controller(study, model, op)
    assert ctrl.rate_hz == 500 and ctrl.settings.saturate


def test_state_feedback_designs_from_the_study(tmp_path):
    from recoilctl.ocp.plants.trim import operating_point
    from recoilctl.study.build import build_controller, build_plant

    lqr_study = load_study(None, ("controller.gains={}", "controller.kind=lqr",
                                  'controller.integral=["x"]',
                                  "controller.weights={Q={theta=3283, x=100, y=100, int_x=10}, "
                                  "R={F1=0.25, F2=0.25}}"))
    model = build_plant(lqr_study)
    op = operating_point(model)
    ctrl = build_controller(lqr_study, model, op)
    assert ctrl.kind == "lqr" and [s.name for s in ctrl.internal_states] == ["int_x"]
    poles = [-50, -50, -12, -12, [-4, 3], [-4, -3], -2, -2.5]
    place_study = load_study(None, ("controller.gains={}", "controller.kind=place",
                                    f"controller.poles={poles}"))
    placed = build_controller(place_study, model, op)
    achieved = np.sort_complex(np.log(placed.gain_table().extra["closed_loop_poles"]["real"]
                                      + 1j * np.array(placed.gain_table().extra[
                                          "closed_loop_poles"]["imag"])) * 250.0)
    target = np.sort_complex(np.array([-50, -50, -12, -12, -4 + 3j, -4 - 3j, -2, -2.5]))
    np.testing.assert_allclose(achieved, target, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("settings, message", [
    (("controller.gains={}", "controller.kind=place"), "controller.poles: missing"),
    (("controller.gains={}", "controller.kind=place", "controller.poles=[-5]"),
     "controller: poles: the plant has 8 states"),
    (("controller.gains={}", "controller.kind=lqr", "controller.weights={Q={theta=-1}}"),
     "controller.weights.Q.theta: must be >= 0"),
    # Switching the kind drops the file's pid gains (issue 8, defect 3); a gain given for a
    # kind that takes none is still an error.
    (("controller.kind=lqr", "controller.gains.kp_theta=3"),
     "controller.gains.kp_theta: kind 'lqr' takes no gains"),
])
def test_bad_state_feedback_settings(settings, message):
    from recoilctl.ocp.plants.trim import operating_point
    from recoilctl.study.build import build_controller, build_plant

    with pytest.raises(StudyError, match=re.escape(message)):
        study = load_study(None, settings)
        model = build_plant(study)
        build_controller(study, model, operating_point(model))


def test_requirements_default_and_follow_the_scenarios_recovery_tolerance():
    study = load_study(None)
    assert study.requirements.as_dict() == {"exit_tol_deg": 0.05, "station_m": 0.3,
                                            "max_tilt_deg": 20.0, "recovery_tol_deg": 0.5}
    tighter = load_study(None, ("scenario.recovery_tol_deg=0.2", "requirements.station_m=0.5"))
    assert tighter.requirements.recovery_tol_deg == 0.2
    assert tighter.requirements.station_m == 0.5
    own = load_study(None, ("scenario.recovery_tol_deg=0.2", "requirements.recovery_tol_deg=1"))
    assert own.requirements.recovery_tol_deg == 1.0
    with pytest.raises(StudyError, match="requirements.max_tilt_deg: must be a number"):
        load_study(None, ('requirements.max_tilt_deg="steep"',))
