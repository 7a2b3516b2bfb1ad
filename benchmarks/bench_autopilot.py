"""Benchmark of the ``cascade`` design against each autopilot's loops as its firmware runs them
(issue 25): the same state sequence and the same parameters through both, and the normalised
torque they command compared sample by sample.

**Vehicle and sequences.** A quad-x ``multirotor`` (:data:`VEHICLE`: its default parameters,
motor lag, the launcher off every axis so that a kick turns all three) at hover,
its state at every rate-loop sample :math:`t_k = k / f` and its raw body rate at every IMU
sample (:data:`IMU_RATE_HZ`), from one of four flights (:data:`CASES`):

* ``closed``: the cascade flies the nonlinear plant (fourth-order Runge-Kutta at the IMU rate,
  the plant's inputs held over each loop sample) through an attitude set-point step at
  :data:`STEP_AT_S`;
* ``kick``: the same at a level set-point, kicked by a recoil impulse between two IMU samples
  (:data:`KICK_AT_S`, :func:`kick_jump`): the firmware filters the jump from the next IMU
  sample on, the cascade sees it at its next loop sample as if it had come a loop period
  earlier;
* ``held``: the vehicle held level and at rest while the set-point steps to an attitude, so
  that an attitude loop reduced to its P gain hands the rate loop a rate set-point step;
* ``random``: Z-Y-X Euler angles that are sums of sines, seeded, body rates their exact
  kinematics (:func:`~recoilctl.benchmarks.autopilot_states.random_attitude`), the set-point
  level: the integrators saturate.

PX4's releases differ only where the set-point moves (v1.18's reference model), ArduPilot's
only in the attitude controller's shaping, which its P-only cases leave out.

Before :math:`t = 0` the vehicle is at rest at hover. The gyro samples of loop sample
:math:`k` are those at :math:`t_k - (m - 1 - j)/f_{IMU}`, :math:`j = 0 \\ldots m - 1`,
:math:`m = f_{IMU} / f`: the last is at :math:`t_k`, the instant the cascade reads the state.

**Frames.** The plant's body axes are FLU, its world axes x, y horizontal and z up, its attitude
the Z-Y-X angles :math:`(\\phi, \\theta, \\psi)`, :math:`R = R_z(\\psi) R_y(\\theta) R_x(\\phi)`.
PX4 takes the Hamilton quaternion :math:`(w, x, y, z)` from the FRD body frame to the NED earth
frame (``msg/VehicleAttitude.msg`` @ 36af1d6b2af4) and FRD body rates
(``msg/VehicleAngularVelocity.msg`` @ 25b242bd1de5); ArduPilot the 3-2-1 Euler angles of the
same rotation and FRD rates (:mod:`~recoilctl.design.autopilot.ardupilot_rotations`). Both are
the plant's frames turned half a turn about x, :math:`T = \\mathrm{diag}(1, -1, -1)`:

.. math::
    T R T = R_z(-\\psi) R_y(-\\theta) R_x(\\phi), \\quad
    q_{FRD} = (q_w, q_x, -q_y, -q_z), \\quad \\omega_{FRD} = T \\omega, \\quad
    \\tau_{FRD} = T \\tau \\qquad (1)

with :math:`q` the plant's quaternion of :math:`R` and :math:`\\tau` the cascade's normalised
torque in the plant's sign convention (``Airframe.signs``).

**Firmware.** :class:`~recoilctl.design.autopilot.px4_firmware.Px4Loops` (releases v1.17 and
v1.18) and :class:`~recoilctl.design.autopilot.ardupilot_firmware.ArduPilotLoops` (4.7 and 4.6)
with the cascade's parameters (:data:`PX4_VALUES`, :data:`ARDUPILOT_VALUES`, every rate-loop
term non-zero) and the firmware's defaults for every parameter the cascade does not set
(``MC_YAW_WEIGHT`` 0.4, the rate limits; ArduPilot's input shaping), except where a case
names its own (:data:`ARDUPILOT_LINEAR` for both, :data:`ARDUPILOT_P_ONLY` for the
firmware). Each firmware is fed the torque the cascade's allocation left unallocated at each
sample: PX4 as its allocator status, ArduPilot as its mixer's limit flags (an axis with any
left), which their integrators stop on.

**Agreement** per axis :math:`i` over the :math:`N` samples of a case:

.. math::
    a_i = \\frac{\\max_k |\\tau_{FRD,i}(t_k) - \\tau^{fw}_i(t_k)|}{\\max_k |\\tau^{fw}_i(t_k)|}
    \\qquad (2)

beside the share of samples at which the firmware's integrator is at its limit.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import casadi as ca
import numpy as np

from recoilctl.benchmarks.autopilot_states import frd, frd_quaternion, ned_euler, random_attitude
from recoilctl.design.autopilot.ardupilot_attitude import RELEASES as ARDUPILOT_RELEASES
from recoilctl.design.autopilot.ardupilot_filters import FLT_EPSILON
from recoilctl.design.autopilot.ardupilot_firmware import ArduPilotLoops
from recoilctl.design.autopilot.cascade import Cascade, cascade
from recoilctl.design.autopilot.cascade_settings import CascadeSettings
from recoilctl.design.autopilot.px4_firmware import RELEASES as PX4_RELEASES, Px4Loops
from recoilctl.design.evaluator import Evaluator
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.multirotor import MultirotorParams, build
from recoilctl.ocp.plants.trim import OperatingPoint, operating_point
from recoilctl.study import load_study

AXES = ("roll", "pitch", "yaw")
IMU_RATE_HZ = 2000.0
"""The raw gyro's rate [Hz]: a whole multiple of both loop rates."""
RATES_HZ = (250.0, 400.0)
"""The rate-loop rates benchmarked [Hz]: the study's and ArduPilot's own."""
RELEASES = {"px4": tuple(PX4_RELEASES), "ardupilot": tuple(ARDUPILOT_RELEASES)}
STEP_AT_S = 0.02
"""When the set-point steps [s]; level before (so that v1.18's reference model starts at rest
at hover rather than snapping onto the step)."""
VEHICLE = MultirotorParams(frame="quad-x", launcher_position=(0.06, 0.04, -0.05),
                           launcher_direction=(1.0, 0.3, 0.2))
