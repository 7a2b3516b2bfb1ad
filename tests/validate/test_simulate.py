"""Nonlinear closed-loop simulation: exact impulse delivery, ZOH, agreement with the linear loop."""

from __future__ import annotations

import csv
import io
import json

import casadi as ca
import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from recoilctl.design.laws.pid import planar_pid
from recoilctl.linearize import linearize
from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.recoil.launcher import preset
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.ocp.recoil.pulse import pulse
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.simulate import SimulationError, simulate

GAINS = dict(kp_theta=2.1, kd_theta=0.42, kp_x=0.48, kd_x=0.51, kp_y=19.6, kd_y=10.5)
OFFSET = 0.05


@pytest.fixture(scope="module")
def plant():
    model = planar3dof.build()
    return model, operating_point(model)


def scenario(model, op, **kw):
    base = dict(t_end=0.6, output_dt=0.0005, x0=op.x, pulse=preset("thesis-32acp").pulse(),
                recoil_input=recoil_input(model, offset=OFFSET), shots=(0.1013,))
    base.update(kw)
    return Scenario(**base)


@pytest.mark.parametrize("rate_hz", [50.0, 250.0, 1000.0])
def test_impulse_delivered_is_exact_whatever_the_rate(plant, rate_hz):
    model, op = plant
    ctrl = planar_pid(model, op, gains=GAINS, rate_hz=rate_hz)
    sc = scenario(model, op, t_end=0.12, output_dt=1e-4)
    with_shot = simulate(model, ctrl, sc)
    without = simulate(model, ctrl, scenario(model, op, t_end=0.12, output_dt=1e-4, shots=()))
    k = np.searchsorted(with_shot.t, with_shot.shots[0].end)  # first output after the pulse
    jump = with_shot.x[k] - without.x[k]
    m, inertia = model.params.m, model.params.I
    impulse = sc.pulse.impulse
    np.testing.assert_allclose(m * jump[model.state_index("x_dot")], impulse, rtol=1e-3)
    np.testing.assert_allclose(inertia * jump[model.state_index("theta_dot")], OFFSET * impulse,
                               rtol=1e-3)


def replay(model, sc, traj, rate_hz):
    """The states at ``traj.t`` integrated again from ``traj``'s held commands by scipy's
    DOP853 at rtol 1e-13, one sample (and the pulse) at a time."""
    x, u, d = model.f.mx_in(0), model.f.mx_in(1), model.f.mx_in(2)
    f = ca.Function("f", [x, u, d], [model.f(x, u, d, model.p)]).expand()
    b, shot = np.asarray(sc.recoil_input), traj.shots[0]
    period = 1.0 / rate_hz
    cuts = np.unique(np.round(np.concatenate(
        [np.arange(0.0, sc.t_end + 1e-12, period), [shot.fired, shot.end, sc.t_end]]), 12))
    state, rows = np.asarray(sc.x0, dtype=float), [np.asarray(sc.x0, dtype=float)]
    for a, c in zip(cuts[:-1], cuts[1:]):
        held = traj.u[np.searchsorted(traj.t, np.floor(a / period + 1e-9) * period - 1e-12)]
        outputs = traj.t[(traj.t > a + 1e-12) & (traj.t <= c + 1e-12)]
        sol = solve_ivp(lambda t, x: np.asarray(f(x, held, b * sc.pulse.force(t - shot.fired))
                                                ).ravel(),
                        (a, c), state, method="DOP853", rtol=1e-13, atol=1e-15,
                        t_eval=np.union1d(outputs, [c]))
        rows.extend(sol.y.T[np.isin(sol.t, outputs)])
        state = sol.y[:, -1]
    return np.array(rows)


def test_integration_agrees_with_an_independent_integrator(plant):
    model, op = plant
    ctrl = planar_pid(model, op, gains=GAINS, rate_hz=250.0)
    sc = scenario(model, op, t_end=0.3)
    traj = simulate(model, ctrl, sc)
    ref = replay(model, sc, traj, 250.0)
    assert ref.shape == traj.x.shape
    # through the pulse, to within what rtol 1e-10 promises
    assert np.max(np.abs(traj.x - ref) / (1.0 + np.abs(ref))) < 5e-9
    loose = simulate(model, ctrl, sc, rtol=1e-6, atol=1e-8)
    assert np.max(np.abs(loose.x - replay(model, sc, loose, 250.0)) / (1.0 + np.abs(ref))) > 5e-9


def test_a_non_finite_command_stops_the_simulation_with_its_time(plant):
    model, op = plant
    ctrl = planar_pid(model, op, gains=GAINS, rate_hz=250.0)
    step = ctrl.step
    ctrl.step = lambda t, x, z: (np.full(model.nu, np.nan) if t >= 0.05 else step(t, x, z)[0],
                                 z)
    with pytest.raises(SimulationError, match=r"commanded \[nan nan\] at t = 0.052 s"):
        simulate(model, ctrl, scenario(model, op, t_end=0.2))


