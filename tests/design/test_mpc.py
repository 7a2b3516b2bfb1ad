"""Preview MPC: LQR equivalence, preview benefit, fallback, solver agreement, bad input."""

from __future__ import annotations

import dataclasses
import json
import math

import casadi as ca
import numpy as np
import pytest

from recoilctl.design.mpc.box_qp import solve_box_qp
from recoilctl.design.controller import ControllerError
from recoilctl.design.laws.lqr import lqr
from recoilctl.design.mpc.mpc_design import MPCWeights, mpc, mpc_weights
from recoilctl.ocp.plants import planar3dof, quad3d
from recoilctl.ocp.recoil.launcher import preset
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.design.mpc.qp import PreviewQP, condense
from recoilctl.design.mpc.qp_reference import solve_cvxpy
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.validate.evaluate import evaluate
from recoilctl.validate.scenario import Scenario

PLANAR = planar3dof.build()
OP = operating_point(PLANAR)
PISTOL = preset("thesis-32acp").pulse()
B = recoil_input(PLANAR, offset=0.05)
RATE = 250.0
SHOT = 0.4
PLAIN = MPCWeights(Q={"x": 1.0, "y": 100.0, "theta": 3000.0, "theta_dot": 30.0},
                   R={"F1": 0.25, "F2": 0.25})


def state(**values):
    x = OP.x.copy()
    for name, value in values.items():
        x[PLANAR.state_index(name)] = value
    return x


AIM = mpc_weights(PLANAR, "aim")


def preview(**kw):
    """The aim-hold preview MPC (what these tests compare with and without preview)."""
    kw.setdefault("weights", AIM)
    return mpc(PLANAR, OP, rate_hz=RATE, horizon=kw.pop("horizon", 60), shots=(SHOT,),
               pulse=PISTOL, recoil_input=B, **kw)


def scenario(**kw):
    return Scenario(t_end=kw.pop("t_end", 0.75), output_dt=0.001, x0=OP.x, pulse=PISTOL,
                    recoil_input=B, shots=(SHOT,), **kw)


@pytest.mark.parametrize("dx", [dict(theta=0.01), dict(x=0.05, theta_dot=-0.05),
                                dict(y=-0.02, x_dot=0.1, F1_act=10.0)])
def test_unconstrained_mpc_is_the_lqr_law(dx):
    """No shot, no active bound, no rate weight, DARE terminal weight: the first command of
    the finite-horizon problem is the infinite-horizon LQR law."""
    ref = lqr(PLANAR, OP, Q=PLAIN.Q, R=PLAIN.R, rate_hz=RATE)
    ctrl = mpc(PLANAR, OP, rate_hz=RATE, horizon=20, weights=PLAIN)
    x = state(**dx)
    u, z = ctrl.step(0.0, x, OP.u)
    np.testing.assert_allclose(u, OP.u - ref.K @ (x - OP.x), rtol=1e-9, atol=1e-6)
    np.testing.assert_array_equal(z, u)
    assert ctrl.stats()["active_set_solves"] == 0 and ctrl.stats()["fallbacks"] == 0


def test_unconstrained_mpc_is_the_lqr_law_for_quad3d():
    """The same with squared rotor speeds (~1e6 rad^2/s^2): the input scaling is exact."""
    model = quad3d.build()
    op = operating_point(model)
    weights = mpc_weights(model)
    plain = MPCWeights(Q=weights.Q, R=weights.R)
    ref = lqr(model, op, Q=plain.Q, R=plain.R, rate_hz=RATE)
    ctrl = mpc(model, op, rate_hz=RATE, horizon=15, weights=plain)
    x = op.x.copy()
    x[model.state_index("phi")], x[model.state_index("r")] = 0.01, -0.02
    u, _ = ctrl.step(0.0, x, op.u)
    assert np.all(u < model.u_max) and np.all(u > model.u_min)  # unconstrained indeed
    np.testing.assert_allclose(u, op.u - ref.K @ (x - op.x), rtol=0,
                               atol=1e-8 * model.params.gamma_max)