"""The benchmark's vehicle: the default quad-x, its launcher moved off the centre of mass and
turned so that the recoil turns it about every axis [m], [1]."""
KICK_AT_S = 0.05125
"""When the ``kick`` flight's recoil comes [s]: after IMU sample 102 and before 103, off
both loop rates' grids (12.8 and 20.5 samples)."""
AT_LIMIT_TOL = 1e-9
"""An integrator within this fraction of its limit is at it [1]."""

PX4_VALUES: Mapping[str, float] = MappingProxyType({
    "MC_ROLL_P": 6.5, "MC_PITCH_P": 6.0, "MC_YAW_P": 2.8,
    "MC_ROLLRATE_P": 0.15, "MC_ROLLRATE_I": 0.5, "MC_ROLLRATE_D": 0.004,
    "MC_ROLLRATE_FF": 0.02, "MC_ROLLRATE_K": 1.1, "MC_RR_INT_LIM": 0.10,
    "MC_PITCHRATE_P": 0.16, "MC_PITCHRATE_I": 0.55, "MC_PITCHRATE_D": 0.0045,
    "MC_PITCHRATE_FF": 0.03, "MC_PITCHRATE_K": 0.95, "MC_PR_INT_LIM": 0.08,
    "MC_YAWRATE_P": 0.25, "MC_YAWRATE_I": 0.3, "MC_YAWRATE_D": 0.002,
    "MC_YAWRATE_FF": 0.05, "MC_YAWRATE_K": 1.2, "MC_YR_INT_LIM": 0.05,
    "IMU_GYRO_CUTOFF": 60.0, "IMU_DGYRO_CUTOFF": 25.0, "MC_YAW_TQ_CUTOFF": 3.0})
