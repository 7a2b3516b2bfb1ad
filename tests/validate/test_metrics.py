"""Per-shot metrics against closed forms on hand-built trajectories, and on a real simulation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from recoilctl.ocp.plants import planar3dof, quad3d
from recoilctl.validate.metrics import effort_key, shot_metrics, summary
from recoilctl.validate.scenario import ShotEvent
from recoilctl.validate.trajectory import Trajectory

DT = 1e-3
T = np.arange(3001) * DT
TRIM = np.array([10.0, 11.0])
PULSE = 0.6e-3


def planar(theta, theta_dot, shots, *, xy=None, u=None, saturated=None, command=None,
           info=None):
    """A planar3dof-shaped trajectory with the given pitch history."""
    x = np.zeros((len(T), 6))
    x[:, 2], x[:, 5] = theta, theta_dot
    if xy is not None:
        x[:, :2] = xy
    return Trajectory(
        t=T, x=x, u=np.tile(TRIM, (len(T), 1)) if u is None else u, d=np.zeros((len(T), 3)),
        states=planar3dof.STATES, controls=planar3dof.CONTROLS,
        disturbances=planar3dof.DISTURBANCES,
        shots=tuple(ShotEvent(i, c, f, PULSE, 1.3) for i, (c, f) in enumerate(shots)),
        saturated=np.zeros(len(T), bool) if saturated is None else saturated,
        attitude_states=("theta",),
        attitude_command=np.zeros((len(T), 1)) if command is None else command[:, None],
        info={"diverged": None} if info is None else info)


class Ringing:
    """:math:`C e^{-\\sigma s} \\sin(\\omega_d s + \\varphi)` for :math:`s = t - t_0 \\ge 0`,
    zero before."""

    def __init__(self, amp, zeta, wn, t0, phase=0.0):
        self.amp, self.sigma, self.wd = amp, zeta * wn, wn * np.sqrt(1 - zeta**2)
        self.wn, self.t0, self.phase = wn, t0, phase

    def __call__(self, t):
        s = np.asarray(t) - self.t0
        on = s >= 0
        s = np.where(on, s, 0.0)
        return np.where(on, self.amp * np.exp(-self.sigma * s)
                        * np.sin(self.wd * s + self.phase), 0.0)

    def rate(self):
        """The derivative, itself a ringing of amplitude C wn and phase + atan2(wd, -sigma)."""
        return Ringing(self.amp * self.wn, self.sigma / self.wn, self.wn, self.t0,
                       self.phase + np.arctan2(self.wd, -self.sigma))

    def peak(self):
        """First extremum after t0: the derivative's zero."""
        beta = np.arctan2(self.wd, self.sigma)
        s = ((beta - self.phase) % np.pi) / self.wd
        return abs(float(self(self.t0 + s)))

    def last_crossing(self, level):
        """Last time |f| = level: from the last extremum above it to the next zero, by brentq."""
        beta = np.arctan2(self.wd, self.sigma)
        k = np.arange(0, 400)
        ext = (beta + k * np.pi - self.phase) / self.wd
        ext = np.concatenate([[0.0], ext[ext > 0]])
        above = ext[np.abs(self(self.t0 + ext)) > level]
        if above.size == 0:
            return self.t0
        s0 = above[-1]
        zero = (np.floor((self.wd * s0 + self.phase) / np.pi) + 1) * np.pi
        s1 = (zero - self.phase) / self.wd
        return self.t0 + brentq(lambda s: abs(float(self(self.t0 + s))) - level, s0, s1,
                                xtol=1e-12)


A = np.radians(8.0)
RING = Ringing(A, 0.3, 12.0, 0.5)
# Bound of linear interpolation (|f''| dt^2 / 8) and of the sampled maximum.
INTERP_DEG = np.degrees(A * 12.0**2 * DT**2 / 8) + 1e-12


