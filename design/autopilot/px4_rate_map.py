"""PX4's rate loop on one axis as the exact linear map it is at the loop rate: the gyro chain
filtered at the IMU rate with the gyro held over the loop sample, the rate PID with direct
feed-through of the current sample, and the yaw torque's alpha filter.

Written from the sources the reference cites (:mod:`recoilctl.design.autopilot.px4_filters`:
``VehicleAngularVelocity.cpp`` @ 04ac07f07a71, ``LowPassFilter2p.hpp`` @ 911f8528342,
``AlphaFilter.hpp`` @ f66bdc0f22d0; :mod:`recoilctl.design.autopilot.px4_firmware`:
``rate_control.cpp`` @ c9ecd089d262, ``MulticopterRateControl.cpp`` @ 8ab295e86874).

**Gyro chain at the IMU rate** :math:`f_s` (the biquad of ``px4_filters`` Eq. (1) in direct
form II, the alpha filter of Eq. (2) on the backward difference of its output). Its state
:math:`s = (w_1, w_2, \\beta)` is minimal: the previous output :math:`y_{j-1}` and the
acceleration :math:`\\alpha_{j-1}` enter the next sample only as
:math:`\\beta = (1 - a)\\alpha_{j-1} - a f_s y_{j-1}`, so that

.. math::
    w_0 = x - a_1 w_1 - a_2 w_2, \\quad y = b_0 w_0 + b_1 w_1 + b_2 w_2, \\quad
    \\alpha = \\beta + a f_s y, \\quad \\beta^+ = (1 - a)\\beta - a^2 f_s y \\qquad (1)

(:math:`w` left out when ``IMU_GYRO_CUTOFF`` disables the biquad, :math:`y = x`; :math:`\\beta`
left out when D is zero), :math:`s_{j+1} = A s_j + B x_j`, :math:`(y, \\alpha) = C s_j + D x_j`.
The cascade holds :math:`s` in real modal coordinates
(:func:`~recoilctl.design.autopilot.held_map.modal`).

**At the loop rate** :math:`f = f_s / m`, the gyro held at the loop sample's :math:`\\omega_k`
over its :math:`m` IMU samples and the last one published
(:func:`~recoilctl.design.autopilot.held_map.held`, its Eq. (1)), Eq. (2) here.

**Rate PID** (``px4_firmware`` Eqs. (4)-(5)), :math:`\\epsilon_k = r_k - y_k`:

.. math::
    \\tau_k = K P \\epsilon_k + i_k - K D \\alpha_k + F r_k, \\quad
    i_{k+1} = i_k + K I \\epsilon_k / f, \\quad
    \\tau^{yaw}_k = \\tau^{yaw}_{k-1} + a_y (\\tau_k - \\tau^{yaw}_{k-1}) \\qquad (3)

with :math:`a_y = (1/f) / (1/f + 1/(2\\pi f_y))` (``MC_YAW_TQ_CUTOFF`` :math:`f_y`; 1 for 0).
The integrator's factor :math:`1 - (\\epsilon / 400°/s)^2`, its clamp and its freeze are not
linear: :class:`RateMap` gives the row of :math:`\\epsilon_k` for the sampled controller to
apply them (:class:`recoilctl.design.autopilot.cascade.Cascade`).
"""

from __future__ import annotations

import math

import numpy as np

from recoilctl.design.autopilot.cascade_settings import px4_names
from recoilctl.design.autopilot.held_map import RateMap, held, modal, stack
from recoilctl.design.autopilot.px4_filters import alpha_from_cutoff, lowpass2p_coefficients
from recoilctl.design.controller import ControllerError
from recoilctl.ocp.plants.signals import Signal