def test_the_station_at_exit_adds_position_rows_below_the_pointing_rows():
    """``exit_station`` adds x, y, z at each exit below quad3d's three pointing rows, with its
    weight; without it there are none (the default tunings)."""
    model = quad3d.build()
    op = operating_point(model)
    base = mpc_weights(model)
    assert base.exit_station == 0.0 and mpc_weights(PLANAR, "aim").exit_station == 0.0
    profiles = {}
    for station in (0.0, 1.0 / 0.003 ** 2):
        ctrl = mpc(model, op, rate_hz=RATE, horizon=12, shots=(SHOT,), pulse=PISTOL,
                   recoil_input=recoil_input(model),
                   weights=dataclasses.replace(base, exit_station=station))
        profiles[station] = ctrl.gain_table().extra["shot_profiles"][0]
    assert len(profiles[0.0]["exit_weight"]) == 3
    prof = profiles[1.0 / 0.003 ** 2]
    assert len(prof["exit_weight"]) == 6  # one exit instant: 3 pointing rows, x, y, z
    np.testing.assert_allclose(prof["exit_weight"][:3], profiles[0.0]["exit_weight"])
    np.testing.assert_allclose(prof["exit_weight"][3:], 1.0 / 0.003 ** 2, rtol=1e-12)
    pos = [model.state_index(n) for n in ("x", "y", "z")]
    rows = np.asarray(prof["exit_state"])[3:]
    # e^(A tau) over the exit's fraction of a sample: the position rows, moved by velocity
    # (tau to first order; the drag's c tau / 2 is 3e-5 of it)
    np.testing.assert_allclose(rows[:, pos], np.eye(3), atol=1e-12)
    vel = [model.state_index(n) for n in ("x_dot", "y_dot", "z_dot")]
    tau = SHOT + PISTOL.duration - math.floor((SHOT + PISTOL.duration) * RATE) / RATE
    np.testing.assert_allclose(rows[:, vel], tau * np.eye(3), rtol=1e-4, atol=1e-12)


def test_binding_attitude_bound_is_met_or_falls_back():
    bound = math.radians(2.0)
    ctrl = mpc(PLANAR, OP, rate_hz=RATE, horizon=30, weights=PLAIN, attitude_bound=bound)
    x = state(theta=math.radians(1.5), theta_dot=math.radians(30.0))
    u, _ = ctrl.step(0.0, x, OP.u)
    assert ctrl.stats()["osqp_solves"] == 1 and ctrl.stats()["fallbacks"] == 0
    qp, w, f = ctrl.horizon_problem(0.0)
    scale = np.asarray(ctrl.gain_table().extra["input_scale"])
    u_ref, x_ref = solve_cvxpy(qp, x - OP.x, np.zeros(PLANAR.nu), w, f)
    theta = x_ref[1:, PLANAR.state_index("theta")]
    assert np.max(np.abs(theta)) == pytest.approx(bound, rel=1e-6)  # the bound binds
    np.testing.assert_allclose((u - OP.u) / scale, u_ref[0], atol=1e-4)
    # Out of reach: the QP is infeasible and the step is the clipped LQR law.
    far = state(theta=math.radians(1.5), theta_dot=math.radians(40.0))
    ctrl(0.0, far)
    assert ctrl.stats()["fallbacks"] == 1
    assert "infeasible" in next(iter(ctrl.stats()["fallback_status"]))


def test_preview_beats_no_preview_on_the_nonlinear_plant():
    sc = scenario()
    with_preview = evaluate(PLANAR, preview(), sc, trim_u=OP.u).metrics().as_dict()
    without = evaluate(PLANAR, preview(preview=False), sc, trim_u=OP.u).metrics().as_dict()
    assert with_preview["peak_deviation_deg"] < without["peak_deviation_deg"] / 4
    assert with_preview["exit_error_deg"] <= 0.05
    stats = with_preview["controller"]
    assert stats["fallbacks"] == 0 and stats["active_set_solves"] > 0
    assert stats["steps"] == math.floor(sc.t_end * RATE) + 1
    assert 0 < stats["solve_time_median_us"] <= stats["solve_time_p99_us"] \
        <= stats["solve_time_max_us"]


def test_late_trigger_with_jitter_planning_stays_better_than_lqr():
    sc = scenario(trigger_jitter=0.005, seed=0)
    assert sc.shot_events()[0].fired - SHOT > 0.004
    planned = evaluate(PLANAR, preview(jitter=0.005), sc, trim_u=OP.u).metrics().as_dict()
    weights = AIM
    base = evaluate(PLANAR, lqr(PLANAR, OP, Q=weights.Q, R=weights.R, rate_hz=RATE), sc,
                    trim_u=OP.u).metrics().as_dict()
    assert planned["peak_deviation_deg"] < base["peak_deviation_deg"] / 2


