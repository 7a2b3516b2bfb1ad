"""Station keeping, tilt, aim correction, the requirements check, the firing-interval bisection
and the verdict's requirement logic, against closed forms and synthetic results."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from recoilctl.ocp.plants import planar3dof, planar6dof, quad3d
from recoilctl.validate.aim_correction import aim_correction
from recoilctl.validate.firing import FiringSearch, firing_interval
from recoilctl.validate.metrics import shot_metrics, summary
from recoilctl.validate.requirements import Requirements, check, judged
from recoilctl.validate.run import BurstResult, DesignResult
from recoilctl.validate.scenario import ShotEvent
from recoilctl.validate.station import max_tilt_deg, station_excursion_m, tilt_deg
from recoilctl.validate.trajectory import Trajectory
from recoilctl.validate.verdict import verdict

DT = 1e-3
T = np.arange(4001) * DT
PULSE = 0.6e-3


def trajectory(plant, columns, shots=((0.5, 0.5),)):
    """A trajectory of ``plant``'s states with the given columns, zero elsewhere."""
    names = [s.name for s in plant.STATES]
    x = np.zeros((len(T), len(names)))
    for name, values in columns.items():
        x[:, names.index(name)] = values
    attitude = ("phi", "theta", "psi") if plant is quad3d else ("theta",)
    return Trajectory(t=T, x=x, u=np.zeros((len(T), len(plant.CONTROLS))),
                      d=np.zeros((len(T), len(plant.DISTURBANCES))), states=plant.STATES,
                      controls=plant.CONTROLS, disturbances=plant.DISTURBANCES,
                      shots=tuple(ShotEvent(i, c, f, PULSE, 1.3)
                                  for i, (c, f) in enumerate(shots)),
                      saturated=np.zeros(len(T), bool), attitude_states=attitude,
                      attitude_command=np.zeros((len(T), len(attitude))),
                      info={"diverged": None})


def test_station_excursion_is_measured_from_the_station_not_from_each_shot():
    """A vehicle sliding back 0.2 m at each of three shots and braking on a circle arc: the
    station excursion is the largest distance from the start, accumulated over the burst,
    while each shot's own excursion (from its shot-time position) stays 0.2 m."""
    steps = sum(np.clip((T - t0) / 0.2, 0.0, 1.0) for t0 in (0.5, 1.5, 2.5)) * -0.2
    height = 0.05 * np.sin(np.pi * np.clip((T - 0.5) / 3.0, 0.0, 1.0))
    traj = trajectory(planar3dof, {"x": 1.0 + steps, "y": 2.0 + height},
                      shots=((0.5, 0.5), (1.5, 1.5), (2.5, 2.5)))
    expected = np.max(np.hypot(steps, height))
    assert station_excursion_m(traj) == pytest.approx(expected, rel=1e-12)
    assert expected > 0.59  # three steps of 0.2 m, the arc's height on top near the end
    per_shot = shot_metrics(traj, trim_u=np.zeros(2))
    assert max(m.peak_position_excursion_m for m in per_shot) < 0.21


def test_planar_tilt_is_the_pitch_and_the_sprung_launchers_angle_is_not_tilt():
    theta = np.radians(25.0) * np.sin(2 * np.pi * T)
    traj = trajectory(planar3dof, {"theta": theta})
    assert max_tilt_deg(traj) == pytest.approx(25.0, rel=1e-6)
    sprung = trajectory(planar6dof, {"theta": 0.1 * theta, "phi": theta})
    assert max_tilt_deg(sprung) == pytest.approx(2.5, rel=1e-6)


def test_three_axis_tilt_is_the_angle_of_the_body_vertical_from_the_inertial_vertical():
    """Against the rotation matrix of Eq. (2.33): tilt = angle(R e_z, e_z), whatever the yaw."""
    rng = np.random.default_rng(3)
    eta = rng.uniform(-0.6, 0.6, size=(len(T), 3))
    traj = trajectory(quad3d, {"phi": eta[:, 0], "theta": eta[:, 1], "psi": eta[:, 2]})
    got = tilt_deg(traj)
    for i in rng.integers(0, len(T), 20):
        r = ca.Function("R", [], [quad3d.rotation_zyx(*eta[i])])()["o0"].full()
        expected = math.degrees(math.acos(np.clip(r[2, 2], -1, 1)))
        assert got[i] == pytest.approx(expected, abs=1e-9)