def test_damped_sinusoid_exit_peak_and_recovery():
    theta = RING(T)
    traj = planar(theta, RING.rate()(T), [(0.5, 0.5)])
    (m,) = shot_metrics(traj, trim_u=TRIM)
    # The exit falls between samples: barrel time 0.6 ms.
    np.testing.assert_allclose(m.exit_error_deg, np.degrees(abs(RING(0.5 + PULSE))),
                               rtol=0, atol=INTERP_DEG)
    assert m.exit_elevation_deg < 0 and m.exit_azimuth_deg == 0.0
    np.testing.assert_allclose(m.peak_deviation_deg, np.degrees(RING.peak()), rtol=0,
                               atol=INTERP_DEG)
    # 91.6 deg/s of initial rate against 8 deg: the 5 deg/s bound binds after the 0.5 deg one.
    t_err = RING.last_crossing(np.radians(0.5))
    t_rate = RING.rate().last_crossing(np.radians(5.0))
    assert t_rate > t_err
    assert m.recovered
    assert t_rate - 0.5 <= m.recovery_time_s <= t_rate - 0.5 + DT + 1e-12
    (loose,) = shot_metrics(traj, trim_u=TRIM, tol_rate_deg_s=1e6)
    assert t_err - 0.5 <= loose.recovery_time_s <= t_err - 0.5 + DT + 1e-12


def test_barrel_time_parameter_reads_the_attitude_at_exit():
    traj = planar(RING(T), RING.rate()(T), [(0.5, 0.5)])
    (m,) = shot_metrics(traj, trim_u=TRIM, barrel_time=0.02)
    np.testing.assert_allclose(m.exit_error_deg, np.degrees(abs(RING(0.52))), rtol=0,
                               atol=1e-12)


def test_inner_recovery_is_measured_against_the_attitude_command():
    # The inner loop tracks a command that itself rings; its error is a second, faster ringing.
    error = Ringing(np.radians(3.0), 0.6, 30.0, 0.5, phase=0.4)
    theta = RING(T)
    traj = planar(theta, RING.rate()(T), [(0.5, 0.5)], command=theta - error(T))
    (m,) = shot_metrics(traj, trim_u=TRIM, tol_rate_deg_s=1e6)
    t_inner = error.last_crossing(np.radians(0.5))
    assert t_inner - 0.5 <= m.recovery_time_inner_s <= t_inner - 0.5 + DT + 1e-12
    t_aim = RING.last_crossing(np.radians(0.5))
    assert t_aim - 0.5 <= m.recovery_time_s <= t_aim - 0.5 + DT + 1e-12


def test_pre_shot_tilt_counts_in_the_peak():
    # A feed-forward tilt of 12 deg peaking 0.1 s before the commanded shot, larger than the
    # 8 deg ringing the shot leaves; the trigger fires 0.05 s late.
    tilt = -np.radians(12.0) * np.exp(-0.5 * ((T - 0.4) / 0.01) ** 2)
    ring = Ringing(A, 0.3, 12.0, 0.55)
    theta = tilt + ring(T)
    traj = planar(theta, np.gradient(theta, T), [(0.5, 0.55)])
    (m,) = shot_metrics(traj, trim_u=TRIM)
    np.testing.assert_allclose(m.peak_deviation_deg, 12.0, rtol=1e-9)
    assert m.window_s == (0.25, 3.0)
    (short,) = shot_metrics(traj, trim_u=TRIM, pre_window=0.05)
    np.testing.assert_allclose(short.peak_deviation_deg, np.degrees(ring.peak()), rtol=0,
                               atol=INTERP_DEG)


def test_window_never_reaches_back_past_the_previous_shot():
    shots = [(0.5, 0.5), (0.6, 0.6), (2.0, 2.0)]
    traj = planar(np.zeros_like(T), np.zeros_like(T), shots)
    windows = [m.window_s for m in shot_metrics(traj, trim_u=TRIM, pre_window=0.25)]
    np.testing.assert_allclose(windows, [(0.25, 0.5 + PULSE), (0.5, 1.75), (1.75, 3.0)],
                               rtol=0, atol=1e-12)


def test_burst_of_n_shots_gives_n_rows():
    rings = [Ringing(np.radians(a), 0.5, 15.0, t0) for a, t0 in ((6, 0.4), (-4, 1.2), (5, 2.1))]
    theta = sum(r(T) for r in rings)
    rate = sum(r.rate()(T) for r in rings)
    traj = planar(theta, rate, [(r.t0 - 0.01, r.t0) for r in rings])
    rows = shot_metrics(traj, trim_u=TRIM)
    assert [m.shot for m in rows] == [0, 1, 2]
    np.testing.assert_allclose([m.fired_s for m in rows], [0.4, 1.2, 2.1])
    expected = [np.degrees(abs(sum(r(r0.t0 + PULSE) for r in rings))) for r0 in rings]
    np.testing.assert_allclose([m.exit_error_deg for m in rows], expected, rtol=0, atol=2e-4)
    # The middle shot kicks the other way: the barrel goes up.
    assert rows[1].exit_elevation_deg > 0 > rows[0].exit_elevation_deg
    s = summary(rows).as_dict()  # typed Summary; its JSON keys
    assert s["n_shots"] == 3 and s["status"] == "ok"
    np.testing.assert_allclose(s["exit_error_deg_max"], max(expected), rtol=0, atol=2e-4)
    np.testing.assert_allclose(s["exit_error_deg_mean"], np.mean(expected), rtol=0, atol=2e-4)


