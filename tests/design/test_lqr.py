"""LQR: scalar closed forms, python-control and scipy as second methods, integral action, and
the recoil shot of the default study."""

import dataclasses
import json
import math
from dataclasses import dataclass

import casadi as ca
import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import solve_discrete_are

from recoilctl.design.controller import ControllerError
from recoilctl.design.laws.lqr import BRYSON_THRUST, default_weights, lqr
from recoilctl.linearize.discretize import discretize
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants import planar3dof, quad3d
from recoilctl.ocp.plants.model import PlantModel, assemble, parameter_symbols
from recoilctl.ocp.plants.params import param
from recoilctl.ocp.recoil.pulse import pulse
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study.build import build_controller, build_judging, build_plant, build_scenario
from recoilctl.study import load_study
from recoilctl.validate.evaluate import evaluate
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.simulate import simulate

RATE_HZ = 250.0
PLANAR = planar3dof.build()
PLANAR_OP = operating_point(PLANAR)
PLANAR_LIN = linearize(PLANAR, PLANAR_OP)
Q_BRYSON, R_BRYSON = default_weights(PLANAR)


@dataclass(frozen=True)
class ScalarParams:
    a: float = param(0.5, "1/s", "open-loop pole", strict=False)
    b: float = param(2.0, "m/(N*s)", "input gain", strict=False)


def scalar_plant(a: float, b: float, unit: str = "N") -> PlantModel:
    """x' = a x + b u + d, y = x."""
    params = ScalarParams(a=a, b=b)
    p, s = parameter_symbols(params)
    x, u, d = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("d", 1)
    return assemble("scalar", params, states=(Signal("x", "m", "position"),),
                    controls=(Signal("u", unit, "input"),),
                    disturbances=(Signal("d", "m/s", "disturbance rate"),),
                    outputs=(Signal("x", "m", "position"),), x=x, u=u, d=d, p=p,
                    xdot=s["a"] * x + s["b"] * u + d, y=x, u_min=np.array([-1e3]),
                    u_max=np.array([1e3]), u_nominal=np.array([0.0]))


def scalar(a, b, **kw):
    model = scalar_plant(a, b)
    return lqr(model, operating_point(model), rate_hz=RATE_HZ, **kw)


@given(a=st.floats(-3.0, 3.0), b=st.floats(0.2, 5.0), q=st.floats(0.1, 10.0),
       r=st.floats(0.1, 10.0))
@settings(max_examples=25, deadline=None)
def test_scalar_continuous_lqr_matches_the_closed_form(a, b, q, r):
    """2 a P - P^2 b^2 / r + q = 0 gives P = (a r + sqrt(a^2 r^2 + q r b^2)) / b^2, K = b P / r."""
    ctrl = scalar(a, b, Q={"x": q}, R={"u": r}, discrete=False)
    s = (a * r + math.sqrt(a * a * r * r + q * r * b * b)) / b ** 2
    np.testing.assert_allclose(ctrl.K, [[b * s / r]], rtol=1e-10)
    np.testing.assert_allclose(ctrl.extra["S"], [[s]], rtol=1e-10)
    np.testing.assert_allclose(ctrl.extra["closed_loop_poles"]["real"],
                               [-math.sqrt(a * a + q * b * b / r)], rtol=1e-10)


@given(a=st.floats(-3.0, 3.0), b=st.floats(0.2, 5.0), q=st.floats(0.1, 10.0),
       r=st.floats(0.1, 10.0))