def test_aim_correction_is_the_negated_mean_and_keeps_the_spread():
    exits = [(-0.3, 0.1), (-0.5, -0.1), (-0.4, 0.3), (None, None)]
    c = aim_correction(exits)
    assert (c.elevation_deg, c.azimuth_deg) == pytest.approx((0.4, -0.1))
    assert c.spread_elevation_deg == pytest.approx(0.1)
    assert c.spread_azimuth_deg == pytest.approx(0.2)
    assert c.shots == 3
    moved = np.array(c.apply([e for e in exits if e[0] is not None]))
    assert np.allclose(moved.mean(axis=0), 0.0)
    assert c.as_dict() == {"elevation": pytest.approx(0.4), "azimuth": pytest.approx(-0.1)}
    assert aim_correction([(None, None)]) is None
    assert math.copysign(1.0, aim_correction([(0.2, 0.0)]).azimuth_deg) == 1.0  # no -0.0


def test_the_check_names_every_requirement_missed():
    r = Requirements(exit_tol_deg=0.05, station_m=0.3, max_tilt_deg=20.0, recovery_tol_deg=0.5)
    ok = judged(r, exit_error_deg=0.04, station_excursion_m=0.29, max_tilt_deg=19.9,
                recovered=True)
    assert ok.meets and ok.misses == ()
    bad = judged(r, exit_error_deg=0.06, station_excursion_m=0.31, max_tilt_deg=20.1,
                 recovered=False, worst_shot=3)
    assert not bad.meets
    assert bad.misses == ("exit error 0.06 deg > 0.05 deg (shot 4)",
                          "station excursion 0.31 m > 0.3 m", "tilt 20.1 deg > 20 deg",
                          "does not settle within 0.5 deg after the last shot")
    assert judged(r, exit_error_deg=None, station_excursion_m=0.0, max_tilt_deg=0.0,
                  recovered=True).misses == ("a shot did not exit (the closed loop diverged)",)


def test_the_check_of_a_trajectory_reads_exits_station_tilt_and_settling():
    """A burst of two shots whose second exit is 0.1 deg off, that tilts 12 deg and settles."""
    theta = np.radians(12.0) * np.exp(-((T - 1.2) / 0.05) ** 2)
    theta += np.radians(0.1) * (np.abs(T - (1.5 + PULSE)) < 0.01)
    traj = trajectory(planar3dof, {"theta": theta, "x": 0.1 * np.sin(T)},
                      shots=((0.5, 0.5), (1.5, 1.5)))
    rows = shot_metrics(traj, trim_u=np.zeros(2), tol_deg=0.5)
    c = check(Requirements(), traj, rows)
    assert c.exit_error_deg == pytest.approx(0.1, rel=1e-6)
    assert c.station_excursion_m == pytest.approx(0.1, rel=1e-6)
    assert c.max_tilt_deg == pytest.approx(12.0, rel=1e-4)
    assert c.recovered
    assert c.misses == ("exit error 0.1 deg > 0.05 deg (shot 2)",)


class Recovering:
    """A design that recovers in ``t_r`` seconds: a burst meets the requirements exactly when
    its shots are at least ``t_r`` apart."""

    def __init__(self, t_r):
        self.t_r, self.flown = t_r, []

    def __call__(self, interval):
        self.flown.append(interval)
        late = interval < self.t_r - 1e-12
        return judged(Requirements(), exit_error_deg=0.2 if late else 0.01,
                      station_excursion_m=0.1, max_tilt_deg=5.0, recovered=True)


