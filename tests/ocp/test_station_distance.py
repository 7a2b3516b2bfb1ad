"""The station bound in its perspective form (``bound_distance``): the ball of radius r at
every scale, the closed-form optimum of a point pulled out of it, and a gradient of order one
where it binds however small the excursion (where the squared form's vanishes with r)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from recoilctl.ocp.limit.single_shot import bound_distance
from recoilctl.ocp.limit.station_burst import BURST_SETTINGS, station_burst
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study
from recoilctl.study.build import build_plant, build_scenario, rate_of

IPOPT = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12}}
RELAXED = 1e-8
"""IPOPT moves every inequality's bound out by ``bound_relax_factor`` (1e-8) before it solves:
the optimum's r is short by up to half that [m]."""
SCALES = (1e-3, 1.0, 30.0)
STUDIES = Path(__file__).resolve().parents[2] / "studies"


@pytest.mark.parametrize("scale", SCALES)
def test_the_smallest_ball_holds_the_farthest_point(scale):
    """min r over fixed points: r* = the largest of their norms (here 0.9 x scale)."""
    points = scale * np.array([[0.3, -0.4, 0.1], [0.0, 0.2, -0.6], [0.4, 0.4, 0.7]]).T
    opti = ca.Opti()
    r = opti.variable()
    opti.subject_to(r >= 0)
    bound_distance(opti, ca.MX(ca.DM(points)), r)
    opti.minimize(r)
    opti.set_initial(r, 2.0 * scale)
    opti.solver("ipopt", IPOPT)
    far = np.sqrt(0.16 + 0.16 + 0.49)
    np.testing.assert_allclose(opti.solve().value(r), far * scale, rtol=1e-7, atol=RELAXED)


@pytest.mark.parametrize("scale", SCALES)
def test_a_point_pulled_out_of_the_ball_stops_at_the_closed_form(scale):
    r"""min r + w \|m - c\|^2 with \|m\| <= r (and a node at rest, 0 <= r): m lies along c
    at \|m\| = r, and d/dr [r + w (\|c\| - r)^2] = 0 gives r* = \|c\| - 1 / (2 w); with
    \|c\| = scale and w = 1 / scale, r* = scale / 2."""
    c = scale * np.array([0.6, 0.0, -0.8])
    opti = ca.Opti()
    m, r = opti.variable(3), opti.variable()
    opti.subject_to(r >= 0)
    bound_distance(opti, ca.horzcat(m, ca.MX.zeros(3)), r)
    opti.minimize(r + ca.sumsqr(m - c) / scale)
    opti.set_initial(r, scale)
    opti.solver("ipopt", IPOPT)
    sol = opti.solve()
    np.testing.assert_allclose(sol.value(r), 0.5 * scale, rtol=1e-7, atol=RELAXED)
    np.testing.assert_allclose(sol.value(m), 0.5 * c, rtol=1e-7, atol=RELAXED)


@pytest.mark.parametrize("scale", SCALES)
def test_the_bound_keeps_its_slope_where_it_binds(scale):
    """At \\|m\\| = r the constraint's gradient is (2 m / r, -1 - \\|m\\|^2 / r^2) = (2 m̂, -2)
    at every r (the squared form's, (2 m, -2 r), shrinks with r)."""
    unit = np.array([2.0, -1.0, 2.0]) / 3.0
    opti = ca.Opti()
    m, r = opti.variable(3), opti.variable()
    bound_distance(opti, m, r)
    jac = ca.Function("slope", [opti.x], [ca.jacobian(opti.g, opti.x)])
    np.testing.assert_allclose(np.asarray(jac(np.append(scale * unit, scale))).ravel(),
                               np.append(2.0 * unit, -2.0), rtol=1e-12)


def test_a_burst_held_within_a_millimetre_converges():
    """The x500 study's rifle (0.13 N s on 2.55 kg): three shots 0.548 s apart, the firing
    search's first station-keeping burst, keep station within about a millimetre. With the
    squared bound IPOPT's dual infeasibility reached 1e10 by its 17th iteration and MUMPS's
    factorisation then did not return in minutes; in the perspective form it converges in
    about 45 iterations, to an optimum that meets the bounds (the ones imposed and the
    excursion its nodes measure)."""
    study = load_study(STUDIES / "x500_air_rifle.toml")
    model = build_plant(study)
    op = operating_point(model)
    scenario = build_scenario(study, model, op)
    req = study.requirements
    sol = station_burst(model, op, pulse=scenario.pulse, recoil_input=scenario.recoil_input,
                        shots=(0.5, 1.048, 1.596), settle=0.5, rate_hz=rate_of(study),
                        exit_tol_deg=req.exit_tol_deg, max_tilt_deg=req.max_tilt_deg,
                        recovery_tol_deg=req.recovery_tol_deg,
                        recovery_tol_rate_deg_s=study.scenario.recovery_tol_rate_deg_s,
                        output_dt=scenario.output_dt,
                        settings=dataclasses.replace(BURST_SETTINGS, max_iter=100))
    assert sol.success, sol.status
    assert sol.exit_error_deg <= req.exit_tol_deg and sol.max_tilt_deg <= req.max_tilt_deg
    assert 2e-4 < sol.station_excursion_m < 3e-3