def gyro_chain(imu_rate_hz: float, gyro_hz: float, dgyro_hz: float, *, derivative: bool
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (1): :math:`(A, B, C, D)` at the IMU rate, :math:`C, D` rows :math:`(y, \\alpha)`,
    states :math:`(w_1, w_2, \\beta)`.

    Raises
    ------
    ControllerError
        For a derivative without its alpha filter (:math:`a = 1`: the backward difference has
        no continuous equivalent).
    """
    b0, b1, b2, a1, a2 = lowpass2p_coefficients(imu_rate_hz, gyro_hz)
    if (b1, b2, a1, a2) == (0.0, 0.0, 0.0, 0.0):
        ab, bb, cb, db = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0
    else:
        ab = np.array([[-a1, -a2], [1.0, 0.0]])
        bb = np.array([[1.0], [0.0]])
        cb = np.array([[b1 - b0 * a1, b2 - b0 * a2]])
        db = b0
    nb = ab.shape[0]
    if not derivative:
        return ab, bb, np.vstack((cb, np.zeros((1, nb)))), np.array([[db], [0.0]])
    a = alpha_from_cutoff(imu_rate_hz, dgyro_hz)
    if a >= 1.0:
        raise ControllerError(f"IMU_DGYRO_CUTOFF {dgyro_hz:g} Hz at the IMU's {imu_rate_hz:g} Hz "
                              "leaves the D term unfiltered: no continuous model here")
    fs = imu_rate_hz
    big_a = np.zeros((nb + 1, nb + 1))
    big_a[:nb, :nb] = ab
    big_a[nb, :nb] = -a * a * fs * cb[0]
    big_a[nb, nb] = 1.0 - a
    big_b = np.vstack((bb, [[-a * a * fs * db]]))
    big_c = np.vstack((np.hstack((cb, [[0.0]])), np.hstack((a * fs * cb, [[1.0]]))))
    big_d = np.array([[db], [a * fs * db]])
    return big_a, big_b, big_c, big_d


def rate_map(axis: str, *, values: dict[str, float], names: dict[str, str],
             imu_rate_hz: float, rate_hz: float, yaw: bool) -> RateMap:
    """PX4's rate loop of ``axis`` at ``rate_hz`` (module docstring).

    Parameters
    ----------
    axis : str
        ``"roll"``, ``"pitch"`` or ``"yaw"``: the states' prefix.
    values : dict
        Every parameter of the cascade, by PX4 name.
    names : dict
        The axis's parameter of each term
        (:func:`recoilctl.design.autopilot.cascade_settings.px4_names`).
    imu_rate_hz, rate_hz : float
        :math:`f_s` and :math:`f` [Hz], :math:`f_s / f` a whole number.
    yaw : bool
        Whether ``MC_YAW_TQ_CUTOFF`` filters the axis's torque.

    Raises
    ------
    ControllerError
        As :func:`gyro_chain`.
    """
    m = int(round(imu_rate_hz / rate_hz))
    k = values[names["k"]]
    p, i, d, ff = (values[names[t]] for t in ("p", "i", "d", "ff"))
    a, b, c, dd = gyro_chain(imu_rate_hz, values["IMU_GYRO_CUTOFF"],
                                    values["IMU_DGYRO_CUTOFF"], derivative=d != 0.0)
    phi_s, gam_s, c_s, d_s = held(a, b, c, dd, m)
    phi_s, gam_s, c_s, chain = modal(phi_s, gam_s, c_s)
    ns = phi_s.shape[0]
    extra = (["integrator"] if i != 0.0 else []) + \
        (["torque_lp"] if yaw and values.get("MC_YAW_TQ_CUTOFF", 0.0) > 0 else [])
    n = ns + len(extra)
    phi, gamma = np.zeros((n, n)), np.zeros((n, 2))
    phi[:ns, :ns], gamma[:ns, 1:] = phi_s, gam_s
    e_z, e_v = np.zeros((1, n)), np.array([[1.0, 0.0]])
    e_z[:, :ns], e_v[:, 1:] = -c_s[:1], -d_s[:1]
    t_z = k * p * e_z
    t_z[:, :ns] -= k * d * c_s[1:]
    t_v = k * p * e_v + np.array([[ff, -k * d * d_s[1, 0]]])
    integrator, ki_dt = None, k * i / rate_hz
    if i != 0.0:
        integrator = ns
        t_z[0, ns] += 1.0
        phi[ns] = ki_dt * e_z[0]
        phi[ns, ns] += 1.0
        gamma[ns] = ki_dt * e_v[0]
    h, j = t_z, t_v
    if "torque_lp" in extra:
        dt = 1.0 / rate_hz
        ay = dt / (dt + 1.0 / (2.0 * math.pi * values["MC_YAW_TQ_CUTOFF"]))
        last = n - 1
        h = ay * t_z
        h[0, last] += 1.0 - ay
        j = ay * t_v
        phi[last], gamma[last] = h[0], j[0]
    signals = tuple(Signal(f"{axis}_{s}", u, f"{axis} {s.replace('_', ' ')}")
                    for s, u in chain + [(e, "1") for e in extra])
    return RateMap(names=signals, Phi=phi, Gamma=gamma, H=h, J=j, E=e_z, Ev=e_v,
                   integrator=integrator, limit=values[names["imax"]], ki_dt=ki_dt)


def px4_rate_loop(values: dict[str, float], axes: tuple[str, ...], imu_rate_hz: float,
                  rate_hz: float) -> tuple[list[RateMap], dict[str, np.ndarray]]:
    """Every axis's :class:`~recoilctl.design.autopilot.held_map.RateMap`, and together
    with their continuous equivalent at the loop rate
    (:func:`~recoilctl.design.autopilot.held_map.stack`).

    Raises
    ------
    ControllerError
        As :func:`gyro_chain`; where the map has no real logarithm (a filter pole that the
        loop rate folds onto the negative real axis), naming the cutoffs.
    """
    maps = [rate_map(a, values=values, names=px4_names(a), imu_rate_hz=imu_rate_hz,
                     rate_hz=rate_hz, yaw=a == "yaw") for a in axes]
    return maps, stack(maps, rate_hz, f"IMU_GYRO_CUTOFF {values['IMU_GYRO_CUTOFF']:g} Hz, "
                       f"IMU_DGYRO_CUTOFF {values['IMU_DGYRO_CUTOFF']:g} Hz")