@pytest.mark.parametrize("longest_first", [True, False])
@pytest.mark.parametrize("t_r", [0.2371, 0.05, 1.0, 2.9, 2.999])
def test_bisection_finds_the_known_recovery_time_to_its_resolution(t_r, longest_first):
    fly = Recovering(t_r)
    search = FiringSearch(shots=10, shortest_s=0.05, longest_s=3.0, resolution_s=0.01,
                          longest_first=longest_first)
    f = firing_interval(fly, rate_hz=250.0, search=search)
    # Deferred, the longest interval is flown only when no shorter one met.
    assert (3.0 in fly.flown) == (longest_first or f.interval_s == 3.0)
    expected = math.ceil(t_r * 250 - 1e-9) / 250  # the first whole sample at or after t_r
    low, high = f.bracket_s
    assert high == pytest.approx(f.interval_s)
    assert f.interval_s >= expected - 1e-12
    assert f.interval_s - expected <= 0.012 + 1e-12  # three samples
    assert low is None or (low < expected and f.interval_s - low <= 0.012 + 1e-12)
    assert len(f.evaluations) <= 11 and [t for t, _ in f.evaluations] == fly.flown
    assert all(round(t * 250, 9) == round(t * 250) for t in fly.flown)  # whole samples


@pytest.mark.parametrize("longest_first", [True, False])
def test_no_firing_interval_when_even_the_longest_misses(longest_first):
    fly = Recovering(5.0)
    f = firing_interval(fly, rate_hz=250.0,
                        search=FiringSearch(longest_s=3.0, longest_first=longest_first))
    assert f.interval_s is None and f.bracket_s == (3.0, None)
    assert f.misses == ("exit error 0.2 deg > 0.05 deg",)
    assert (len(fly.flown) == 1) == longest_first and fly.flown[-1 if not longest_first
                                                                 else 0] == 3.0
    assert f.as_dict()["rate_hz"] is None
    with pytest.raises(ValueError, match="at least two shots"):
        firing_interval(Recovering(1.0), rate_hz=250.0, search=FiringSearch(shots=1))


def _design(status="ok", *, meets=True, interval=None, exit_error=0.02, station=0.1):
    """A synthetic design result with a burst check and a firing interval."""
    r = Requirements()
    c = judged(r, exit_error_deg=exit_error, station_excursion_m=station if meets else 0.5,
               max_tilt_deg=5.0, recovered=True)
    rows = shot_metrics(trajectory(planar3dof, {}), trim_u=np.zeros(2))
    burst = BurstResult(statistics=None, summary=summary(rows), exits=(), check=c,
                        aim_correction=None)
    fly = Recovering(interval if interval is not None else 99.0)
    firing = firing_interval(fly, rate_hz=250.0, search=FiringSearch(longest_s=3.0))
    return DesignResult(kind="mpc", status=status, burst=burst, firing=firing,
                        error=None if status == "ok" else "boom")


def test_verdict_ranks_by_firing_interval_then_exit_error_among_designs_meeting_all():
    designs = {"slow": _design(interval=1.0, exit_error=0.001),
               "fast": _design(interval=0.4, exit_error=0.04),
               "fast-but-worse": _design(interval=0.4, exit_error=0.045),
               "drifts": _design(meets=False, interval=0.3),
               "broken": _design(status="failed: burst")}
    v = verdict(designs, Requirements())
    assert v.best == "fast"
    assert v.ranking == ("fast", "fast-but-worse", "slow")
    assert v.misses == {"drifts": ("station excursion 0.5 m > 0.3 m",),
                        "broken": ("failed: burst (boom)",)}
    assert f"{designs['fast'].firing.interval_s:.3f} s" in v.text
    assert "drifts: station excursion 0.5 m > 0.3 m" in v.text
    nobody = verdict({"drifts": designs["drifts"]}, Requirements())
    assert nobody.best is None and nobody.ranking == ()
    assert nobody.text.startswith("No design meets the requirements")
    unstable = dataclasses.replace(designs["slow"], status="unstable")
    assert verdict({"u": unstable}, Requirements()).misses == {
        "u": ("the closed loop is unstable",)}