@settings(max_examples=25, deadline=None)
def test_scalar_discrete_lqr_matches_the_closed_form(a, b, q, r):
    """ZOH: ad = e^(a T), bd = b (e^(a T) - 1) / a; the DARE is the quadratic
    bd^2 P^2 + (r (1 - ad^2) - q bd^2) P - q r = 0, and K = ad bd P / (r + bd^2 P)."""
    ctrl = scalar(a, b, Q={"x": q}, R={"u": r})
    dt = 1.0 / RATE_HZ
    ad = math.exp(a * dt)
    # b T (e^x - 1) / x with x = a T, its a -> 0 limit b T where x underflows to 0; divided
    # by x itself, not by a, so that a subnormal x keeps its ratio (e^x - 1 = x there)
    x = a * dt
    bd = b * dt * (math.expm1(x) / x if x else 1.0)
    lin = r * (1 - ad * ad) - q * bd * bd
    s = (-lin + math.sqrt(lin * lin + 4 * bd * bd * q * r)) / (2 * bd * bd)
    np.testing.assert_allclose(ctrl.extra["S"], [[s]], rtol=1e-9)
    np.testing.assert_allclose(ctrl.K, [[ad * bd * s / (r + bd * bd * s)]], rtol=1e-9)


def test_planar_gains_equal_python_control_on_the_same_model():
    """The weights by name are the diagonal matrices; continuous vs control.lqr, discrete vs
    control.dlqr on python-control's own ZOH sampling."""
    order = [s.name for s in PLANAR.states]
    q = np.diag([Q_BRYSON.get(n, 0.0) for n in order])
    r = np.diag([R_BRYSON["F1"], R_BRYSON["F2"]])
    cont = lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ, discrete=False)
    k_ref, _, _ = control.lqr(PLANAR_LIN.A, PLANAR_LIN.B, q, r)
    np.testing.assert_allclose(cont.K, k_ref, rtol=1e-9, atol=1e-9 * np.abs(k_ref).max())
    assert np.all(np.real(cont.extra["closed_loop_poles"]["real"]) < 0)

    disc = lqr(PLANAR, PLANAR_OP, Q=q, R=r, rate_hz=RATE_HZ)
    sampled = control.c2d(control.ss(PLANAR_LIN.A, PLANAR_LIN.B, PLANAR_LIN.C, PLANAR_LIN.D),
                          1.0 / RATE_HZ, "zoh")
    k_ref, _, _ = control.dlqr(sampled.A, sampled.B, q, r)
    np.testing.assert_allclose(disc.K, k_ref, rtol=1e-9, atol=1e-9 * np.abs(k_ref).max())
    z = np.linalg.eigvals(sampled.A - sampled.B @ disc.K)
    assert np.all(np.abs(z) < 1.0)
    np.testing.assert_allclose(np.sort(np.abs(z)),
                               np.sort(np.abs(np.array(disc.extra["closed_loop_poles"]["real"])
                                              + 1j * np.array(
                                                  disc.extra["closed_loop_poles"]["imag"]))),
                               rtol=1e-9)
    # Scaling a cost by the sample period leaves the minimiser: sampled and continuous agree.
    np.testing.assert_allclose(disc.K, cont.K, rtol=0.1, atol=0.02 * np.abs(cont.K).max())


def test_discrete_riccati_solution_satisfies_the_dare():
    ctrl = lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ)
    disc = discretize(PLANAR_LIN, 1.0 / RATE_HZ)
    a, b = disc.Ad, disc.Bd
    q, r, s = (np.array(ctrl.extra[k]) for k in ("Q", "R", "S"))
    gain = np.linalg.solve(r + b.T @ s @ b, b.T @ s @ a)
    residual = a.T @ s @ a - s - a.T @ s @ b @ gain + q
    assert np.abs(residual).max() < 1e-9 * np.abs(s).max()
    np.testing.assert_allclose(s, solve_discrete_are(a, b, q, r), rtol=1e-8,
                               atol=1e-10 * np.abs(s).max())
    np.testing.assert_allclose(ctrl.K, gain, rtol=1e-8, atol=1e-10 * np.abs(gain).max())


