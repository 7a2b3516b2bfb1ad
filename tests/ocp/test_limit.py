"""Physical-limit OCP against closed forms: minimum-effort double integrator, exact impulse,
bang-bang pitch optima with ideal rotors, and the nonlinear simulator's replay."""

import json
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest

from recoilctl.ocp import planar3dof
from recoilctl.ocp.launcher import preset
from recoilctl.ocp.limit import pareto_aim_vs_position, physical_limit, shortest_interval
from recoilctl.validate.replay import OpenLoopReplay, replay
from recoilctl.ocp.model import assemble, parameter_symbols
from recoilctl.ocp.mount import recoil_input
from recoilctl.ocp.params import param
from recoilctl.ocp.recoil import pulse_from_samples
from recoilctl.ocp.signals import Signal
from recoilctl.ocp.transcription import TranscriptionSettings, multiple_shooting, shooting_grid
from recoilctl.ocp.trim import operating_point
from recoilctl.validate.metrics import shot_metrics

RATE_HZ = 250.0
OFFSET = 0.05
PULSE = preset("thesis-32acp").pulse()


@dataclass(frozen=True)
class UnitMass:
    m: float = param(1.0, "kg", "mass", minimum=0.0)


def _double_integrator():
    """m q'' = u + d: the textbook minimum-effort plant."""
    p, s = parameter_symbols(UnitMass())
    x, u, d = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("d", 1)
    return assemble("double_integrator", UnitMass(),
                    states=(Signal("q", "m", "position"), Signal("v", "m/s", "velocity")),
                    controls=(Signal("u", "N", "force"),),
                    disturbances=(Signal("d", "N", "recoil force"),),
                    outputs=(Signal("q", "m", "position"),), x=x, u=u, d=d, p=p,
                    xdot=ca.vertcat(x[1], (u + d) / s["m"]), y=x[0],
                    u_min=np.array([-100.0]), u_max=np.array([100.0]),
                    u_nominal=np.array([0.0]))


@pytest.mark.parametrize("n", [10, 40])
def test_min_effort_double_integrator_matches_the_closed_form(n):
    # (0,0) -> (1,0) in T = 1 s: u*(t) = 6 - 12 t, cost 12. With u held over n samples the
    # exact discrete optimum is u_k = (6 - 12 t_k+1/2) c, cost 12 c, c = n^2 / (n^2 - 1).
    model = _double_integrator()
    grid = shooting_grid(0.0, 1.0, rate_hz=n, settings=TranscriptionSettings(max_step=0.5 / n))
    opti = ca.Opti()
    sh = multiple_shooting(opti, model, grid, x0=np.zeros(2))
    opti.subject_to(sh.X[:, -1] == np.array([1.0, 0.0]))
    opti.minimize(ca.sumsqr(sh.U) / n)
    opti.solver("ipopt", TranscriptionSettings().ipopt_options())
    sol = opti.solve()
    u = np.asarray(sol.value(sh.U)).ravel()
    mid = grid.samples + 0.5 / n
    c = n**2 / (n**2 - 1)
    np.testing.assert_allclose(u, (6 - 12 * mid) * c, atol=1e-7)
    np.testing.assert_allclose(sol.value(opti.f), 12 * c, rtol=1e-9)
    np.testing.assert_allclose(sol.value(opti.f), 12.0, rtol=1.5 / n**2)


def test_transcription_delivers_the_pulse_impulse_exactly():
    # RK4 integrates a parabola, and each linear piece of a table, exactly: the velocity jump
    # is the impulse whatever the pulse resolution, provided the table's knots are nodes.
    model = _double_integrator()
    table = pulse_from_samples([0.0, 0.1e-3, 0.6e-3], [0.0, 4000.0, 0.0], impulse=1.325)
    for kick, steps in ((PULSE, 4), (table, 6)):
        grid = shooting_grid(0.0, 0.01, rate_hz=500.0, fired=(0.0031,), pulse=kick,
                             settings=TranscriptionSettings(pulse_steps=steps))
        opti = ca.Opti()
        sh = multiple_shooting(opti, model, grid, x0=np.zeros(2), pulse=kick,
                               recoil_input=np.ones(1))
        opti.subject_to(sh.U == 0)
        opti.minimize(0)
        opti.solver("ipopt", TranscriptionSettings().ipopt_options())
        v = opti.solve().value(sh.X[1, -1])
        np.testing.assert_allclose(v, kick.impulse, rtol=1e-12)
        inside = np.isfinite(grid.fired)
        assert inside.sum() == steps
        for knot in 0.0031 + kick.breakpoints():
            grid.node(knot)