def test_diverged_run_is_unstable_with_no_numbers():
    traj = planar(RING(T), RING.rate()(T), [(0.5, 0.5), (1.0, 1.0)], info={"diverged": 1.4})
    rows = shot_metrics(traj, trim_u=TRIM)
    assert len(rows) == 2
    for m in rows:
        d = m.as_dict()
        assert d["status"] == "unstable" and d["recovered"] is False
        assert all(d[k] is None for k in ("exit_error_deg", "peak_deviation_deg",
                                          "recovery_time_s", "recovery_time_inner_s",
                                          "control_effort_N2s", "saturation_time_s"))
    s = summary(rows).as_dict()  # typed Summary; its JSON keys
    assert s["status"] == "unstable" and s["peak_deviation_deg_max"] is None


def test_unsettled_response_reports_no_recovery_time():
    # Settles at 1 deg off the aim: never within 0.5 deg.
    theta = np.where(T >= 0.5, np.radians(1.0), 0.0)
    (m,) = shot_metrics(planar(theta, np.zeros_like(T), [(0.5, 0.5)]), trim_u=TRIM)
    assert m.recovery_time_s is None and m.recovered is False
    assert m.recovered_inner is False
    assert summary([m]).as_dict()["recovery_time_s_max"] is None


def test_control_effort_and_saturation_time():
    offset = 0.7
    u = np.tile(TRIM, (len(T), 1))
    u[:, 1] += offset
    saturated = (T >= 1.0) & (T < 1.3)
    traj = planar(np.zeros_like(T), np.zeros_like(T), [(0.5, 0.52)], u=u, saturated=saturated)
    (m,) = shot_metrics(traj, trim_u=TRIM)
    a, b = m.window_s
    np.testing.assert_allclose(m.control_effort, offset**2 * (b - a), rtol=1e-12)
    np.testing.assert_allclose(m.saturation_time_s, 0.3, rtol=1e-9)
    assert m.as_dict()["control_effort_N2s"] == m.control_effort


def test_position_excursion_from_the_commanded_position():
    # Drift of 1 cm before the shot is not the shot's; a 5 cm, 0.4 s half-sine bump after is.
    x = 0.01 + np.where((T > 0.5) & (T < 0.9), 0.05 * np.sin(np.pi * (T - 0.5) / 0.4), 0.0)
    y = np.where(T > 0.5, -0.02, 0.0)
    traj = planar(np.zeros_like(T), np.zeros_like(T), [(0.5, 0.5)],
                  xy=np.column_stack([x, y]))
    (m,) = shot_metrics(traj, trim_u=TRIM)
    np.testing.assert_allclose(m.peak_position_excursion_m, np.hypot(0.05, 0.02), rtol=1e-9)
    np.testing.assert_allclose(m.final_position_excursion_m, 0.02, rtol=1e-9)


def test_effort_keys_carry_units():
    assert effort_key("N^2*s") == "control_effort_N2s"
    assert effort_key("rad^4/s^3") == "control_effort_rad4_s3"


def quad_trajectory(eta):
    n = len(T)
    x = np.zeros((n, 12))
    x[:, 3:6] = eta
    return Trajectory(t=T, x=x, u=np.zeros((n, 4)), d=np.zeros((n, 1)), states=quad3d.STATES,
                      controls=quad3d.CONTROLS, disturbances=quad3d.DISTURBANCES,
                      shots=(ShotEvent(0, 0.5, 0.5, PULSE, 1.3),),
                      saturated=np.zeros(n, bool), attitude_states=("phi", "theta", "psi"),
                      attitude_command=np.zeros((n, 3)), info={"diverged": None})


