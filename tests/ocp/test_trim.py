"""Trim of every plant: hover residual at round-off, clear failures when it cannot exist."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recoilctl.ocp.plants import planar3dof, planar6dof, quad3d, rig2d
from recoilctl.ocp.plants.trim import TrimError, operating_point

PLANTS = {
    "planar3dof": (planar3dof.build, planar3dof.Planar3DofParams()),
    "quad3d": (quad3d.build, quad3d.Quad3dParams()),
    "planar6dof": (planar6dof.build, planar6dof.Planar6DofParams()),
    "rig2d": (rig2d.build, rig2d.Rig2dParams()),
}


@pytest.mark.parametrize("tau_motor", [0.0, 0.02])
@pytest.mark.parametrize("name", PLANTS)
def test_hover_residual_at_round_off(name, tau_motor):
    build, params = PLANTS[name]
    model = build(dataclasses.replace(params, tau_motor=tau_motor))
    op = operating_point(model)
    assert op.residual < 1e-8
    assert np.max(np.abs(model.xdot(op.x, op.u))) == pytest.approx(op.residual, abs=1e-15)
    assert np.all(op.u >= model.u_min) and np.all(op.u <= model.u_max)
    fixed = [i for i, n in enumerate(model.state_names()) if n not in model.trim_free]
    np.testing.assert_array_equal(op.x[fixed], 0.0)


def test_quad3d_hovers_at_any_height_and_heading():
    model = quad3d.build(quad3d.Quad3dParams())
    op = operating_point(model, state={"z": 12.0, "psi": 0.7})
    assert op.as_dict()["x"]["z"] == 12.0 and op.as_dict()["x"]["psi"] == 0.7
    assert op.residual < 1e-8


@pytest.mark.parametrize("name, weak", [
    ("planar3dof", {"f_max": 0.45 * 2.18 * 9.81}),
    ("quad3d", {"gamma_max": 0.225 * 2.18 * 9.81 / 5.84e-6}),
    ("planar6dof", {"f_max": 0.45 * 2.18 * 9.81}),
])
def test_thrust_below_weight_raises_trim_error(name, weak):
    build, params = PLANTS[name]
    model = build(dataclasses.replace(params, **weak))
    assert model.thrust_to_weight == pytest.approx(0.9, rel=1e-12)
    with pytest.raises(TrimError, match=rf"{name} has no equilibrium .* thrust-to-weight "
                                        r"ratio is 0\.9"):
        operating_point(model)


@pytest.mark.parametrize("name", PLANTS)
def test_unknown_state_name_raises(name):
    build, params = PLANTS[name]
    with pytest.raises(TrimError, match=r"unknown state\(s\) \['altitude'\]"):
        operating_point(build(params), state={"altitude": 1.0})