@pytest.mark.parametrize("integral", [(), ("x",), ("x", "y")])
def test_closed_loop_linearisation_of_the_law_is_a_minus_bk(integral):
    q = dict(Q_BRYSON) | {f"int_{n}": 10.0 for n in integral}
    ctrl = lqr(PLANAR, PLANAR_OP, Q=q, R=R_BRYSON, rate_hz=RATE_HZ, integral=integral)
    closed = linearize(PLANAR, PLANAR_OP, controller=ctrl)
    a, b = PLANAR_LIN.A, PLANAR_LIN.B
    rows = [[s.name for s in PLANAR_LIN.outputs].index(n) for n in integral]
    ci = PLANAR_LIN.C[rows]
    nx = a.shape[0]
    kx, kz = ctrl.K[:, :nx], ctrl.K[:, nx:]
    expected = np.block([[a - b @ kx, -b @ kz], [ci, np.zeros((len(rows), len(rows)))]])
    np.testing.assert_allclose(closed.A, expected, rtol=1e-10, atol=1e-10)
    assert [s.name for s in closed.states][nx:] == [f"int_{n}" for n in integral]
    assert np.all(closed.poles().real < 0)


def test_integral_action_removes_a_constant_disturbance_offset():
    """DC gain from a constant recoil force/torque to the integrated outputs is zero, in the
    continuous loop of the law and in the sampled loop the gain was designed for."""
    q = dict(Q_BRYSON) | {"int_x": 100.0, "int_y": 100.0}
    with_i = lqr(PLANAR, PLANAR_OP, Q=q, R=R_BRYSON, rate_hz=RATE_HZ, integral=("x", "y"))
    without = lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ)
    idx = [PLANAR.state_index("x"), PLANAR.state_index("y")]

    def dc(ctrl):
        closed = linearize(PLANAR, PLANAR_OP, controller=ctrl)
        return -np.linalg.solve(closed.A, closed.B)[idx]

    assert np.abs(dc(without)).max() > 1e-3  # a horizontal force moves x without integrator
    np.testing.assert_allclose(dc(with_i), 0.0, atol=1e-10)

    disc = discretize(PLANAR_LIN, 1.0 / RATE_HZ)
    n = disc.Ad.shape[0]
    a = np.block([[disc.Ad, np.zeros((n, 2))],
                  [PLANAR_LIN.C[[0, 1]] / RATE_HZ, np.eye(2)]])
    b = np.vstack([disc.Bd, np.zeros((2, 2))])
    e = np.vstack([disc.Ed, np.zeros((2, 3))])
    steady = np.linalg.solve(np.eye(n + 2) - (a - b @ with_i.K), e)
    np.testing.assert_allclose(steady[idx], 0.0, atol=1e-9)


def test_integrators_remove_a_thrust_bias_in_the_nonlinear_loop():
    """A feed-forward thrust 0.4 N / 0.1 N off trim (an unmodelled payload): without integrators
    the nonlinear loop settles at the offset the linear DC gain predicts, with them at trim."""
    bias = np.array([0.4, 0.1])
    wrong = dataclasses.replace(PLANAR_OP, u=PLANAR_OP.u + bias)
    scenario = Scenario(t_end=8.0, output_dt=0.01, x0=PLANAR_OP.x,
                        pulse=pulse("rectangle", impulse=1.0, duration=1e-3),
                        recoil_input=np.zeros(3))
    idx = [PLANAR.state_index("x"), PLANAR.state_index("y")]
    plain = lqr(PLANAR, wrong, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ, lin=PLANAR_LIN)
    settled = simulate(PLANAR, plain, scenario).x[-1, idx]
    a, b = PLANAR_LIN.A, PLANAR_LIN.B
    predicted = -np.linalg.solve(a - b @ plain.K, b @ bias)[idx]
    assert np.abs(predicted).min() > 5e-3
    np.testing.assert_allclose(settled, predicted, rtol=2e-2)
    q = dict(Q_BRYSON) | {"int_x": 100.0, "int_y": 100.0}
    held = lqr(PLANAR, wrong, Q=q, R=R_BRYSON, rate_hz=RATE_HZ, integral=("x", "y"),
               lin=PLANAR_LIN)
    np.testing.assert_allclose(simulate(PLANAR, held, scenario).x[-1, idx], 0.0, atol=2e-4)


