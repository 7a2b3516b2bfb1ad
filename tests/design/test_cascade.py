"""The autopilot cascade: the torque normalisation against a hand computation from rotor
geometry and thrust coefficient, the mapping's closed forms and one PD mapped by hand, the
cascade with its filters off equal to the torque-level law it maps (poles to 1e-9), and the
feed-forward profile's timing relative to the trigger."""

from __future__ import annotations

import math

import numpy as np
import pytest

from recoilctl.study.build import build_controller, build_plant, design_candidates, kick
from recoilctl.design.autopilot.allocation import airframe, px4_normalised_mix, wrench_matrix
from recoilctl.design.autopilot.cascade import cascade
from recoilctl.design.autopilot.cascade_settings import CascadeSettings
from recoilctl.design.autopilot.mapping import AxisLaw, TorqueAttitude, to_cascade, torque_attitude
from recoilctl.design.kind import CandidateBase
from recoilctl.design.autopilot import cascade_ff_kind as cascade_ff
from recoilctl.design.laws.pid import planar_pid
from recoilctl.design.stability import require_stable
from recoilctl.linearize import linearize
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study

QUAD = "tests/cli/studies/quad3d_pd.toml"


@pytest.fixture(scope="module")
def planar():
    study = load_study()
    model = build_plant(study)
    return study, model, operating_point(model)


@pytest.fixture(scope="module")
def quad():
    study = load_study(QUAD)
    model = build_plant(study)
    return study, model, operating_point(model)


def test_px4_normalisation_of_the_default_iris_by_hand(planar):
    """Default study: an X with arms a = 0.13 m fore and aft, b = 0.22 m to the side, and
    rotors of CT = f_max / 2 = 7.07 N. B's moment rows are CT (-PY_i), CT PX_i, CT KM_i over
    four rotors of equal |PX|, |PY|, |KM|, mutually orthogonal, so B+ has the columns
    row / |row|^2: |pitch column|^2 = 1 / (4 CT^2 a^2) > |roll column|^2 (b > a), the scale is
    sqrt(1 / (4 CT^2 a^2) / 2) = 1 / (2 sqrt(2) CT a), and one unit of pitch torque is
    2 sqrt(2) CT a N m; the thrust columns' mean row norm is 1 / (4 CT): 4 CT N a unit."""
    _, model, _ = planar
    ct, a = 14.14 / 2, 0.13
    hand_torque = 2 * math.sqrt(2) * ct * a
    w = wrench_matrix(airframe(model), "px4")
    np.testing.assert_allclose(w, np.diag([4 * ct, hand_torque]), rtol=1e-12, atol=1e-12)
    mix, scale = px4_normalised_mix(airframe(model).rotors)
    np.testing.assert_allclose(scale[:3], [1 / hand_torque, 1 / hand_torque, 1 / (4 * ct * 0.06)],
                               rtol=1e-12)
    # ArduPilot's X: pitch factors +-cos 45 deg normalised to +-0.5, four motors at a.
    np.testing.assert_allclose(wrench_matrix(airframe(model), "ardupilot")[1, 1],
                               4 * 0.5 * ct * a, rtol=1e-12)


def test_quad3d_plus_normalisation_by_hand(quad):
    """quad3d's '+': two rotors per torque axis at L = 0.26 m, CT = k gamma_max: the roll and
    pitch columns of B+ have norm^2 2 / (2 CT L)^2, scale 1 / (2 CT L), a unit 2 CT L N m; yaw:
    4 rotors of moment ratio b/k, max of the column 1 / (4 CT b/k), a unit 4 CT b/k N m."""
    _, model, _ = quad
    p = model.params
    ct = p.k * p.gamma_max
    w = wrench_matrix(airframe(model), "px4")
    np.testing.assert_allclose(np.diag(w), [4 * ct, 2 * ct * p.L, 2 * ct * p.L,
                                            4 * ct * p.b / p.k], rtol=1e-12)
    np.testing.assert_allclose(w - np.diag(np.diag(w)), 0.0, atol=1e-12)