def _bang_bang(model):
    """Kick rate :math:`\\Delta\\omega = Q J / I` [rad/s] and the largest pitch acceleration
    :math:`\\alpha = f_{max} L / I` [rad/s^2] (one side off, the other at full thrust)."""
    p = model.params
    return OFFSET * PULSE.impulse / p.I, p.f_max * p.L2 / p.I


@pytest.fixture(scope="module")
def default_limit():
    """Default study (lagged rotors): shot at 0.5 s, horizon 0.25 s before to 0.35 s after."""
    model = planar3dof.build()
    op = operating_point(model)
    sol = physical_limit(model, op, pulse=PULSE, recoil_input=recoil_input(model, offset=OFFSET),
                         shots=(0.5,), t_end=0.85, rate_hz=RATE_HZ)
    return model, op, sol


def test_default_limit_pre_spins_against_the_kick(default_limit):
    model, op, sol = default_limit
    assert sol.success
    assert sol.exit_error_deg <= 0.05 + 1e-6
    omega, alpha = _bang_bang(model)
    # Any controller that can only react at the first sample after the kick: the vehicle spins
    # freely for one sample (from the pulse's centroid), then brakes at the largest torque.
    feedback_only = np.degrees(omega * (1 / RATE_HZ - PULSE.duration / 2)
                               + omega**2 / (2 * alpha))
    assert sol.peak_deviation_deg < 0.25 * feedback_only
    assert sol.peak_deviation_deg >= np.degrees(omega**2 / (16 * alpha)) * 0.9
    # The manoeuvre starts before the shot: at the kick the rotors already push against it.
    k = int(np.searchsorted(sol.t, 0.5))
    f1, f2 = sol.state("F1_act")[k], sol.state("F2_act")[k]
    assert -f1 * model.params.L1 + f2 * model.params.L2 < -0.5
    assert sol.state("theta_dot")[k] < -0.5
    assert sol.lead_time_s() > 0.05
    assert np.all(sol.u >= model.u_min - 1e-9) and np.all(sol.u <= model.u_max + 1e-9)


def test_replay_through_the_nonlinear_simulator_reproduces_the_optimum(default_limit):
    model, op, sol = default_limit
    traj = replay(model, op, sol)
    m = shot_metrics(traj, trim_u=op.u, pre_window=sol.problem.pre_window)[0]
    # RK4 on 1 ms steps against CVODES at 1e-10: the same measure to 1e-4 deg.
    np.testing.assert_allclose(m.peak_deviation_deg, sol.peak_deviation_deg, atol=1e-4)
    np.testing.assert_allclose(m.exit_error_deg, sol.exit_error_deg, atol=1e-4)
    np.testing.assert_allclose(m.peak_position_excursion_m, sol.peak_position_excursion_m,
                               atol=1e-5)
    ctrl = OpenLoopReplay(sol)
    np.testing.assert_allclose(ctrl(0.1, op.x), op.u)
    np.testing.assert_allclose(ctrl(float(sol.t_u[3]) + 1e-4, op.x), sol.u[3])
    d = json.loads(json.dumps(sol.as_dict()))
    assert d["peak_deviation_deg"] == sol.peak_deviation_deg
    assert len(d["x"]["theta"]) == len(d["t_s"]) and len(d["u"]["F1"]) == len(d["t_u_s"])


@pytest.fixture(scope="module")
def ideal():
    """Ideal rotors: the pitch axis is a double integrator with |theta''| <= alpha."""
    model = planar3dof.build(planar3dof.Planar3DofParams(tau_motor=0.0))
    return model, operating_point(model), recoil_input(model, offset=OFFSET)


def test_ideal_rotor_limit_is_the_bang_bang_optimum(ideal):
    # Pre-spin from rest at +P down to -P, kick, brake to rest at +P: each stroke takes half the
    # kick's rate, (omega/2)^2 = 4 alpha P, so P = omega^2 / (16 alpha). The metric samples
    # every 1 ms, which lets the discrete optimum sit slightly below the continuous one.
    model, op, b = ideal
    sol = physical_limit(model, op, pulse=PULSE, recoil_input=b, shots=(0.1,), t_end=0.2,
                         rate_hz=RATE_HZ, pre_window=0.1, exit_tol_deg=None,
                         position_weight=0.0)
    omega, alpha = _bang_bang(model)
    np.testing.assert_allclose(sol.peak_deviation_deg, np.degrees(omega**2 / (16 * alpha)),
                               rtol=0.05)