"""The PX4 cascade's parameters: every rate-loop term of every axis non-zero, the integrator
limits low enough that the random trajectory holds them at the limit on a third of the
samples or more."""
ARDUPILOT_VALUES: Mapping[str, float] = MappingProxyType({
    "ATC_ANG_RLL_P": 5.0, "ATC_ANG_PIT_P": 5.5, "ATC_ANG_YAW_P": 4.0,
    "ATC_RAT_RLL_P": 0.12, "ATC_RAT_RLL_I": 0.25, "ATC_RAT_RLL_D": 0.0035,
    "ATC_RAT_RLL_FF": 0.02, "ATC_RAT_RLL_IMAX": 0.07, "ATC_RAT_RLL_FLTT": 25.0,
    "ATC_RAT_RLL_FLTE": 15.0, "ATC_RAT_RLL_FLTD": 30.0,
    "ATC_RAT_PIT_P": 0.13, "ATC_RAT_PIT_I": 0.3, "ATC_RAT_PIT_D": 0.004,
    "ATC_RAT_PIT_FF": 0.025, "ATC_RAT_PIT_IMAX": 0.05, "ATC_RAT_PIT_FLTT": 22.0,
    "ATC_RAT_PIT_FLTE": 12.0, "ATC_RAT_PIT_FLTD": 28.0,
    "ATC_RAT_YAW_P": 0.2, "ATC_RAT_YAW_I": 0.12, "ATC_RAT_YAW_D": 0.001,
    "ATC_RAT_YAW_FF": 0.04, "ATC_RAT_YAW_IMAX": 0.008, "ATC_RAT_YAW_FLTT": 15.0,
    "ATC_RAT_YAW_FLTE": 3.0, "ATC_RAT_YAW_FLTD": 10.0, "INS_GYRO_FILTER": 40.0})
"""The ArduPilot cascade's parameters: every rate-loop term of every axis non-zero and off its
default, IMAX low enough that the random trajectory holds it on a third of the samples or
more."""
ARDUPILOT_LINEAR: Mapping[str, float] = MappingProxyType({
    **ARDUPILOT_VALUES, **{f"ATC_ACC_{a}_MAX": 0.0 for a in "RPY"}})
"""The ArduPilot cascade's parameters with its attitude loop linear (no square-root
controller: ``ATC_ACC_*_MAX`` 0, Copter 4.7's names)."""
ARDUPILOT_P_ONLY: Mapping[str, float] = MappingProxyType({
    "ATC_RATE_FF_ENAB": 0.0, **{f"ATC_ACCEL_{a}_MAX": 0.0 for a in "RPY"}})
"""Firmware parameters that, with :data:`ARDUPILOT_LINEAR`, reduce ArduPilot's attitude loop to
its P gain: no input shaping or rate feed-forward, and 4.6's names of the acceleration
limits."""
STEP = (math.radians(10.0), math.radians(-15.0), math.radians(20.0))
"""The closed-loop attitude set-point step, plant roll, pitch, yaw [rad]."""
HELD = (math.radians(5.0), math.radians(-4.0), math.radians(6.0))
"""The set-point against the held vehicle [rad]: rate set-points of about 0.4 rad/s."""


@dataclass(frozen=True)
class Case:
    """One benchmarked flight of one autopilot (module docstring).

    Parameters
    ----------
    name : str
        What the table calls it.
    autopilot : str
        ``"px4"`` or ``"ardupilot"``.
    flight : str
        ``"closed"``, ``"kick"``, ``"held"`` or ``"random"``.
    seconds, quick_seconds : float
        Its length in the full and the quick run [s].
    setpoint : tuple of float
        Plant roll, pitch, yaw the set-point steps to at :data:`STEP_AT_S` [rad]; level
        throughout where ``None``.
    attitude_rate_hz : float, optional
        The attitude loop's rate [Hz]; the rate loop's by default.
    values : Mapping[str, float]
        The cascade's parameters, which the firmware gets too.
    firmware : Mapping[str, float]
        Parameters the firmware alone gets.
    """

    name: str
    autopilot: str
    flight: str
    seconds: float
    quick_seconds: float
    setpoint: tuple[float, float, float] | None = None
    attitude_rate_hz: float | None = None
    values: Mapping[str, float] = field(default_factory=dict)
    firmware: Mapping[str, float] = field(default_factory=dict)


CASES = (
    Case("attitude set-point step", "px4", "closed", 0.5, 0.25, STEP, values=PX4_VALUES),
    Case("recoil kick between IMU samples", "px4", "kick", 0.3, 0.15, values=PX4_VALUES),
    Case("random, integrators saturating", "px4", "random", 4.0, 1.5, values=PX4_VALUES),
    Case("random, attitude loop at 50 Hz", "px4", "random", 4.0, 1.5, attitude_rate_hz=50.0,
         values=PX4_VALUES),
    Case("rate set-point step (attitude P only)", "ardupilot", "held", 0.3, 0.15, HELD,
         values=ARDUPILOT_LINEAR, firmware=ARDUPILOT_P_ONLY),
    Case("random, integrator at IMAX (attitude P only)", "ardupilot", "random", 4.0, 1.5,
         values=ARDUPILOT_LINEAR, firmware=ARDUPILOT_P_ONLY),
    Case("recoil kick between IMU samples", "ardupilot", "kick", 0.3, 0.15,
         values=ARDUPILOT_VALUES),
    Case("attitude set-point step (firmware's attitude loop)", "ardupilot", "closed", 0.5,
         0.25, STEP, values=ARDUPILOT_VALUES),
)
"""The benchmark's cases, each run at every rate of :data:`RATES_HZ`."""