def test_solver_failure_falls_back_to_lqr_and_is_counted():
    ctrl = mpc(PLANAR, OP, rate_hz=RATE, horizon=20, weights=PLAIN, active_set_iterations=0,
               solver_settings={"max_iter": 1})
    ref = lqr(PLANAR, OP, Q=PLAIN.Q, R=PLAIN.R, rate_hz=RATE)
    x = state(theta=math.radians(30.0))  # saturates the rotors: the QP is needed
    u = ctrl(0.0, x)
    np.testing.assert_allclose(u, np.clip(OP.u - ref.K @ (x - OP.x), PLANAR.u_min,
                                          PLANAR.u_max), rtol=1e-12)
    stats = ctrl.stats()
    assert stats["osqp_solves"] == 1 and stats["fallbacks"] == 1
    assert sum(stats["fallback_status"].values()) == 1
    assert "max" in next(iter(stats["fallback_status"])).lower()
    ctrl.reset()
    assert ctrl.stats()["fallbacks"] == 0
    # The count reaches the metrics.
    sc = Scenario(t_end=0.06, output_dt=0.002, x0=x, pulse=PISTOL, recoil_input=B,
                  shots=(0.05,))
    metrics = evaluate(PLANAR, ctrl, sc, trim_u=OP.u).metrics().as_dict()
    assert metrics["controller"]["fallbacks"] >= 1


def test_active_set_step_agrees_with_cvxpy_on_the_same_qp():
    ctrl = preview()
    t = SHOT - 0.02  # the pre-spin saturates the rotors here
    u, _ = ctrl.step(t, OP.x, OP.u)
    assert ctrl.stats()["active_set_solves"] == 1
    qp, w, f = ctrl.horizon_problem(t)
    scale = np.asarray(ctrl.gain_table().extra["input_scale"])
    u_ref, _ = solve_cvxpy(qp, np.zeros(PLANAR.nx), np.zeros(PLANAR.nu), w, f)
    assert np.any(np.isclose(np.abs(u_ref), 1.0, atol=1e-6) | np.isclose(u_ref, qp.u_lb))
    np.testing.assert_allclose((u - OP.u) / scale, u_ref[0], atol=1e-5)