def test_one_pd_mapped_by_hand_to_px4_pitch(planar):
    """The default study's pitch PD (kp 2.1 N m/rad, kd 0.42 N m s/rad): MC_PITCH_P =
    kp / kd = 5, MC_PITCHRATE_P = kd / G_tau with G_tau = 2 sqrt(2) 7.07 0.13, I = D = 0,
    K = 1; the x terms are dropped and said so."""
    study, model, op = planar
    result = to_cascade(torque_attitude(build_controller(study, model, op).gain_table(),
                                        model, op), model, autopilot="px4")
    v = result.settings.values
    assert v["MC_PITCH_P"] == pytest.approx(5.0, rel=1e-12)
    assert v["MC_PITCHRATE_P"] == pytest.approx(0.42 / (2 * math.sqrt(2) * 7.07 * 0.13),
                                                rel=1e-12)
    assert (v["MC_PITCHRATE_I"], v["MC_PITCHRATE_D"], v["MC_PITCHRATE_K"]) == (0.0, 0.0, 1.0)
    assert result.residual == {"dropped": {"kp_x": 0.48, "kd_x": 0.51}}


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_closed_forms(quad, autopilot):
    """P-only rate loop: RATE_P K = kd / G_tau, ATT_P = kp / kd per axis; with integral action
    ATT_P is the larger root of kd A^2 - kp A + ki = 0 (PX4) and the cascade's torque law
    gives the design's gains back; complex zeros keep kp, kd and lower ki to kp^2/(4 kd)."""
    _, model, _ = quad
    g = np.diag(wrench_matrix(airframe(model), autopilot))[1:]
    laws = {"roll": AxisLaw(0.9, 0.0, 0.12), "pitch": AxisLaw(0.9, 0.0, 0.12),
            "yaw": AxisLaw(0.8, 0.0, 0.2)}
    v = to_cascade(TorqueAttitude(laws), model, autopilot=autopilot).settings.values
    for (axis, law), scale in zip(laws.items(), g):
        if autopilot == "px4":
            name = {"roll": "ROLL", "pitch": "PITCH", "yaw": "YAW"}[axis]
            assert v[f"MC_{name}RATE_P"] * v[f"MC_{name}RATE_K"] == pytest.approx(
                law.kd / scale, rel=1e-12)
            assert v[f"MC_{name}_P"] == pytest.approx(law.kp / law.kd, rel=1e-12)
        else:
            a = {"roll": "RLL", "pitch": "PIT", "yaw": "YAW"}[axis]
            assert v[f"ATC_RAT_{a}_P"] == pytest.approx(law.kd / scale, rel=1e-12)
            assert v[f"ATC_ANG_{a}_P"] == pytest.approx(law.kp / law.kd, rel=1e-12)
    pid = {a: AxisLaw(1.2, 2.0, 0.12) for a in laws}
    m = to_cascade(TorqueAttitude(pid), model, autopilot="px4")
    a_root = (1.2 + math.sqrt(1.2 ** 2 - 4 * 0.12 * 2.0)) / (2 * 0.12)
    assert m.settings.values["MC_PITCH_P"] == pytest.approx(a_root, rel=1e-12)
    for axis in ("roll", "pitch"):
        law = m.achieved[axis]
        np.testing.assert_allclose([law.kp, law.ki, law.kd], [1.2, 2.0, 0.12], rtol=1e-12)
    # On yaw the root (7.9 1/s) is above MC_YAW_P's documented 5: clipped, and said so.
    assert m.residual["clipped_to_range"] == {"MC_YAW_P": [pytest.approx(a_root), 5.0]}
    complex_zeros = to_cascade(TorqueAttitude({a: AxisLaw(0.5, 2.0, 0.12) for a in laws}),
                               model, autopilot="px4")
    assert complex_zeros.residual["pitch"]["ki"] == {"wanted": 2.0,
                                                     "matched": pytest.approx(0.5 ** 2 / 0.48)}


def test_without_filters_the_cascade_is_the_pid_it_maps(planar):
    """Filters off (IMU_GYRO_CUTOFF = 0), a PID with real zeros and a height PD: the mapped
    cascade's closed loop about trim has the PID's poles to 1e-9 (the tilt compensation of the
    thrust is second order at level trim)."""
    _, model, op = planar
    gains = {"kp_theta": 2.1, "ki_theta": 0.8, "kd_theta": 0.42, "kp_y": 19.6, "kd_y": 10.5}
    pid = planar_pid(model, op, gains=gains, rate_hz=250.0)
    mapped = to_cascade(torque_attitude(pid.gain_table(), model, op), model, autopilot="px4",
                        template={"IMU_GYRO_CUTOFF": 0.0})
    assert mapped.residual == {}
    ctrl = cascade(model, op, settings=mapped.settings, rate_hz=250.0)
    want = np.sort_complex(linearize(model, op, controller=pid).poles())
    got = np.sort_complex(linearize(model, op, controller=ctrl).poles())
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.max(np.abs(want)))


