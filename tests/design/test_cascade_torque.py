"""The cascade's torque on a hexacopter X against a hand computation: an attitude error
through the attitude P and the rate P (filters, I, D and FF off), the normalised command
through each autopilot's allocation, and the rotors' torque about the centre of mass
summed by hand from the rotor geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from recoilctl.design.autopilot.cascade import cascade
from recoilctl.design.autopilot.cascade_settings import CascadeSettings
from recoilctl.ocp.plants.multirotor import MultirotorParams, build, rotors_of
from recoilctl.ocp.plants.trim import operating_point

PHI = 0.01
"""Roll of the vehicle [rad]; the set-point is level."""
PX4 = {"MC_ROLL_P": 6.5, "MC_ROLLRATE_P": 0.15, "MC_ROLLRATE_I": 0.0, "MC_ROLLRATE_D": 0.0,
       "MC_ROLLRATE_FF": 0.0, "MC_ROLLRATE_K": 1.0, "MC_PITCHRATE_I": 0.0,
       "MC_PITCHRATE_D": 0.0, "MC_YAWRATE_I": 0.0, "IMU_GYRO_CUTOFF": 0.0,
       "MC_YAW_TQ_CUTOFF": 0.0}
ARDUPILOT = {"ATC_ANG_RLL_P": 4.5, "ATC_RAT_RLL_P": 0.135, "ATC_RAT_RLL_I": 0.0,
             "ATC_RAT_RLL_D": 0.0, "ATC_RAT_RLL_FF": 0.0, "ATC_RAT_RLL_FLTE": 0.0, "ATC_RAT_PIT_I": 0.0, "ATC_RAT_PIT_D": 0.0,
             "ATC_RAT_YAW_I": 0.0, "ATC_RAT_YAW_D": 0.0, "INS_GYRO_FILTER": 0.0}


def _wrench(model, u):
    """Thrust [N] and torque about the centre of mass [N m] of rotor commands ``u``, summed
    rotor by rotor: F_i = k_i u_i a_i, tau_i = r_i x F_i - s_i km_i F_i (FLU)."""
    thrust, torque = np.zeros(3), np.zeros(3)
    for r, gamma in zip(rotors_of(model.params), u):
        force = r.k * gamma * np.asarray(r.axis)
        thrust += force
        torque += np.cross(r.position, force) - r.spin * r.km * force
    return thrust, torque


@pytest.mark.parametrize("autopilot, values, att_p, rate_p, scale", [
    # PX4 (ControlAllocationPseudoInverse normalisation): roll torque per unit command
    # 1 / s_rp with s_rp = sqrt(|M_0|^2 / (n/2)), |M_0|^2 = 1 / (CT^2 l^2 sum sin^2 a) for the
    # six rotors at a = 30, 90, ... deg: sum sin^2 a = 3, so 3 CT l.
    ("px4", PX4, 6.5, 0.15, 3.0),
    # ArduPilot (normalise_rpy_factors): roll factor -sin(a) scaled to a largest magnitude
    # of 0.5; torque per unit command sum 0.5 sin^2(a) CT l = 1.5 CT l.
    ("ardupilot", ARDUPILOT, 4.5, 0.135, 1.5),
])
def test_hexa_roll_torque_by_hand(autopilot, values, att_p, rate_p, scale):
    model = build(MultirotorParams(frame="hexa-x", tau_motor=0.0))
    op = operating_point(model)
    ctrl = cascade(model, op, settings=CascadeSettings(autopilot=autopilot, values=values),
                   rate_hz=250.0)
    x = op.x.copy()
    x[model.state_index("phi")] = PHI
    z = ctrl.initial_internal()
    if autopilot == "px4":
        # Quaternion error of roll PHI to level: q_e = (cos(PHI/2), -sin(PHI/2), 0, 0), so
        # the roll error is -2 sin(PHI/2); rate set-point att_p times it, the rate 0.
        command = rate_p * att_p * (-2.0 * math.sin(PHI / 2))
    else:
        # The thrust-vector error of a pure roll is -PHI; the rate loop takes the rate
        # target of the previous tick, its filter's state here set to it.
        command = rate_p * att_p * -PHI
        z[[s.name for s in ctrl.internal_states].index("roll_target_lp")] = att_p * -PHI
    u, _ = ctrl.step(0.0, x, z)
    p = model.params
    ct, arm = p.k * p.gamma_max, p.arm
    thrust, torque = _wrench(model, u)
    assert torque[0] == pytest.approx(scale * ct * arm * command, rel=1e-9)
    assert abs(torque[1]) < 1e-9 * abs(torque[0]) and abs(torque[2]) < 1e-9 * abs(torque[0])
    # Collective: the trim thrust over the tilt's cosine (the height loop at its set-point).
    assert thrust[2] == pytest.approx(p.m * p.g / math.cos(PHI), rel=1e-9)