@dataclass(frozen=True)
class Flight:
    """A state sequence and what the cascade commanded along it.

    Attributes
    ----------
    attitude : numpy.ndarray
        ``(N, 3)`` plant roll, pitch, yaw at each loop sample [rad].
    gyro : numpy.ndarray
        ``(N, m, 3)`` the raw FLU body rates of each loop sample's IMU samples [rad/s].
    setpoint : numpy.ndarray
        ``(N, 3)`` the attitude set-point [rad].
    torque : numpy.ndarray
        ``(N, 3)`` the cascade's normalised torque, FRD [1].
    unallocated : numpy.ndarray
        ``(N, 3)`` the torque the cascade's allocation left unallocated, FRD [1] (PX4's
        allocator status and ArduPilot's mixer limit flags, which the firmware's integrators
        stop on).
    """

    attitude: np.ndarray
    gyro: np.ndarray
    setpoint: np.ndarray
    torque: np.ndarray
    unallocated: np.ndarray


def _rk4(model: PlantModel, h: float) -> Evaluator:
    """One fourth-order Runge-Kutta step of ``h`` [s] of the plant, inputs held, no recoil."""
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    d = ca.DM.zeros(model.nd)

    def f(v):
        return model.f(v, u, d, model.p)
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return Evaluator(ca.Function("rk4", [x, u], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)]))


def kick_jump(model: PlantModel, op: OperatingPoint) -> np.ndarray:
    """The state's jump [state units] under the default study's recoil (the thesis's pistol,
    1.32 N s over 0.59 ms, about one IMU sample) taken as an instantaneous impulse :math:`J`
    through the plant's disturbance input along the launcher's line,
    :math:`\\Delta x = (\\partial f / \\partial d)\\, J` at hover."""
    x, u, d = (ca.SX.sym(n, k) for n, k in (("x", model.nx), ("u", model.nu),
                                            ("d", model.nd)))
    jac = ca.Function("recoil_input", [x, u, d], [ca.jacobian(model.f(x, u, d, model.p), d)])
    impulse = load_study(None, ()).launcher.pulse.impulse
    return np.asarray(jac(op.x, op.u, np.zeros(model.nd)), float)[:, 0] * impulse


def _setpoints(case: Case, n: int, rate_hz: float) -> np.ndarray:
    out = np.zeros((n, 3))
    if case.setpoint is not None:
        out[np.arange(n) / rate_hz >= STEP_AT_S - 1e-12] = case.setpoint
    return out