def test_gain_table_names_units_and_json_extra():
    q = dict(Q_BRYSON) | {"int_x": 1.0}
    table = lqr(PLANAR, PLANAR_OP, Q=q, R=R_BRYSON, rate_hz=RATE_HZ,
                integral=("x",)).gain_table()
    units = {g.name: g.unit for g in table.gains}
    assert len(table.gains) == 2 * 9 and table.kind == "lqr" and table.rate_hz == RATE_HZ
    assert units["K[F1,theta]"] == "N/rad" and units["K[F2,theta_dot]"] == "N/(rad/s)"
    assert units["K[F1,x]"] == "N/m" and units["K[F1,F2_act]"] == "N/N"
    assert units["K[F2,int_x]"] == "N/(m*s)"
    extra = table.extra
    assert {"Q", "R", "S", "closed_loop_poles", "closed_loop_poles_s"} <= set(extra)
    assert np.array(extra["S"]).shape == (9, 9)
    assert max(extra["closed_loop_poles_s"]["real"]) < 0
    json.dumps(table.as_dict(), allow_nan=False)


def test_gain_signs_are_restoring():
    """A positive pitch error must lower the torque F2 L2 - F1 L1 (Eq. (3.9))."""
    k = lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ).gain_table().values()
    assert k["K[F2,theta]"] > 0 > k["K[F1,theta]"]


def test_default_weights_are_brysons_rule():
    q, r = default_weights(PLANAR)
    deg = math.pi / 180
    assert q == pytest.approx({"x": 100.0, "y": 100.0, "theta": 1 / deg ** 2,
                               "theta_dot": 1 / (10 * deg) ** 2}, rel=1e-12)
    assert r == pytest.approx({"F1": 0.25, "F2": 0.25}, rel=1e-12)
    quad = quad3d.build()
    q, r = default_weights(quad)
    assert set(q) == {"x", "y", "z", "phi", "theta", "psi", "p", "q", "r"}
    k = quad3d.Quad3dParams().k
    assert r == pytest.approx({f"gamma{i}": (k / BRYSON_THRUST) ** 2 for i in range(1, 5)},
                              rel=1e-12)
    with pytest.raises(ControllerError, match="no thrust scale"):
        default_weights(scalar_plant(1.0, 1.0, unit="V"))


def test_quad3d_default_weights_stabilise_the_sampled_loop():
    model = quad3d.build()
    op = operating_point(model)
    q, r = default_weights(model)
    ctrl = lqr(model, op, Q=q, R=r, rate_hz=RATE_HZ)
    z = np.array(ctrl.extra["closed_loop_poles"]["real"]) + 1j * np.array(
        ctrl.extra["closed_loop_poles"]["imag"])
    assert ctrl.K.shape == (4, 16) and np.all(np.abs(z) < 1.0)


@pytest.mark.parametrize("kw, match", [
    (dict(Q={"x": 1.0}, R={"u": 0.0}), "positive definite"),
    (dict(Q={"x": 1.0}, R={}), "positive definite"),
    (dict(Q={"x": -1.0}, R={"u": 1.0}), ">= 0"),
    (dict(Q={"x": float("nan")}, R={"u": 1.0}), "finite"),
    (dict(Q={"y": 1.0}, R={"u": 1.0}), "unknown name"),
    (dict(Q=[[1.0, 0.0], [0.0, 1.0]], R={"u": 1.0}), "must be 1x1"),
    (dict(Q=[[1.0]], R=[[-1.0]]), "positive definite"),
    (dict(Q={"x": 0.0}, R={"u": 1.0}), "not detectable"),
    (dict(Q={"x": 1.0}, R={"u": 1.0}, integral=("z",)), "distinct outputs"),
    (dict(Q={"x": 1.0}, R={"u": 1.0}, rate_hz=0.0), "rate_hz"),
])
def test_rejects_bad_weights(kw, match):
    model = scalar_plant(0.5, 1.0)
    kw = {"rate_hz": RATE_HZ} | kw
    with pytest.raises(ControllerError, match=match):
        lqr(model, operating_point(model), **kw)