def test_commands_are_held_between_samples(plant):
    model, op = plant
    ctrl = planar_pid(model, op, gains=GAINS, rate_hz=100.0)
    traj = simulate(model, ctrl, scenario(model, op, t_end=0.3, output_dt=0.001))
    sample = np.floor(traj.t * 100.0 + 1e-9).astype(int)
    for k in np.unique(sample)[:-1]:
        rows = traj.u[sample == k]
        np.testing.assert_array_equal(rows, np.broadcast_to(rows[0], rows.shape))
    assert len(np.unique(traj.u[:, 0])) > 5


def test_small_kick_matches_the_linear_closed_loop(plant):
    model, op = plant
    ctrl = planar_pid(model, op, gains=GAINS, rate_hz=4000.0)
    impulse = 1e-4
    kick = pulse("rectangle", impulse=impulse, duration=1e-4)
    traj = simulate(model, ctrl, scenario(model, op, t_end=3.0, output_dt=0.002, pulse=kick,
                                          shots=(0.0,)))
    lin = linearize(model, op, controller=ctrl)
    sys = control.ss(lin.A, lin.B @ recoil_input(model, offset=OFFSET)[:, None], lin.C, 0)
    resp = control.impulse_response(sys, T=traj.t)
    theta_lin = impulse * resp.outputs[2]
    theta = traj.state("theta")
    err = np.linalg.norm(theta - theta_lin) / np.linalg.norm(theta_lin)
    assert err < 0.02


def test_unstable_gains_are_reported_as_diverged(plant):
    model, op = plant
    ctrl = planar_pid(model, op, gains=dict(GAINS, kp_theta=-2.0), rate_hz=250.0)
    traj = simulate(model, ctrl, scenario(model, op, t_end=5.0))
    assert traj.info["diverged"] is not None
    assert traj.t[-1] < 5.0
    # it stops within the sample in which the tilt passed 90 degrees
    assert np.abs(traj.state("theta")[-1]) > np.pi / 2 - 0.05
    assert traj.t[-1] - traj.info["diverged"] <= 1.0 / 250.0


def test_trigger_jitter_is_seeded_and_bounded(plant):
    model, op = plant
    sc = scenario(model, op, shots=(0.1, 0.3, 0.5), trigger_jitter=0.005, seed=7)
    delays = [s.fired - s.commanded for s in sc.shot_events()]
    assert all(0.0 <= d <= 0.005 for d in delays)
    assert len(set(delays)) == 3
    assert delays == [s.fired - s.commanded for s in sc.shot_events()]
    other = scenario(model, op, shots=(0.1, 0.3, 0.5), trigger_jitter=0.005, seed=8)
    assert delays != [s.fired - s.commanded for s in other.shot_events()]


def test_sensor_noise_and_delay_are_reproducible(plant):
    model, op = plant
    ctrl = planar_pid(model, op, gains=GAINS, rate_hz=250.0)
    kw = dict(t_end=0.3, sensor_noise={"theta": 0.002, "theta_dot": 0.0027},
              sensor_delay=0.004, seed=3)
    a = simulate(model, ctrl, scenario(model, op, **kw))
    b = simulate(model, ctrl, scenario(model, op, **kw))
    c = simulate(model, ctrl, scenario(model, op, **dict(kw, seed=4)))
    clean = simulate(model, ctrl, scenario(model, op, t_end=0.3))
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)
    assert not np.array_equal(a.x, clean.x)


def test_sensor_delay_delays_the_reaction(plant):
    model, op = plant
    ctrl = planar_pid(model, op, gains=GAINS, rate_hz=1000.0)
    fast = simulate(model, ctrl, scenario(model, op, t_end=0.3))
    slow = simulate(model, ctrl, scenario(model, op, t_end=0.3, sensor_delay=0.02))
    fired = fast.shots[0].fired
    k = np.searchsorted(fast.t, fired + 0.01)
    # 10 ms after the shot the undelayed loop already counters; the delayed one still coasts
    assert np.abs(slow.control("F2")[k] - op.u[1]) < 1e-9 < np.abs(fast.control("F2")[k]
                                                                       - op.u[1])


def test_csv_and_json_carry_names_and_units(plant):
    model, op = plant
    ctrl = planar_pid(model, op, gains=GAINS, rate_hz=250.0)
    traj = simulate(model, ctrl, scenario(model, op, t_end=0.2, output_dt=0.01))
    rows = list(csv.reader(io.StringIO(traj.to_csv())))
    assert rows[0][:4] == ["t [s]", "x [m]", "y [m]", "theta [rad]"]
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(data[:, 3], traj.state("theta"), rtol=1e-9, atol=1e-15)
    doc = json.loads(json.dumps(traj.as_dict()))
    assert doc["shots"][0]["commanded"] == pytest.approx(0.1013)
    np.testing.assert_allclose(doc["states"]["theta"], traj.state("theta"))
    assert len(doc["t"]) == 21