def fly(case: Case, rate_hz: float, *, model: PlantModel, op: OperatingPoint,
        quick: bool = False) -> Flight:
    """The state sequence of ``case`` at the loop rate ``rate_hz`` [Hz] and the cascade's
    torque along it (module docstring); a cascade per set-point, one internal state."""
    m = round(IMU_RATE_HZ / rate_hz)
    n = round((case.quick_seconds if quick else case.seconds) * rate_hz)
    setpoint = _setpoints(case, n, rate_hz)
    settings = CascadeSettings(autopilot=case.autopilot, values=dict(case.values),
                               attitude_rate_hz=case.attitude_rate_hz)
    ctrls: dict[tuple[float, ...], Cascade] = {}
    for row in map(tuple, setpoint):
        if row not in ctrls:
            ctrls[row] = cascade(model, op, settings=settings, rate_hz=rate_hz,
                                 setpoint=dict(zip(("phi", "theta", "psi"), row)))
    ctrl = next(iter(ctrls.values()))
    attitude_ix = [model.state_index(s) for s in ("phi", "theta", "psi")]
    rate_ix = [model.state_index(s) for s in "pqr"]
    signs = np.asarray(ctrl.frame.signs, float)
    z = ctrl.initial_internal()
    torque, attitude, gyro = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, m, 3))
    unallocated = np.zeros((n, 3))
    x = np.asarray(op.x, float).copy()
    if case.flight == "random":
        t_imu = (np.arange(n * m) - (m - 1)) / IMU_RATE_HZ
        angles, rates = random_attitude(t_imu)
        attitude, gyro = angles[m - 1::m], rates.reshape(n, m, 3)
    elif case.flight == "held":
        attitude, gyro = np.tile(x[attitude_ix], (n, 1)), np.tile(x[rate_ix], (n, m, 1))
    step = _rk4(model, 1.0 / IMU_RATE_HZ) if case.flight in ("closed", "kick") else None
    kick = round(KICK_AT_S * IMU_RATE_HZ) if case.flight == "kick" else -1
    jump = kick_jump(model, op) if case.flight == "kick" else None
    imu = 0
    samples = [x[rate_ix]] * m
    for k in range(n):
        if step is None:
            x[attitude_ix], x[rate_ix] = attitude[k], gyro[k, -1]
        else:
            attitude[k], gyro[k] = x[attitude_ix], samples
        ctrl = ctrls[tuple(setpoint[k])]
        normalised, z = ctrl.normalised(k / rate_hz, x, z)
        u = ctrl.command(normalised)  # the cascade's step (it does not clip: saturate off)
        torque[k] = signs * normalised[1:]
        unallocated[k] = signs * ctrl.unallocated(normalised)
        if step is not None:
            samples = []
            for _ in range(m):
                x = np.asarray(step(x, u)[0], float).ravel()
                imu += 1
                if imu == kick:
                    x = x + jump
                samples.append(x[rate_ix])
    return Flight(attitude, gyro, setpoint, torque, unallocated)


def px4_torque(flight: Flight, params: Mapping[str, float], *, rate_hz: float,
               attitude_rate_hz: float | None, release: str
               ) -> tuple[np.ndarray, np.ndarray]:
    """PX4's normalised torque (FRD) along ``flight`` and whether each axis's integrator is at
    its limit after each sample, both ``(N, 3)``."""
    loops = Px4Loops(params, imu_rate_hz=IMU_RATE_HZ, rate_hz=rate_hz,
                     attitude_rate_hz=attitude_rate_hz or rate_hz, release=release,
                     rate=frd(flight.gyro[0, 0]))
    n = len(flight.attitude)
    torque, at_limit = np.zeros((n, 3)), np.zeros((n, 3), bool)
    for k in range(n):
        torque[k] = loops.step(frd_quaternion(flight.attitude[k]), frd(flight.gyro[k]),
                               frd_quaternion(flight.setpoint[k]),
                               unallocated=flight.unallocated[k])
        rc = loops.rate_control
        at_limit[k] = np.abs(rc.integral) >= rc.limit * (1.0 - AT_LIMIT_TOL)
    return torque, at_limit


def ardupilot_torque(flight: Flight, params: Mapping[str, float], *, rate_hz: float,
                     release: str) -> tuple[np.ndarray, np.ndarray]:
    """ArduPilot's normalised roll, pitch, yaw (FRD) along ``flight`` and whether each axis's
    integrator is at IMAX after each sample, both ``(N, 3)``."""
    loops = ArduPilotLoops(params, IMU_RATE_HZ, rate_hz, release=release)
    n = len(flight.attitude)
    torque, at_limit = np.zeros((n, 3)), np.zeros((n, 3), bool)
    for k in range(n):
        torque[k] = loops.step(ned_euler(flight.attitude[k]), frd(flight.gyro[k]),
                               ned_euler(flight.setpoint[k]),
                               limits=tuple(np.abs(flight.unallocated[k]) > FLT_EPSILON))
        at_limit[k] = [abs(loops.pids[a].integrator) >= loops.pids[a].gains.imax
                       * (1.0 - AT_LIMIT_TOL) for a in AXES]
    return torque, at_limit


def agreement(torque: np.ndarray, firmware: np.ndarray) -> np.ndarray:
    """Eq. (2) per axis: the largest difference over the firmware's largest magnitude [1]."""
    return np.max(np.abs(torque - firmware), axis=0) / np.max(np.abs(firmware), axis=0)


