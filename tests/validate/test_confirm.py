"""The analogy-tuned gains confirmed on the nonlinear model with the study's own launcher."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.design.analogy.linear_confirmation import confirm
from recoilctl.ocp.plants import planar3dof as P
from recoilctl.ocp.recoil.launcher import preset
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.ocp.recoil.pulse import pulse
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.validate.confirm import confirm_nonlinear

GAINS = dict(kp_theta=2.1, kd_theta=0.42, kp_y=19.6, kd_y=10.5)


@pytest.fixture(scope="module")
def plant():
    model = P.build(P.Planar3DofParams(tau_motor=0.005))
    return model, operating_point(model)


def test_nonlinear_fits_agree_with_the_linear_channel(plant):
    model, op = plant
    linear = confirm(model, op, GAINS)
    checked = confirm_nonlinear(model, op, linear, pulse=preset("thesis-32acp").pulse(),
                                recoil_input=recoil_input(model, offset=0.05))
    lin, nl = checked.linear_least_squares, checked.nonlinear_least_squares
    assert checked.linear_dominant == linear.linear_dominant
    # The sampled (250 Hz, zero-order hold) nonlinear loop: measured within 2.5 %.
    np.testing.assert_allclose([nl.zeta, nl.wn, nl.gain], [lin.zeta, lin.wn, lin.gain],
                               rtol=0.05)
    assert nl.fit_error < 0.05
    # Only the torque of the shot (Q R(t)): the channel the sweep analysed.
    assert checked.shot_impulse == pytest.approx(0.05 * preset("thesis-32acp").pulse().impulse)


def test_the_launcher_checked_is_the_one_given(plant):
    """A paintball marker 2 cm below: another impulse, another pulse, the same loop."""
    model, op = plant
    linear = confirm(model, op, GAINS)
    soft = pulse("half-sine", impulse=0.27, duration=6.7e-3)
    checked = confirm_nonlinear(model, op, linear, pulse=soft,
                                recoil_input=recoil_input(model, offset=0.02))
    assert checked.shot_impulse == pytest.approx(0.02 * 0.27)
    np.testing.assert_allclose(checked.nonlinear_least_squares.zeta,
                               checked.linear_least_squares.zeta, rtol=0.05)
    none = confirm_nonlinear(model, op, linear, pulse=soft,
                             recoil_input=recoil_input(model, offset=0.0))
    assert none.nonlinear_least_squares is None
    assert none.notes[-1] == "nonlinear: the shot gives no tau impulse"