def test_sparse_osqp_and_condensed_active_set_agree():
    t = SHOT - 0.03
    x = state(theta=0.002, theta_dot=-0.05)
    dense = preview(horizon=40)
    sparse = preview(horizon=40, formulation="sparse",
                     solver_settings={"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 100000})
    u_dense, _ = dense.step(t, x, OP.u)
    u_sparse, _ = sparse.step(t, x, OP.u)
    assert dense.stats()["active_set_solves"] == 1 and sparse.stats()["osqp_solves"] == 1
    np.testing.assert_allclose(u_sparse, u_dense, atol=1e-5 * PLANAR.params.f_max)


def test_a_reset_osqp_mpc_steps_as_a_fresh_one():
    # A campaign reuses one controller for many worlds: OSQP must not start a world from the
    # last one's solution (bit-identical results on every executor).
    settings = {"eps_abs": 1e-4, "eps_rel": 1e-4}
    used = preview(horizon=40, formulation="sparse", solver_settings=settings)
    fresh = preview(horizon=40, formulation="sparse", solver_settings=settings)
    t = SHOT - 0.03
    used.step(t, state(theta=0.02, theta_dot=0.4), OP.u)
    used.reset()
    x = state(theta=0.002, theta_dot=-0.05)
    np.testing.assert_array_equal(used.step(t, x, OP.u)[0], fresh.step(t, x, OP.u)[0])


@pytest.mark.parametrize("seed", range(5))
def test_box_qp_from_a_cold_start_agrees_with_cvxpy(seed):
    rng = np.random.default_rng(seed)
    n, nx, nu = 15, 4, 2
    qp = PreviewQP(
        a=np.eye(nx) + 0.1 * rng.standard_normal((nx, nx)), b=rng.standard_normal((nx, nu)),
        state_weights=np.stack([np.diag(rng.uniform(0.5, 2.0, nx)) for _ in range(n)]),
        effort=np.eye(nu), rate=0.3 * np.eye(nu), row_sample=np.array([2]),
        row_state=rng.standard_normal((1, nx)), row_input=rng.standard_normal((1, nu)),
        row_weight=np.array([1.0]), u_lb=np.full(nu, -0.2), u_ub=np.full(nu, 0.1),
        g=np.zeros((0, nx)), g_lb=np.zeros(0), g_ub=np.zeros(0))
    x0, u_prev = rng.standard_normal(nx), 0.1 * rng.standard_normal(nu)
    w, f = 0.05 * rng.standard_normal((n, nx)), rng.standard_normal(1)
    form = condense(qp)
    q, lb, ub = form.vectors(x0, u_prev, w, f)
    upper = form.P.toarray()
    hess = upper + np.triu(upper, 1).T
    none = np.zeros(n * nu, dtype=bool)
    res = solve_box_qp(hess, np.linalg.inv(hess), q, lb, ub, upper=none, lower=none)
    u_ref, _ = solve_cvxpy(qp, x0, u_prev, w, f)
    assert res.u is not None and np.any(res.upper | res.lower)
    np.testing.assert_allclose(res.u, u_ref.ravel(), atol=1e-5)
    # From its own answer the primal-dual method confirms it in one iteration; capped at
    # one iteration from the cold start, the primal active-set method finishes the job.
    again = solve_box_qp(hess, np.linalg.inv(hess), q, lb, ub, upper=res.upper,
                         lower=res.lower)
    assert again.iterations == 1
    capped = solve_box_qp(hess, np.linalg.inv(hess), q, lb, ub, upper=none, lower=none,
                          max_iter=1)
    np.testing.assert_allclose(capped.u, res.u, atol=1e-9)


def test_gain_table_is_plain_data():
    ctrl = preview(horizon=30)
    table = ctrl.gain_table()
    assert table.kind == "mpc" and ctrl.kind == "mpc"
    extra = json.loads(json.dumps(table.as_dict()))["extra"]
    assert extra["horizon"] == 30 and extra["shots_s"] == [SHOT]
    assert np.asarray(extra["Ad"]).shape == (PLANAR.nx, PLANAR.nx)
    assert np.asarray(extra["terminal"]).shape == (PLANAR.nx, PLANAR.nx)
    assert extra["bounds"]["upper"] == PLANAR.u_max.tolist()
    assert len(table.gains) == PLANAR.nu * PLANAR.nx


def test_jitter_spreads_the_exit_over_the_window():
    ctrl = preview(jitter=0.005, horizon=30)
    prof = ctrl.gain_table().extra["shot_profiles"][0]
    # 8 exit instants per sample of jitter, from the pulse end to 5 ms later.
    assert len(prof["exit_interval"]) == 10 and prof["exit_interval"][-1] == 1
    np.testing.assert_allclose(np.sum(np.asarray(prof["w"]), axis=0)[5],
                               PISTOL.impulse * 0.05 / PLANAR.params.I, rtol=1e-2)


def _uncontrollable_pitch():
    """planar3dof whose rotors always share the command equally: no pitch torque."""
    x, u, d, p = (ca.SX.sym(n, k) for n, k in (("x", PLANAR.nx), ("u", 2), ("d", 3),
                                             ("p", len(PLANAR.p))))
    mean = (u[0] + u[1]) / 2
    f = ca.Function("f", [x, u, d, p], [PLANAR.f(x, ca.vertcat(mean, mean), d, p)])
    return dataclasses.replace(PLANAR, f=f)


@pytest.mark.parametrize("change, message", [
    (dict(weights=dataclasses.replace(PLAIN, R={"F1": 0.25, "F2": 0.0})), "positive definite"),
    (dict(weights=dataclasses.replace(PLAIN, Q={"theta": -1.0})), "positive semidefinite"),
    (dict(weights=dataclasses.replace(PLAIN, Q={"thetta": 1.0})), "unknown name"),
    (dict(weights=dataclasses.replace(PLAIN, rate=[[1.0, 2.0], [2.0, 1.0]])),
     "positive semidefinite"),
    (dict(weights=dataclasses.replace(PLAIN, aim=-1.0)), "aim"),
    (dict(horizon=1), "shorter than the pulse's effect"),
    (dict(horizon=2, jitter=0.005), "shorter than the pulse's effect"),
    (dict(horizon=0), "horizon must be a positive"),
    (dict(pulse=None), "needs the pulse"),
    (dict(jitter=-0.001), "jitter"),
    (dict(formulation="banded"), "formulation"),
    (dict(bounds=(np.zeros(2), np.full(2, 5.0))), "must hold the trim"),
    (dict(fallback=np.zeros((2, 6))), "fallback gain"),
    (dict(model=_uncontrollable_pitch()), "not stabilisable"),
])
def test_bad_input_raises_a_clear_controller_error(change, message):
    kw = dict(model=PLANAR, rate_hz=RATE, horizon=20, shots=(SHOT,), pulse=PISTOL,
              recoil_input=B, weights=PLAIN)
    kw.update(change)
    model = kw.pop("model")
    op = OP if model is PLANAR else operating_point(model)
    with pytest.raises(ControllerError, match=message):
        mpc(model, op, **kw)
