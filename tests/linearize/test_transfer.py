"""Transfer matrices: full vs minimal forms, the characteristic polynomial, responses."""

import dataclasses

import control
import numpy as np
import pytest

from recoilctl.design.laws.pid import planar_pid
from recoilctl.linearize.linear_model import LinearModel, linearize
from recoilctl.linearize.transfer import Polynomials, impulse, step, transfer_matrix
from recoilctl.ocp.plants import planar3dof as P
from recoilctl.ocp.plants import planar6dof, quad3d, rig2d
from recoilctl.ocp.plants.trim import operating_point

THESIS = P.Planar3DofParams(m=1.0, I=10.0, tau_motor=0.0, f_max=100.0)
THESIS_GAINS = dict(kp_theta=500, kd_theta=50, kp_x=250, kd_x=50, kp_y=9.81, kd_y=4.905)
DEFAULT_GAINS = dict(kp_theta=1.0, kd_theta=0.25, kp_x=0.3, kd_x=0.3, kp_y=20.0, kd_y=8.0)
OMEGA = np.logspace(-2, 3, 120)


def _closed(params, gains) -> LinearModel:
    model = P.build(params)
    op = operating_point(model)
    return linearize(model, op, controller=planar_pid(model, op, gains=gains, rate_hz=1000))


def _open(params) -> LinearModel:
    model = P.build(params)
    return linearize(model, operating_point(model))


MODELS = {
    "thesis_closed": lambda: _closed(THESIS, THESIS_GAINS),
    "default_closed": lambda: _closed(P.Planar3DofParams(), DEFAULT_GAINS),
    "default_open": lambda: _open(P.Planar3DofParams()),
    "thesis_open": lambda: _open(THESIS),
}


@pytest.fixture(scope="module", params=sorted(MODELS))
def lin(request) -> LinearModel:
    return MODELS[request.param]()


def _freq(poly: Polynomials, w: np.ndarray) -> np.ndarray:
    return np.atleast_1d(poly.to_control()(1j * w)).ravel()


def test_chosen_default_gains_stabilise_the_lagged_plant():
    assert np.max(_closed(P.Planar3DofParams(), DEFAULT_GAINS).poles().real) < -0.5


def test_full_and_minimal_forms_agree_in_frequency(lin):
    for e in transfer_matrix(lin).entries:
        full, minimal = _freq(e.full, OMEGA), _freq(e.minimal, OMEGA)
        np.testing.assert_allclose(minimal, full, rtol=1e-6,
                                   atol=1e-12 * max(np.max(np.abs(full)), 1.0),
                                   err_msg=f"{e.input.name} -> {e.output.name}")


def test_full_form_matches_the_state_space_resolvent(lin):
    # Second method: C (jw I - A)^-1 B + D by a linear solve, no polynomials involved.
    n = lin.A.shape[0]
    ref = np.stack([lin.C @ np.linalg.solve(1j * w * np.eye(n) - lin.A, lin.B) + lin.D
                    for w in OMEGA])
    tm = transfer_matrix(lin)
    for i, out in enumerate(lin.outputs):
        for j, inp in enumerate(lin.inputs):
            got = _freq(tm.entry(inp.name, out.name).full, OMEGA)
            np.testing.assert_allclose(got, ref[:, i, j], rtol=1e-7,
                                       atol=1e-12 * max(np.max(np.abs(ref[:, i, j])), 1.0))


def test_full_denominator_is_the_characteristic_polynomial(lin):
    for e in transfer_matrix(lin).entries:
        assert e.full.order == lin.A.shape[0]
        ref = np.poly(lin.A)
        np.testing.assert_allclose(e.full.den, ref, rtol=1e-10, atol=1e-9 * np.max(np.abs(ref)))


def test_zero_entries_are_exact_zero_functions():
    tm = transfer_matrix(_closed(THESIS, THESIS_GAINS))
    for inp, out in [("F3", "x"), ("F3", "theta"), ("F4", "y"), ("tau", "y")]:
        e = tm.entry(inp, out)
        assert e.full.num == (0.0,) and e.full.order == 6
        assert e.minimal == Polynomials(num=(0.0,), den=(1.0,))
        assert e.full.is_zero and e.full.relative_degree is None
    assert not tm.entry("tau", "theta").full.is_zero


