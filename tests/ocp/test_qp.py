"""The MPC's QP: both forms against CVXPY, the exact pulse disturbance, the exit rows."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import osqp
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from recoilctl.linearize import linearize
from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.design.mpc.preview import forced_response, interval_disturbances, mean_force
from recoilctl.design.mpc.qp import PreviewQP, condense, prediction, stack
from recoilctl.design.mpc.qp_reference import solve_cvxpy
from recoilctl.ocp.recoil.pulse import pulse
from recoilctl.design.mpc.schedule import phase_qp, phases, pointing_rows, sampled, shot_profile
from recoilctl.ocp.plants.trim import operating_point

PLANAR = planar3dof.build()
LIN = linearize(PLANAR, operating_point(PLANAR))
KICK = LIN.E @ recoil_input(PLANAR, offset=0.05)
PISTOL = pulse("parabola", impulse=1.325, duration=0.593e-3)
DT = 0.004


def random_qp(seed: int, *, n: int = 10, nx: int = 4, nu: int = 2, state_rows: bool = True
              ) -> PreviewQP:
    rng = np.random.default_rng(seed)
    a = np.eye(nx) + 0.1 * rng.standard_normal((nx, nx))
    m = 3
    return PreviewQP(
        a=a, b=rng.standard_normal((nx, nu)),
        state_weights=np.stack([np.diag(rng.uniform(0.5, 2.0, nx)) for _ in range(n)]),
        effort=0.1 * np.eye(nu), rate=0.5 * np.eye(nu), row_sample=np.array([0, 3, n - 1]),
        row_state=rng.standard_normal((m, nx)), row_input=rng.standard_normal((m, nu)),
        row_weight=np.array([1.0, 5.0, 2.0]), u_lb=np.full(nu, -0.3), u_ub=np.full(nu, 0.2),
        g=np.eye(nx)[:1] if state_rows else np.zeros((0, nx)),
        g_lb=np.array([-0.4]) if state_rows else np.zeros(0),
        g_ub=np.array([0.4]) if state_rows else np.zeros(0))


def parameters(qp: PreviewQP, seed: int):
    rng = np.random.default_rng(seed + 100)
    return (0.3 * rng.standard_normal(qp.nx), 0.1 * rng.standard_normal(qp.nu),
            0.03 * rng.standard_normal((qp.horizon, qp.nx)),
            rng.standard_normal(len(qp.row_sample)))


def osqp_solve(form, vectors):
    q, lo, hi = vectors
    solver = osqp.OSQP()
    solver.setup(P=form.P, q=q, A=form.A, l=lo, u=hi, verbose=False, eps_abs=1e-10,
                 eps_rel=1e-10, max_iter=200000, polishing=False)
    result = solver.solve(raise_error=False)
    assert result.info.status_val == 1
    return result.x[form.inputs]


@pytest.mark.parametrize("build", [condense, stack])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_both_forms_agree_with_cvxpy(build, seed):
    qp = random_qp(seed)
    x0, u_prev, w, f = parameters(qp, seed)
    u_ref, _ = solve_cvxpy(qp, x0, u_prev, w, f)
    form = build(qp)
    u = osqp_solve(form, form.vectors(x0, u_prev, w, f)).reshape(qp.horizon, qp.nu)
    # The data are chosen so that bounds are active: the comparison covers the constraints.
    assert np.any(np.isclose(u_ref, qp.u_lb, atol=1e-6) | np.isclose(u_ref, qp.u_ub, atol=1e-6))
    np.testing.assert_allclose(u, u_ref, atol=1e-5)


def test_the_controllers_do_not_import_cvxpy():
    # A fresh interpreter: this test process has imported CVXPY for the reference already.
    check = "import sys, recoilctl.design; assert 'cvxpy' not in sys.modules, 'cvxpy imported'"
    run = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_prediction_maps_match_the_recursion():
    qp = random_qp(3, state_rows=False)
    x0, _, w, _ = parameters(qp, 3)
    u = np.random.default_rng(7).standard_normal((qp.horizon, qp.nu))
    phi, gamma, psi = prediction(qp)
    x = x0
    for k in range(qp.horizon + 1):
        np.testing.assert_allclose(phi[k] @ x0 + gamma[k] @ u.ravel() + psi[k] @ w.ravel(), x,
                                   rtol=1e-12, atol=1e-12)
        if k < qp.horizon:
            x = qp.a @ x + qp.b @ u[k] + w[k]


def test_unconstrained_condensed_minimiser_is_stationary():
    """Without bounds the minimiser solves P z = -q; its cost equals CVXPY's optimum."""
    qp = random_qp(4, state_rows=False)
    qp = PreviewQP(**{**vars(qp), "u_lb": np.full(2, -1e3), "u_ub": np.full(2, 1e3)})
    x0, u_prev, w, f = parameters(qp, 4)
    form = condense(qp)
    q, _, _ = form.vectors(x0, u_prev, w, f)
    p = form.P.toarray()
    z = np.linalg.solve(p + np.triu(p, 1).T, -q)
    u_ref, _ = solve_cvxpy(qp, x0, u_prev, w, f)
    np.testing.assert_allclose(z.reshape(qp.horizon, qp.nu), u_ref, atol=1e-6)


