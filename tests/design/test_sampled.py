"""One sample of every closed-form design as a CasADi function: the same command, integrator
update and attitude command as the design's own law with saturation and anti-windup, computed
here from the law with numpy."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.study.build import build_controller, build_plant
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study

CASES = {
    "pid": ("controller.saturate=true", "controller.anti_windup=true",
            "controller.gains.ki_theta=0.8", "controller.gains.ki_x=0.1"),
    "lqr": ("controller.kind=lqr", "controller.saturate=true", 'controller.integral=["x"]',
            "controller.weights={Q={theta=3283, x=100, y=100, int_x=10}, R={F1=0.25, F2=0.25}}"),
    "place": ("controller.kind=place",
              "controller.poles=[-50,-50,-12,-12,[-4,3],[-4,-3],-2,-2.5]"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_sampled_matches_the_law_with_saturation_and_anti_windup(case):
    study = load_study(None, CASES[case])
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    spec = study.controller
    fn = ctrl.sampled()
    rng = np.random.default_rng(3)
    saturated = held = 0
    for _ in range(60):
        x = op.x + rng.normal(0.0, [0.5, 0.5, 0.6, 1.0, 1.0, 3.0] + [2.0] * (model.nx - 6))
        z = rng.normal(0.0, 0.2, len(ctrl.internal_states))
        u, z_next, attitude = (np.asarray(v, dtype=float).ravel() for v in fn(x, z))
        u_raw, z_dot = (np.asarray(v, dtype=float).ravel() for v in ctrl.law(x, z))
        u_ref = np.clip(u_raw, model.u_min, model.u_max) if spec.saturate else u_raw
        hold = spec.anti_windup and not np.allclose(u_ref, u_raw)
        z_ref = z if hold else z + z_dot / ctrl.rate_hz
        saturated += int(not np.array_equal(u_ref, u_raw))
        held += int(hold)
        np.testing.assert_allclose(u, u_ref, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(z_next, z_ref, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(attitude, ctrl.attitude_command(x, z), rtol=1e-13,
                                   atol=1e-15)
        step_u, step_z = ctrl.step(0.0, x, z)
        np.testing.assert_array_equal(step_u, u)
        np.testing.assert_array_equal(step_z, z_next)
    # The draws reach the bounds, so saturation (and the PID's anti-windup) are exercised.
    assert saturated > 5 or not spec.saturate
    assert held > 5 or not spec.anti_windup


def test_the_mpc_has_no_closed_form_sample():
    study = load_study(None, ("controller.kind=mpc",))
    model = build_plant(study)
    assert build_controller(study, model, operating_point(model)).sampled() is None