def test_attitude_loop_at_a_lower_rate_holds_its_set_point(planar):
    """attitude_rate_hz = rate_hz / 2: the rate set-point is recomputed every other sample and
    held in between; a rate that does not divide the rate loop's is refused."""
    _, model, op = planar
    ctrl = cascade(model, op, settings=CascadeSettings(attitude_rate_hz=125.0), rate_hz=250.0)
    x = np.array(op.x, float)
    x[model.state_index("theta")] = 0.01
    z = ctrl.initial_internal()
    _, z1 = ctrl.step(0.0, x, z)
    held = z1[-1]
    x[model.state_index("theta")] = 0.02
    _, z2 = ctrl.step(0.004, x, z1)
    assert z2[-1] == held
    _, z3 = ctrl.step(0.008, x, z2)
    assert z3[-1] == pytest.approx(2 * held)
    with pytest.raises(ValueError, match="attitude_rate_hz 100"):
        cascade(model, op, settings=CascadeSettings(attitude_rate_hz=100.0), rate_hz=250.0)


def test_profile_moves_with_the_trigger(planar):
    """A shot commanded 10 ms later plays the same profile 10 ms later, sample for sample; it
    starts the MPC's horizon before the trigger and is not zero there (the pre-shot lead)."""
    study, model, op = planar
    base = CandidateBase(model=model, op=op, rate_hz=250.0, pulse=study.launcher.pulse,
                         recoil_input=kick(study, model),
                         tuned={"kp_theta": 2.1, "kd_theta": 0.42, "kp_y": 19.6, "kd_y": 10.5})
    factory = cascade_ff.candidates(base)["cascade-ff"]
    early, late = factory((0.5,), 0.0), factory((0.51,), 0.0)
    ff_early, ff_late = early.feedforward, late.feedforward
    times = np.arange(0.0, 1.5, 0.0005)
    np.testing.assert_array_equal([ff_early.at(t) for t in times],
                                  [ff_late.at(t + 0.01) for t in times])
    lead = ff_early.lead / ff_early.rate_hz
    assert lead == pytest.approx(60 / 250)
    assert np.all(ff_early.at(0.5 - lead - 1e-4) == 0.0)
    assert np.max(np.abs([ff_early.at(t)[1] for t in np.arange(0.5 - lead, 0.5, 0.004)])) > 0.1
    # The controller plays it at its samples: the same command 10 ms later.
    x = np.asarray(op.x, float)
    u_early = early.step(0.496, x, early.initial_internal())[0]
    u_late = late.step(0.506, x, late.initial_internal())[0]
    np.testing.assert_allclose(u_early, u_late, rtol=1e-12)


def test_on_the_sprung_launcher_plant_the_cascade_holds_the_vehicles_pitch(tmp_path):
    """planar6dof aims its sprung launcher (``phi``); the main job's cascade of Bryson's LQR
    holds the vehicle's pitch ``theta`` at trim, and its closed loop about hover is stable."""
    path = tmp_path / "sprung.toml"
    path.write_text('[plant]\nmodel = "planar6dof"\n\n[launcher]\npreset = "thesis-32acp"\n\n'
                    '[scenario]\nt_end = 3.0\nshots = [0.5]\n')
    study = load_study(path)
    model = build_plant(study)
    op = operating_point(model)
    ctrl = design_candidates(study, model, op, tuned=None)["cascade-lqr"]((0.5,), 0.0)
    assert model.aim == ("phi",) and ctrl.attitude_states == ("theta",)
    x = np.asarray(op.x, dtype=float)
    np.testing.assert_array_equal(ctrl.attitude_command(x, ctrl.initial_internal()),
                                  [x[model.state_index("theta")]])
    require_stable(linearize(model, op, controller=ctrl))