def test_entries_are_row_major_and_looked_up_by_name():
    lin = _closed(THESIS, THESIS_GAINS)
    tm = transfer_matrix(lin)
    assert [(e.output.name, e.input.name) for e in tm.entries] == [
        (o.name, i.name) for o in lin.outputs for i in lin.inputs]
    assert tm.linear_model is lin and tm.tol is None
    with pytest.raises(KeyError, match="F3, F4, tau"):
        tm.entry("F1", "theta")
    sys = tm.entry("tau", "theta").to_control(form="full")
    assert sys.input_labels == ["tau"] and sys.output_labels == ["theta"]
    with pytest.raises(ValueError, match="form"):
        tm.entry("tau", "theta").to_control(form="balanced")


def test_height_loop_is_the_exact_spring_damper():
    # Decoupled y-loop: m y'' = F3 - kp_y y - kd_y y'  ->  (1/m) / (s^2 + kd/m s + kp/m).
    e = transfer_matrix(_closed(THESIS, THESIS_GAINS)).entry("F3", "y")
    np.testing.assert_allclose(e.minimal.num, [1.0], rtol=1e-12)
    np.testing.assert_allclose(e.minimal.den, [1.0, 4.905, 9.81], rtol=1e-12)


def test_open_loop_pitch_channel_is_a_lagged_double_integrator():
    # theta'' = -L1 F1_act / I with F1_act' = (F1 - F1_act) / tau_motor.
    p = P.Planar3DofParams()
    e = transfer_matrix(_open(p)).entry("F1", "theta")
    np.testing.assert_allclose(e.minimal.num, [-p.L1 / (p.I * p.tau_motor)], rtol=1e-12)
    np.testing.assert_allclose(e.minimal.den, [1.0, 1.0 / p.tau_motor, 0.0, 0.0],
                               rtol=1e-12, atol=1e-12)
    assert e.minimal.relative_degree == 3


def test_explicit_cancellation_tolerance_is_used():
    lin = _closed(THESIS, THESIS_GAINS)
    tight = transfer_matrix(lin, tol=1e-300).entry("tau", "theta")
    assert tight.minimal.order == 6  # nothing is that close: no cancellation
    assert transfer_matrix(lin, tol=1e-6).entry("tau", "theta").minimal.order == 4


@pytest.mark.parametrize("response", [impulse, step])
def test_responses_match_the_state_space_simulation(response):
    lin = _closed(P.Planar3DofParams(), DEFAULT_GAINS)
    t = np.linspace(0.0, 5.0, 501)
    sim = (control.impulse_response if response is impulse else control.step_response)(
        lin.to_statespace(), T=t)
    outputs = np.asarray(sim.outputs)
    tm = transfer_matrix(lin)
    for i, out in enumerate(lin.outputs):
        for j, inp in enumerate(lin.inputs):
            tt, y = response(tm.entry(inp.name, out.name), t)
            np.testing.assert_allclose(tt, t)
            np.testing.assert_allclose(y, outputs[i, j], rtol=1e-6,
                                       atol=1e-9 * np.max(np.abs(outputs)))


# Every plant open loop, with its rigid-body integrators counted from the physics: planar
# x, y, theta free (double integrators); the sprung launcher follows the airframe, adding none;
# quad3d's translational drag makes its velocities decay, so only x, y, z and the three
# attitude angles with their rates stay at s = 0; the rig hangs on a cantilever (none).
PLANTS = {
    "planar3dof": (lambda: P.build(P.Planar3DofParams()), 6),
    "planar6dof": (lambda: planar6dof.build(planar6dof.Planar6DofParams()), 6),
    "planar6dof_ideal_motors": (lambda: planar6dof.build(dataclasses.replace(
        planar6dof.Planar6DofParams(), tau_motor=0.0)), 6),
    "quad3d": (lambda: quad3d.build(quad3d.Quad3dParams()), 9),
    "rig2d": (lambda: rig2d.build(rig2d.Rig2dParams()), 0),
}
TEST_OMEGA = np.array([0.3, 1.0, 7.0, 40.0, 300.0])


@pytest.fixture(scope="module", params=sorted(PLANTS))
def plant_open(request):
    build, integrators = PLANTS[request.param]
    model = build()
    lin = linearize(model, operating_point(model))
    return lin, transfer_matrix(lin), integrators


def _channel(lin: LinearModel, entry) -> tuple[int, int]:
    return ([o.name for o in lin.outputs].index(entry.output.name),
            [u.name for u in lin.inputs].index(entry.input.name))


def test_every_plant_has_monic_full_denominators_of_degree_n(plant_open):
    lin, tm, integrators = plant_open
    n = lin.A.shape[0]
    for e in tm.entries:
        assert e.full.order == n and e.full.den[0] == 1.0
        den = np.array(e.full.den)
        assert np.count_nonzero(den[n + 1 - integrators:]) == 0 and den[n - integrators] != 0
    # det(sI - A) by LU factorisation at a few frequencies: no eigenvalues involved.
    ref = [np.linalg.det(1j * w * np.eye(n) - lin.A) for w in TEST_OMEGA]
    np.testing.assert_allclose(np.polyval(tm.entries[0].full.den, 1j * TEST_OMEGA), ref,
                               rtol=1e-10)