def fine_reference(a, e, force_impulse, t0, t1, steps=20000):
    """Zero-order hold of the exact mean force of each of ``steps`` sub-steps: an
    independent O(h^2) method (``force_impulse(a, b)`` is the impulse delivered in [a, b])."""
    edges = np.linspace(t0, t1, steps + 1)
    h = (t1 - t0) / steps
    step, held = sampled(a, e[:, None], h)
    x = np.zeros(len(e))
    for lo, hi in zip(edges[:-1], edges[1:]):
        x = step @ x + held[:, 0] * (force_impulse(lo, hi) / h)
    return x


@pytest.mark.parametrize("delay", [0.0, 0.0021, 0.0037])
def test_interval_disturbance_matches_a_fine_step_reference(delay):
    first, w = interval_disturbances(LIN.A, KICK, PISTOL, dt=DT, delay=delay)
    assert first == 0 and len(w) == (2 if delay + PISTOL.duration > DT else 1)
    for k, wk in enumerate(w):
        ref = fine_reference(LIN.A, KICK, lambda lo, hi: PISTOL.impulse_between(lo - delay,
                                                                               hi - delay),
                             k * DT, (k + 1) * DT)
        np.testing.assert_allclose(wk, ref, rtol=1e-6, atol=1e-12)
    # Carried to the end of the last interval, the pieces add up to the whole pulse's effect.
    total = sum(expm(LIN.A * DT * (len(w) - 1 - k)) @ wk for k, wk in enumerate(w))
    whole = fine_reference(LIN.A, KICK, lambda lo, hi: PISTOL.impulse_between(lo - delay,
                                                                             hi - delay),
                           0.0, len(w) * DT)
    np.testing.assert_allclose(total, whole, rtol=1e-6, atol=1e-12)


def test_short_pulse_is_an_impulse_at_its_midpoint():
    short = pulse("half-sine", impulse=1.0, duration=1e-6)
    _, w = interval_disturbances(LIN.A, KICK, short, dt=DT, delay=0.001)
    expected = short.impulse * expm(LIN.A * (DT - 0.001 - 0.5e-6)) @ KICK
    np.testing.assert_allclose(w[0], expected, rtol=1e-9, atol=1e-14)


def test_double_integrator_closed_form():
    """x'' = F: over [0, T] the rectangle pulse gives v = I and x = I (T - t_f - T_p / 2)."""
    a, e = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0])
    box = pulse("rectangle", impulse=2.0, duration=0.001)
    _, w = interval_disturbances(a, e, box, dt=0.01, delay=0.003)
    np.testing.assert_allclose(w[0], [2.0 * (0.01 - 0.003 - 0.0005), 2.0], rtol=1e-12)