def compare(case: Case, rate_hz: float, *, model: PlantModel, op: OperatingPoint,
            quick: bool = False) -> list[dict[str, Any]]:
    """``case`` at ``rate_hz`` [Hz]: one row per release of its autopilot (as :func:`run`)."""
    flight = fly(case, rate_hz, model=model, op=op, quick=quick)
    params = {**case.values, **case.firmware}
    rows = []
    for release in RELEASES[case.autopilot]:
        held = dataclasses.replace(flight, gyro=np.repeat(flight.gyro[:, -1:],
                                                          flight.gyro.shape[1], axis=1))
        (firmware, at_limit), (firmware_held, _) = (
            px4_torque(f, params, rate_hz=rate_hz, attitude_rate_hz=case.attitude_rate_hz,
                       release=release) if case.autopilot == "px4" else
            ardupilot_torque(f, params, rate_hz=rate_hz, release=release)
            for f in (flight, held))
        rows.append({"autopilot": case.autopilot, "release": release, "case": case.name,
                     "rate_hz": rate_hz, "attitude_rate_hz": case.attitude_rate_hz or rate_hz,
                     "samples": len(firmware),
                     "agreement": dict(zip(AXES, agreement(flight.torque, firmware).tolist())),
                     "agreement_gyro_held": dict(zip(AXES, agreement(
                         flight.torque, firmware_held).tolist())),
                     "integrator_at_limit": dict(zip(AXES, at_limit.mean(axis=0).tolist()))})
    return rows


def run(quick: bool = False) -> dict[str, Any]:
    """Every case of :data:`CASES` at every rate of :data:`RATES_HZ` against every release.

    Returns
    -------
    dict
        ``vehicle``, ``imu_rate_hz``, ``quick``, ``parameters`` (per autopilot),
        ``seconds`` (wall time [s]) and ``cases``: per autopilot, release, case and rate
        (``rate_hz``, ``attitude_rate_hz`` [Hz]) the ``samples``, the ``agreement`` per axis
        (Eq. (2) [1]), the same with the firmware fed each loop sample's gyro held over its
        IMU samples as the cascade assumes (``agreement_gyro_held`` [1]: what is left when the
        gyro's variation between loop samples is taken out) and the share of samples with the
        firmware's integrator at its limit per axis (``integrator_at_limit`` [1]).
    """
    start = time.perf_counter()
    model = build(VEHICLE)
    op = operating_point(model)
    rows = [row for case in CASES for rate in RATES_HZ
            for row in compare(case, rate, model=model, op=op, quick=quick)]
    return {"vehicle": "multirotor quad-x (default parameters, motor lag, launcher off-axis), "
                       "hover",
            "imu_rate_hz": IMU_RATE_HZ, "quick": quick,
            "parameters": {"px4": dict(PX4_VALUES), "ardupilot": dict(ARDUPILOT_VALUES)},
            "seconds": time.perf_counter() - start, "cases": rows}


def format_table(result: dict[str, Any]) -> str:
    """The cases of :func:`run` as a plain-text table: the agreement per axis [%], its largest
    axis with the firmware fed the held gyro [%] and the share of samples with the firmware's
    integrator at its limit, roll / pitch / yaw [%]."""
    head = (f"{'autopilot':<11}{'release':<9}{'case':<52}{'rate':>8}{'att':>8}{'samples':>9}"
            f"{'roll':>9}{'pitch':>9}{'yaw':>9}{'held gyro':>11}   I at limit r/p/y")
    lines = [f"cascade against the firmware's loops on the same states ({result['vehicle']}; "
             f"IMU {result['imu_rate_hz']:g} Hz): max |torque difference| per axis, % of the "
             "firmware's peak", head, "-" * len(head)]
    for c in result["cases"]:
        a, sat = c["agreement"], c["integrator_at_limit"]
        lines.append(f"{c['autopilot']:<11}{c['release']:<9}{c['case']:<52}"
                     f"{c['rate_hz']:>5.0f} Hz{c['attitude_rate_hz']:>5.0f} Hz{c['samples']:>9}"
                     + "".join(f"{100 * a[x]:>8.1f}%" for x in AXES)
                     + f"{100 * max(c['agreement_gyro_held'].values()):>10.1g}%   "
                     + "/".join(f"{100 * sat[x]:.0f}" for x in AXES) + " %")
    lines += ["", "held gyro: the largest axis with the firmware fed each loop sample's gyro "
              "held over its IMU samples, as the cascade reads it",
              "target (issue 25): within 1 % on every axis; "
              f"{result['seconds']:.1f} s"]
    return "\n".join(lines)