def test_every_plant_full_forms_match_the_resolvent(plant_open):
    # C (jw I - A)^-1 B + D by a linear solve at a few frequencies: no polynomials involved.
    lin, tm, _ = plant_open
    n = lin.A.shape[0]
    ref = np.stack([lin.C @ np.linalg.solve(1j * w * np.eye(n) - lin.A, lin.B) + lin.D
                    for w in TEST_OMEGA])
    for e in tm.entries:
        i, j = _channel(lin, e)
        got = np.polyval(e.full.num, 1j * TEST_OMEGA) / np.polyval(e.full.den, 1j * TEST_OMEGA)
        np.testing.assert_allclose(got, ref[:, i, j], rtol=1e-9,
                                   atol=1e-12 * np.max(np.abs(ref[:, i, j])),
                                   err_msg=f"{e.input.name} -> {e.output.name}")


def test_every_plant_impulse_responses_match_the_state_space_simulation(plant_open):
    lin, tm, _ = plant_open
    t = np.linspace(0.0, 1.0, 201)
    sim = np.asarray(control.impulse_response(lin.to_statespace(), T=t).outputs)
    for e in tm.entries:
        i, j = _channel(lin, e)
        _, y = impulse(e, t)
        np.testing.assert_allclose(y, sim[i, j], rtol=0,
                                   atol=1e-5 * np.max(np.abs(sim[i, j])),
                                   err_msg=f"{e.input.name} -> {e.output.name}")


def test_rig_dc_gains_match_the_static_solve():
    # The rig has no pole at s = 0: G(0) = D - C A^-1 B.
    model = rig2d.build(rig2d.Rig2dParams())
    lin = linearize(model, operating_point(model))
    ref = lin.D - lin.C @ np.linalg.solve(lin.A, lin.B)
    for e in transfer_matrix(lin).entries:
        i, j = _channel(lin, e)
        for form in (e.full, e.minimal):
            np.testing.assert_allclose(form.num[-1] / form.den[-1], ref[i, j], rtol=1e-10,
                                       atol=1e-14 * np.max(np.abs(ref)))


def test_feedthrough_adds_d_times_the_characteristic_polynomial():
    model = rig2d.build(rig2d.Rig2dParams())
    lin = linearize(model, operating_point(model))
    lin = dataclasses.replace(lin, D=np.array([[0.5, 0.0], [0.0, -2.0]]))
    n = lin.A.shape[0]
    ref = np.stack([lin.C @ np.linalg.solve(1j * w * np.eye(n) - lin.A, lin.B) + lin.D
                    for w in TEST_OMEGA])
    tm = transfer_matrix(lin)
    for e in tm.entries:
        i, j = _channel(lin, e)
        got = np.polyval(e.full.num, 1j * TEST_OMEGA) / np.polyval(e.full.den, 1j * TEST_OMEGA)
        np.testing.assert_allclose(got, ref[:, i, j], rtol=1e-9)
    for inp, out, d in [("F1", "x", 0.5), ("F2", "theta", -2.0)]:
        full = tm.entry(inp, out).full
        assert full.relative_degree == 0 and full.num[0] == d


def test_coefficient_cut_must_be_below_one():
    with pytest.raises(ValueError, match="coeff_tol"):
        transfer_matrix(_open(P.Planar3DofParams()), coeff_tol=1.0)


def test_quad_height_channel_is_lag_drag_and_integrator():
    # m z'' = k (gamma1_act + ..) - m g - kd z', tau gamma1_act' = gamma1 - gamma1_act, so
    # z / gamma1 = (k / (m tau)) / (s (s + kd/m) (s + 1/tau)); over det(sI - A) =
    # s^9 (s + kd/m)^3 (s + 1/tau)^4 the full numerator is the rest. A weak channel
    # (k ~ 6e-6) whose leading coefficients an ss2tf difference of determinants loses.
    p = quad3d.Quad3dParams()
    model = quad3d.build(p)
    e = transfer_matrix(linearize(model, operating_point(model))).entry("gamma1", "z")
    drag, lag = -p.kd / p.m, -1.0 / p.tau_motor
    ref = p.k / (p.m * p.tau_motor) * np.poly([0.0] * 8 + [drag] * 2 + [lag] * 3)
    assert e.full.relative_degree == 3
    np.testing.assert_allclose(e.full.num, ref, rtol=1e-10, atol=0)