@pytest.mark.parametrize("jitter", [0.001, 0.005])
def test_mean_force_is_the_average_of_delayed_pulses(jitter):
    force, knots = mean_force(PISTOL, jitter)
    delays = (np.arange(4000) + 0.5) / 4000 * jitter
    for t in [0.0002, 0.0007, jitter / 2, jitter + 0.0003]:
        np.testing.assert_allclose(force(t), np.mean(PISTOL.force(t - delays)), rtol=1e-4,
                                   atol=1e-6)
    total = forced_response(np.zeros((1, 1)), np.ones(1), force, start=knots[0],
                            end=knots[-1], breakpoints=knots)
    np.testing.assert_allclose(total, [PISTOL.impulse], rtol=1e-10)


def test_exit_rows_are_the_pointing_error_and_station_at_the_exit_instant():
    """c x_j + d u_j + f equals the exact linear response at t_f + T_p from (x_j, u_j), for
    the pointing row and for position rows (the station at exit), each with its weight."""
    state = PLANAR.state_names()
    cp = np.vstack([pointing_rows(PLANAR), np.eye(PLANAR.nx)[[state.index("x"),
                                                                 state.index("y")]]])
    delay = 0.0036  # the exit (4.19 ms) falls in the next interval
    prof = shot_profile(LIN.A, LIN.B, KICK, cp, PISTOL, dt=DT, delay=delay, jitter=0.0,
                        aim_before=0.05, aim_after=0.05, exit_weight=np.array([1.0, 2.0, 3.0]))
    assert prof.exit_sample.tolist() == [1, 1, 1] and prof.exit_weight.tolist() == [1, 2, 3]
    rng = np.random.default_rng(5)
    x0, u0 = 0.01 * rng.standard_normal(PLANAR.nx), rng.standard_normal(PLANAR.nu)
    # x_1 as the prediction has it: x_0 propagated with u_0 held, plus w_0.
    phi, gam = sampled(LIN.A, LIN.B, DT)
    x1 = phi @ x0 + gam @ u0 + prof.w[0]
    t_exit = delay + PISTOL.duration
    exact = solve_ivp(lambda t, x: LIN.A @ x + LIN.B @ u0 + KICK * PISTOL.force(t - delay),
                      (0.0, t_exit), x0, method="DOP853", rtol=1e-12, atol=1e-14,
                      max_step=PISTOL.duration / 50).y[:, -1]
    rows = prof.exit_state @ x1 + prof.exit_input @ u0 + prof.exit_offset
    np.testing.assert_allclose(rows, cp @ exact, rtol=1e-6, atol=1e-10)
    assert np.all(np.abs(cp @ exact - cp @ x1) > 1e-6)  # the instant matters to every row


def test_phases_cover_the_shot_and_place_its_disturbance():
    cp = pointing_rows(PLANAR)
    prof = shot_profile(LIN.A, LIN.B, KICK, cp, PISTOL, dt=DT, delay=0.0, jitter=0.0,
                        aim_before=0.02, aim_after=0.02, exit_weight=3.0)
    horizon = 10
    first, phase_of, keys = phases([(100, 0)], [prof], horizon)
    # In view from N + 5 samples before (the aim from sample -5 reaches x_N) to 4 samples
    # after (the aim up to sample +5 then reaches x_1).
    assert first == 100 - (horizon + 5) and len(phase_of) == horizon + 5 + 4 + 1
    assert keys[0] == () and len(set(phase_of.tolist())) == len(phase_of)
    base = random_qp(0, n=horizon, nx=PLANAR.nx, nu=PLANAR.nu, state_rows=False)
    base = PreviewQP(**{**vars(base), "row_sample": np.zeros(0, int),
                        "row_state": np.zeros((0, PLANAR.nx)), "row_input": np.zeros((0, 2)),
                        "row_weight": np.zeros(0)})
    key = keys[phase_of[100 - 3 - first]]  # three samples before the shot
    assert key == ((3, 0),)
    qp, w, f = phase_qp(base, 7.0 * cp.T @ cp, key, [prof])
    np.testing.assert_array_equal(w[3], prof.w[0])
    assert np.count_nonzero(w.any(axis=1)) == 1
    assert qp.row_sample.tolist() == [3] and qp.row_weight.tolist() == [3.0]
    extra = qp.state_weights - base.state_weights
    weighted = [k + 1 for k in range(horizon) if np.any(extra[k])]
    assert weighted == list(range(1, 9))  # samples 3 - 5 .. 3 + 5, from state 1 on