@pytest.mark.parametrize("n", [(1.0, 0.0, 0.0), (0.3, -0.8, 0.2)])
def test_quad3d_pointing_error_of_a_known_rotation(n):
    eta = np.array([0.1, 0.2, 0.3])
    aim = np.array([0.0, 0.05, -0.1])
    rot = ca.Function("R", [], [quad3d.rotation_zyx(*eta)])()["o0"].full()
    rot_aim = ca.Function("R", [], [quad3d.rotation_zyx(*aim)])()["o0"].full()
    unit = np.array(n) / np.linalg.norm(n)
    expected = np.degrees(np.arccos(np.clip((rot @ unit) @ (rot_aim @ unit), -1, 1)))
    (m,) = shot_metrics(quad_trajectory(np.tile(eta, (len(T), 1))), trim_u=np.zeros(4),
                        aim=aim, launcher_direction=n)
    np.testing.assert_allclose(m.exit_error_deg, expected, rtol=1e-9)
    np.testing.assert_allclose(m.peak_deviation_deg, expected, rtol=1e-9)
    assert "control_effort_rad4_s3" in m.as_dict()


@pytest.mark.parametrize("eta, n, elevation, azimuth", [
    ((0.0, 0.0, 0.3), (1, 0, 0), 0.0, -0.3),   # yaw left: the shot goes left
    ((0.0, 0.2, 0.0), (1, 0, 0), -0.2, 0.0),   # pitch nose-down about +y: the shot goes low
    ((0.25, 0.0, 0.0), (0, 1, 0), 0.25, 0.0),  # roll with a barrel along +y: it rises
])
def test_quad3d_elevation_and_azimuth(eta, n, elevation, azimuth):
    (m,) = shot_metrics(quad_trajectory(np.tile(eta, (len(T), 1))), trim_u=np.zeros(4),
                        launcher_direction=n)
    np.testing.assert_allclose([m.exit_elevation_deg, m.exit_azimuth_deg],
                               np.degrees([elevation, azimuth]), rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def simulated():
    from recoilctl.design import planar_pid
    from recoilctl.ocp.recoil.launcher import preset
    from recoilctl.ocp.recoil.mount import recoil_input
    from recoilctl.ocp.plants.trim import operating_point
    from recoilctl.validate.scenario import Scenario
    from recoilctl.validate.simulate import simulate

    model = planar3dof.build()
    op = operating_point(model)
    c = planar_pid(model, op, gains=dict(kp_theta=2.1, kd_theta=0.42, kp_x=0.48, kd_x=0.51,
                                         kp_y=19.6, kd_y=10.5), rate_hz=250)
    sc = Scenario(t_end=3.0, output_dt=0.001, x0=op.x, pulse=preset("thesis-32acp").pulse(),
                  recoil_input=recoil_input(model, offset=0.05), shots=(0.5,))
    return simulate(model, c, sc), op


def test_simulated_planar_pid_shot(simulated):
    traj, op = simulated
    theta = traj.state("theta")
    (m,) = shot_metrics(traj, trim_u=op.u)
    assert m.status == "ok"
    # Exit 0.593 ms after the pulse start, between the samples at 0.500 and 0.501 s.
    i = int(np.argmin(np.abs(traj.t - 0.5)))
    lo, hi = sorted(np.degrees(np.abs(theta[i:i + 2])))
    assert lo <= m.exit_error_deg <= hi
    (on_grid,) = shot_metrics(traj, trim_u=op.u, barrel_time=0.001)
    np.testing.assert_allclose(on_grid.exit_error_deg, np.degrees(abs(theta[i + 1])),
                               rtol=1e-12)
    # The recoil torque pitches the nose up by theta > 0, which turns the -x barrel down.
    assert on_grid.exit_elevation_deg < 0
    np.testing.assert_allclose(m.peak_deviation_deg, np.degrees(np.max(np.abs(theta))),
                               rtol=1e-12)
    # The x loop folds the kick's velocity into a pitch command (kd_x dv / kp_theta ~ 8.5 deg)
    # that the inner loop tracks first; the barrel comes back to the aim only once the x loop
    # has brought the vehicle home and the command back to zero.
    assert m.recovered and m.recovered_inner
    assert 0 < m.recovery_time_inner_s < m.recovery_time_s < 3.0 - 0.5
    assert m.saturation_time_s == 0.0
    assert m.control_effort > 0
    assert m.peak_position_excursion_m > m.final_position_excursion_m
