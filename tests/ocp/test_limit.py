"""Physical-limit OCP against closed forms: minimum-effort double integrator, exact impulse,
bang-bang pitch optima with ideal rotors (one shot, and the firing search's shortest interval
between two), the aim/position trade, and the nonlinear simulator's replay."""

import json
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest

from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.recoil.launcher import preset
from recoilctl.ocp.limit.single_shot import physical_limit
from recoilctl.validate.replay import OpenLoopReplay, replay
from recoilctl.ocp.plants.model import assemble, parameter_symbols
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.ocp.plants.params import param
from recoilctl.ocp.recoil.pulse import pulse_from_samples
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.limit.transcription import (TranscriptionSettings, multiple_shooting,
                                               shooting_grid)
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.sweep.pareto import pareto_front
from recoilctl.validate.firing import FiringSearch, firing_interval
from recoilctl.validate.metrics import shot_metrics
from recoilctl.validate.requirements import BurstCheck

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


def _pointing_burst(model, op, b, *, band_deg):
    """``fly(interval)`` for the firing search: two shots that far apart, judged by whether the
    physical limit holds the peak deviation over both windows within ``band_deg``."""
    t1 = 0.1

    def fly(interval):
        sol = physical_limit(model, op, pulse=PULSE, recoil_input=b,
                             shots=(t1, round(t1 + interval, 9)), t_end=t1 + interval + 0.1,
                             rate_hz=RATE_HZ, pre_window=0.1, t_start=0.0, exit_tol_deg=None,
                             position_weight=0.0)
        assert sol.success
        wide = sol.peak_deviation_deg > band_deg
        return BurstCheck(exit_error_deg=sol.exit_error_deg,
                          station_excursion_m=sol.peak_position_excursion_m,
                          max_tilt_deg=float(np.degrees(np.max(np.abs(sol.state("theta"))))),
                          recovered=True,
                          misses=(f"peak {sol.peak_deviation_deg:.4f} deg",) if wide else ())

    return fly


def test_the_firing_search_on_two_shots_finds_the_bang_bang_bound(ideal):
    # Between the kicks the rate must swing from omega - w0 (after the first) to -w1 (before the
    # second) at <= alpha; each pre-spin is at most 2 sqrt(alpha P) (a stroke across the band),
    # so interval >= 2 (omega - 2 sqrt(alpha P)) / alpha, and that is reachable. Above the
    # one-shot limit's dip the peak falls with the interval, as the bisection assumes.
    model, op, b = ideal
    omega, alpha = _bang_bang(model)
    band = 1.2 * omega**2 / (16 * alpha)
    bound = 2 * (omega - 2 * np.sqrt(alpha * band)) / alpha
    fly = _pointing_burst(model, op, b, band_deg=np.degrees(band))
    step = 1 / RATE_HZ
    f = firing_interval(fly, rate_hz=RATE_HZ,
                        search=FiringSearch(shots=2, shortest_s=0.016, longest_s=0.06,
                                            resolution_s=step))
    assert bound <= f.interval_s <= bound + 2 * step
    low, high = f.bracket_s
    assert high == f.interval_s
    np.testing.assert_allclose(low, f.interval_s - step, atol=1e-12)
    flown = dict(f.evaluations)
    assert flown[high].meets and not flown[low].meets
    # A bisection over the 12 samples, not a scan of them.
    assert len(f.evaluations) <= 6
    # Half the band: not even the longest interval holds it (the one-shot limit is above it).
    miss = firing_interval(_pointing_burst(model, op, b, band_deg=0.5 * np.degrees(band)),
                           rate_hz=RATE_HZ, search=FiringSearch(shots=2, shortest_s=0.04,
                                                                longest_s=0.04))
    assert miss.interval_s is None and miss.bracket_s == (0.04, None)
    assert miss.misses[0].startswith("peak ")
    with pytest.raises(ValueError, match="no whole sample"):
        firing_interval(fly, rate_hz=RATE_HZ,
                        search=FiringSearch(shots=2, shortest_s=0.0401, longest_s=0.0439))


def test_tightening_the_excursion_bound_walks_the_aim_position_front(ideal):
    """Epsilon-constraint: the aim-only optimum, then the peak minimised under tighter bounds on
    the excursion, each warm-started from the last; every bound holds, and the points are
    mutually non-dominated by the sweeps' Pareto front."""
    model, op, b = ideal
    common = dict(pulse=PULSE, recoil_input=b, shots=(0.1,), t_end=0.3, rate_hz=RATE_HZ,
                  pre_window=0.1)
    sols = [physical_limit(model, op, **common)]
    r0 = sols[0].peak_position_excursion_m
    for fraction in (0.97, 0.94):
        sols.append(physical_limit(model, op, excursion_bound_m=fraction * r0,
                                   initial=sols[-1], **common))
        assert sols[-1].problem.excursion_bound_m == fraction * r0
    assert all(sol.success for sol in sols)
    for loose, tight in zip(sols, sols[1:]):
        assert tight.peak_position_excursion_m <= tight.problem.excursion_bound_m + 1e-6
        assert tight.peak_deviation_deg > loose.peak_deviation_deg
    # The warm start changes IPOPT's path, not where it ends.
    cold = physical_limit(model, op, excursion_bound_m=0.94 * r0, **common)
    np.testing.assert_allclose(cold.peak_deviation_deg, sols[-1].peak_deviation_deg, rtol=1e-6)
    rows = [(sol.peak_deviation_deg, sol.peak_position_excursion_m) for sol in sols]
    assert pareto_front(rows) == [0, 1, 2]
    # The feedback-only optimum (no preview) is worse on aim than the tightest bound's point and
    # holds position less well: that point dominates it.
    late = physical_limit(model, op, preview=False, **common)
    late_row = (late.peak_deviation_deg, late.peak_position_excursion_m)
    assert late_row[0] > rows[-1][0] and late_row[1] > rows[-1][1]
    assert pareto_front(rows + [late_row]) == [0, 1, 2]


def test_the_three_axis_limit_is_the_barrels_angle_from_the_aim():
    """An off-axis launcher (3 cm right of the roll axis) kicks pitch and yaw. The 3-D OCP's
    figures are the angle between barrel and aim: replayed through CVODES and judged by the
    validation's own measure (scipy rotations of the barrel), they are the same, and the
    barrel leaves on aim although the vehicle yaws (short horizon, nodes on the samples, to
    keep the 16-state solve short)."""
    from recoilctl.ocp.plants import quad3d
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
