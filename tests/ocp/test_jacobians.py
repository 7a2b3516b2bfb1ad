"""AD Jacobians of every plant equal central differences, over random states and parameters."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from recoilctl.ocp.plants import planar3dof, planar6dof, quad3d, rig2d

PLANTS = {
    "planar3dof": (planar3dof.build, planar3dof.Planar3DofParams()),
    "quad3d": (quad3d.build, quad3d.Quad3dParams()),
    "planar6dof": (planar6dof.build, planar6dof.Planar6DofParams()),
    "rig2d": (rig2d.build, rig2d.Rig2dParams()),
}
# Typical magnitude per unit: states and disturbances are drawn in [-1, 1] times these.
SCALE = {"m": 2.0, "rad": 1.2, "m/s": 5.0, "rad/s": 8.0, "N": 300.0, "N*m": 10.0}
STEP = 1e-6  # relative central-difference step


@st.composite
def parameters(draw, name: str, lagged: bool):
    """Each parameter scaled by 0.5 ... 2 from its default; offsets and vectors drawn freely."""
    _, default = PLANTS[name]
    values = {}
    for f in dataclasses.fields(default):
        value = getattr(default, f.name)
        if f.name == "tau_motor":
            values[f.name] = draw(st.floats(0.005, 0.1)) if lagged else 0.0
        elif f.name == "launcher_direction":
            values[f.name] = draw(st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(
                lambda v: np.linalg.norm(v) > 0.1))
        elif isinstance(value, tuple):
            values[f.name] = draw(st.tuples(*[st.floats(-0.2, 0.2)] * 3))
        elif value == 0.0:
            values[f.name] = draw(st.floats(0.0, 0.1))
        else:
            values[f.name] = value * draw(st.floats(0.5, 2.0))
    if name == "rig2d":
        values["hover_thrust"] = min(values["hover_thrust"], 2 * values["f_max"])
    return dataclasses.replace(default, **values)


def draw_point(data, model):
    unit = np.array([data.draw(st.floats(-1.0, 1.0)) for _ in range(model.nx)])
    x = unit * np.array([SCALE.get(s.unit, 1.0) for s in model.states])
    span = model.u_max - model.u_min
    for name in model.actuator_states:  # actuator states live within the control bounds
        i, j = model.state_index(name), model.actuator_states.index(name)
        x[i] = model.u_min[j] + span[j] * (unit[i] + 1) / 2
    u = model.u_min + span * np.array([data.draw(st.floats(0.0, 1.0)) for _ in range(model.nu)])
    d = np.array([data.draw(st.floats(-1.0, 1.0)) * SCALE[s.unit] for s in model.disturbances])
    return x, u, d


def central_differences(fn, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    steps = STEP * np.maximum(1.0, np.abs(v))
    cols = []
    for i, h in enumerate(steps):
        e = np.zeros_like(v)
        e[i] = h
        cols.append((fn(v + e) - fn(v - e)) / (2 * h))
    return np.column_stack(cols), steps


@pytest.mark.parametrize("lagged", [False, True], ids=["ideal", "lagged"])
@pytest.mark.parametrize("name", PLANTS)
@settings(max_examples=20, deadline=None)
@given(data=st.data())
def test_ad_jacobians_match_central_differences(name, lagged, data):
    model = PLANTS[name][0](data.draw(parameters(name, lagged)))
    x, u, d = draw_point(data, model)
    xs, us, ds = (ca.SX.sym(k, n) for k, n in (("x", model.nx), ("u", model.nu),
                                              ("d", model.nd)))
    f = model.f(xs, us, ds, model.p)
    jac = ca.Function("jacobians", [xs, us, ds], [ca.jacobian(f, v) for v in (xs, us, ds)])
    ad = [np.array(j) for j in jac(x, u, d)]
    f0 = model.xdot(x, u, d)
    fd = [central_differences(lambda v: model.xdot(v, u, d), x),
          central_differences(lambda v: model.xdot(x, v, d), u),
          central_differences(lambda v: model.xdot(x, u, v), d)]
    # Compare the change of f over each step, so that columns of any unit weigh alike; the
    # absolute floor follows each row's round-off, the size of the terms that make it up.
    size = np.abs(f0) + sum(np.abs(a) @ np.maximum(1.0, np.abs(v)) for a, v in zip(ad, (x, u, d)))
    for a, (numeric, steps) in zip(ad, fd):
        got, want = a * steps, numeric * steps
        tol = 1e-5 * np.abs(want) + 1e-11 * (1.0 + size)[:, None]
        worst = np.unravel_index(np.argmax(np.abs(got - want) - tol), got.shape)
        assert np.all(np.abs(got - want) <= tol), (
            f"d{model.state_names()[worst[0]]}/dt: AD {a[worst]:.9g} vs FD {numeric[worst]:.9g}")