def test_rejects_indefinite_matrix_q_and_asymmetry():
    names = [s.name for s in PLANAR.states]
    q = np.diag([Q_BRYSON.get(n, 0.0) for n in names])
    bad = q.copy()
    bad[0, 1] = bad[1, 0] = 1e3  # x-y coupling larger than sqrt(q_x q_y)
    with pytest.raises(ControllerError, match="positive semidefinite"):
        lqr(PLANAR, PLANAR_OP, Q=bad, R=R_BRYSON, rate_hz=RATE_HZ)
    bad[0, 1] = 0.0
    with pytest.raises(ControllerError, match="symmetric"):
        lqr(PLANAR, PLANAR_OP, Q=bad, R=R_BRYSON, rate_hz=RATE_HZ)


@pytest.mark.parametrize("discrete", [True, False])
def test_rejects_unstabilisable_pairs_but_not_stable_uncontrollable_ones(discrete):
    unstable = scalar_plant(0.5, 0.0)
    with pytest.raises(ControllerError, match="not stabilisable"):
        lqr(unstable, operating_point(unstable), Q={"x": 1.0}, R={"u": 1.0}, rate_hz=RATE_HZ,
            discrete=discrete)
    stable = scalar_plant(-0.5, 0.0)
    ctrl = lqr(stable, operating_point(stable), Q={"x": 1.0}, R={"u": 1.0}, rate_hz=RATE_HZ,
               discrete=discrete)
    np.testing.assert_allclose(ctrl.K, [[0.0]], atol=1e-12)


def test_rejects_more_integrators_than_inputs():
    """Two thrusts cannot hold x, y and theta at zero under a constant side force."""
    with pytest.raises(ControllerError, match="not stabilisable.*int_"):
        lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ,
            integral=("x", "y", "theta"))


@pytest.mark.parametrize("discrete", [True, False])
def test_rejects_a_pitch_integrator_at_hover(discrete):
    """At hover x'' = -g theta, so x_dot + g int(theta) is constant: no input moves it."""
    with pytest.raises(ControllerError, match=r"not stabilisable.*involving x_dot, int_theta$"):
        lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON | {"int_theta": 1.0}, R=R_BRYSON, rate_hz=RATE_HZ,
            integral=("theta",), discrete=discrete)


def test_rejects_a_foreign_or_closed_loop_linear_model():
    ctrl = lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ)
    closed = linearize(PLANAR, PLANAR_OP, controller=ctrl)
    with pytest.raises(ControllerError, match="open-loop linearisation"):
        lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ, lin=closed)


def test_saturation_clips_to_the_actuator_bounds():
    ctrl = lqr(PLANAR, PLANAR_OP, Q=Q_BRYSON, R=R_BRYSON, rate_hz=RATE_HZ, saturate=True)
    x = PLANAR_OP.x.copy()
    x[PLANAR.state_index("theta")] = 0.5
    u, _ = ctrl.step(0.0, x, ctrl.initial_internal())
    raw = np.asarray(ctrl.law(x, ctrl.initial_internal())[0]).ravel()
    assert raw.min() < 0.0 and raw.max() > PLANAR.u_max[0]
    np.testing.assert_array_equal(u, np.clip(raw, PLANAR.u_min, PLANAR.u_max))


def test_default_study_recoil_shot_with_brysons_lqr():
    """Feedback cannot act inside the 0.6 ms pulse, so the pointing error at projectile exit is
    the same for LQR as for the study's PID; the loop must come back to trim."""
    study = load_study()
    model = build_plant(study)
    op = operating_point(model)
    scenario = build_scenario(study, model, op)
    judging = build_judging(study)
    q, r = default_weights(model)
    ctrl = lqr(model, op, Q=q, R=r, rate_hz=study.controller.rate_hz)
    got = evaluate(model, ctrl, scenario, trim_u=op.u, judging=judging).metrics().as_dict()
    pid = evaluate(model, build_controller(study, model, op), scenario, trim_u=op.u,
                   judging=judging).metrics().as_dict()
    assert got["status"] == "ok" and got["recovered"] and got["diverged_at_s"] is None
    np.testing.assert_allclose(got["exit_error_deg"], pid["exit_error_deg"], rtol=1e-3)
    assert 0.0 < got["recovery_time_s"] < scenario.t_end - scenario.shots[0]
    print({k: got[k] for k in ("peak_deviation_deg", "exit_error_deg", "recovery_time_s")})