def test_ideal_rotor_feedback_only_limit_is_one_sample_of_free_spin_then_braking(ideal):
    model, op, b = ideal
    sol = physical_limit(model, op, pulse=PULSE, recoil_input=b, shots=(0.1,), t_end=0.2,
                         rate_hz=RATE_HZ, pre_window=0.1, exit_tol_deg=None,
                         position_weight=0.0, preview=False)
    omega, alpha = _bang_bang(model)
    expected = omega * (1 / RATE_HZ - PULSE.duration / 2) + omega**2 / (2 * alpha)
    np.testing.assert_allclose(sol.peak_deviation_deg, np.degrees(expected), rtol=1e-3)
    frozen = sol.t_u <= 0.1
    assert frozen.sum() == 26
    np.testing.assert_allclose(sol.u[frozen], np.tile(op.u, (26, 1)), atol=1e-9)


def test_shortest_interval_meets_the_bang_bang_bound(ideal):
    # Between the kicks the rate must swing from omega - w0 (after the first) to -w1 (before the
    # second) at <= alpha; each pre-spin is at most 2 sqrt(alpha P) (a stroke across the band),
    # so interval >= 2 (omega - 2 sqrt(alpha P)) / alpha, and that is reachable.
    model, op, b = ideal
    omega, alpha = _bang_bang(model)
    band = 1.2 * omega**2 / (16 * alpha)
    bound = 2 * (omega - 2 * np.sqrt(alpha * band)) / alpha
    fi = shortest_interval(model, op, pointing_tol_deg=np.degrees(band), pulse=PULSE,
                           recoil_input=b, rate_hz=RATE_HZ, pre_window=0.1, settle=0.1,
                           shortest=bound - 2 / RATE_HZ, longest=0.06, exit_tol_deg=None)
    assert bound <= fi.interval_s <= bound + 2 / RATE_HZ
    assert fi.solution.peak_deviation_deg <= np.degrees(band)
    intervals, peaks = np.array(fi.evaluations).T
    np.testing.assert_allclose(np.diff(intervals), 1 / RATE_HZ)
    assert intervals[-1] == fi.interval_s and np.all(peaks[:-1] > np.degrees(band))
    np.testing.assert_allclose(fi.firing_rate_hz, 1 / fi.interval_s)
    with pytest.raises(ValueError, match="no interval"):
        shortest_interval(model, op, pointing_tol_deg=0.5 * np.degrees(band), pulse=PULSE,
                          recoil_input=b, rate_hz=RATE_HZ, pre_window=0.1, settle=0.1,
                          shortest=0.04, longest=0.04, exit_tol_deg=None)


def test_pareto_front_trades_aim_for_position(ideal):
    model, op, b = ideal
    points = pareto_aim_vs_position(model, op, pulse=PULSE, recoil_input=b, shots=(0.1,),
                                    t_end=0.3, rate_hz=RATE_HZ, pre_window=0.1,
                                    fractions=(0.97, 0.94))
    assert points[0].excursion_bound_m is None
    assert all(p.success for p in points)
    r0 = points[0].peak_position_excursion_m
    np.testing.assert_allclose([p.excursion_bound_m for p in points[1:]],
                               [0.97 * r0, 0.94 * r0])
    for loose, tight in zip(points, points[1:]):
        assert tight.peak_position_excursion_m <= tight.excursion_bound_m + 1e-6
        assert tight.peak_deviation_deg > loose.peak_deviation_deg
    assert points[-1].as_dict()["excursion_bound_m"] == points[-1].excursion_bound_m


def test_the_three_axis_limit_is_the_barrels_angle_from_the_aim():
    """An off-axis launcher (3 cm right of the roll axis) kicks pitch and yaw. The 3-D OCP's
    figures are the angle between barrel and aim: replayed through CVODES and judged by the
    validation's own measure (scipy rotations of the barrel), they are the same, and the
    barrel leaves on aim although the vehicle yaws (short horizon, nodes on the samples, to
    keep the 16-state solve short)."""
    from recoilctl.ocp import quad3d
    params = quad3d.Quad3dParams(launcher_position=(0.0, 0.03, -0.05))
    model = quad3d.build(params)
    op = operating_point(model)
    sol = physical_limit(model, op, pulse=PULSE, recoil_input=recoil_input(model),
                         shots=(0.1,), t_end=0.25, rate_hz=RATE_HZ, output_dt=4e-3,
                         pre_window=0.05)
    assert sol.success
    m = shot_metrics(replay(model, op, sol), trim_u=op.u, pre_window=0.05,
                     launcher_direction=params.launcher_direction)[0]
    np.testing.assert_allclose(m.peak_deviation_deg, sol.peak_deviation_deg, atol=1e-4)
    np.testing.assert_allclose(m.exit_error_deg, sol.exit_error_deg, atol=1e-4)
    assert sol.exit_error_deg <= 0.05 + 1e-6 < sol.peak_deviation_deg
    assert np.degrees(np.max(np.abs(sol.state("psi")))) > 0.1
