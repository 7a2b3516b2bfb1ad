"""ArduPilot's rate loop on one axis as the exact linear map it is at the loop rate: the gyro
through ``INS_GYRO_FILTER`` at the IMU rate with the gyro held over the loop sample, and
``AC_PID`` with its target, error and derivative alpha filters at the loop rate, the rate target
the attitude controller left on the previous tick.

Written from the sources the reference cites (:mod:`recoilctl.design.autopilot.ardupilot_firmware`:
the loop's order, ``AP_InertialSensor_Backend.cpp`` the biquad on every raw sample;
:mod:`recoilctl.design.autopilot.ardupilot_pid`: ``AC_PID::update_all`` as
``AC_AttitudeControl_Multi::rate_controller_run_dt`` @ 0074fbc97028 calls it;
:mod:`recoilctl.design.autopilot.ardupilot_filters`: ``LowPassFilter2p``,
``calc_lowpass_alpha_dt``).

**Order.** Each tick :math:`k` the rate loop runs first, on the rate target
:math:`r_{k-1}` the attitude controller computed on the previous tick, then the attitude
controller computes :math:`r_k` from the attitude of tick :math:`k`. The target filter's state
is kept already advanced, :math:`\\hat T_k = T_{k-1} + \\alpha_T (r_{k-1} - T_{k-1})`, so that
the one-tick delay is the filter's own state and not a pure delay (which has no continuous
model): ``FLTT`` must be non-zero.

**Gyro** (:func:`biquad_chain`, the biquad of ``ardupilot_filters`` in direct form II at the
IMU rate), held over the loop sample, its last output :math:`g_k`
(:func:`~recoilctl.design.autopilot.held_map.held`), in modal coordinates.

**AC_PID** (``ardupilot_pid`` steps 1-4, :math:`\\Delta t = 1/f`, the alphas of ``FLTT``,
``FLTE``, ``FLTD``):

.. math::
    E_k = E_{k-1} + \\alpha_E (\\hat T_k - g_k - E_{k-1}), \\quad
    D_k = \\beta_{k-1} + \\frac{\\alpha_D}{\\Delta t} E_k, \\quad
    I_k = I_{k-1} + K_I E_k \\Delta t, \\\\
    \\tau_k = K_P E_k + K_D D_k + I_k + K_{FF} \\hat T_k, \\qquad
    \\hat T_{k+1} = \\hat T_k + \\alpha_T (r_k - \\hat T_k) \\qquad (1)

with :math:`E_k = \\hat T_k - g_k` (no state) when ``FLTE`` is 0, and the derivative filter's
state minimal: :math:`D_{k-1}` and :math:`E_{k-1}` enter the next sample only as
:math:`\\beta_k = (1 - \\alpha_D) D_k - (\\alpha_D / \\Delta t) E_k` (left out when D is 0).
The integrator's clamp to ``IMAX``, its stop on the mixer's saturation and the ``PDMX`` limit
on :math:`K_P E_k + K_D D_k` are not linear: :class:`~recoilctl.design.autopilot.held_map.
RateMap` gives the rows of :math:`E_k` and of :math:`P + D` for the sampled controller to apply
them (:class:`recoilctl.design.autopilot.cascade.Cascade`).

Refused, each a pure delay with no continuous model: ``FLTT`` = 0 (the target one tick late
unfiltered), D without ``FLTD``, and ``D_FF`` (the target's backward difference reaches the
output one tick after the target it differences).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from recoilctl.design.autopilot.ardupilot_filters import Biquad, lowpass_alpha
from recoilctl.design.autopilot.cascade_settings import ap_names
from recoilctl.design.autopilot.held_map import RateMap, held, modal, stack
from recoilctl.design.controller import ControllerError
from recoilctl.ocp.plants.signals import Signal


def biquad_chain(imu_rate_hz: float, cutoff_hz: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``LowPassFilter2p`` at ``imu_rate_hz`` as :math:`(A, B, C, D)`, states
    :math:`(w_1, w_2)`: :math:`w_0 = x - a_1 w_1 - a_2 w_2`, :math:`y = b_0 w_0 + b_1 w_1 +
    b_2 w_2`; no states for 0 Hz (:math:`y = x`)."""
    if cutoff_hz == 0.0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    biquad = Biquad(imu_rate_hz, cutoff_hz)
    (b0, b1, b2), (_, a1, a2) = biquad.b, biquad.a
    return (np.array([[-a1, -a2], [1.0, 0.0]]), np.array([[1.0], [0.0]]),
            np.array([[b1 - b0 * a1, b2 - b0 * a2]]), np.array([[b0]]))


def rate_map(axis: str, *, values: dict[str, float], imu_rate_hz: float,
             rate_hz: float) -> RateMap:
    """ArduPilot's rate loop of ``axis`` at ``rate_hz`` (module docstring, Eq. (1)).

    Parameters
    ----------
    axis : str
        ``"roll"``, ``"pitch"`` or ``"yaw"``: the states' prefix.
    values : dict
        Every parameter of the cascade, by ArduPilot name.
    imu_rate_hz, rate_hz : float
        The gyro's and the loop's rates [Hz], the first a whole multiple of the second.

    Raises
    ------
    ControllerError
        For ``FLTT`` = 0, D without ``FLTD``, or a non-zero ``D_FF`` (module docstring).
    """
    names = ap_names(axis)
    p, i, d, ff = (values[names[t]] for t in ("p", "i", "d", "ff"))
    fltt, flte, fltd = (values[names[t]] for t in ("fltt", "flte", "fltd"))
    if fltt == 0.0:
        raise ControllerError(f"{names['fltt']} = 0: the rate target the rate loop takes is the "
                              "attitude controller's output of the previous tick, a pure delay "
                              "with no continuous model here")
    if d != 0.0 and fltd == 0.0:
        raise ControllerError(f"{names['d']} > 0 with {names['fltd']} = 0: an unfiltered "
                              "derivative has no continuous model here")
    if values[names["d_ff"]] != 0.0:
        raise ControllerError(f"{names['d_ff']} = {values[names['d_ff']]:g}: the target's "
                              "derivative a tick after the target is a pure delay with no "
                              "continuous model here")
    dt = 1.0 / rate_hz
    a_t, a_e, a_d = (lowpass_alpha(dt, c) for c in (fltt, flte, fltd))
    per_sample = int(round(imu_rate_hz / rate_hz))
    phi_g, gam_g, c_g, d_g = held(*biquad_chain(imu_rate_hz, values["INS_GYRO_FILTER"]),
                                  per_sample)
    phi_g, gam_g, c_g, chain = modal(phi_g, gam_g, c_g)
    ng = phi_g.shape[0]
    s = ca.SX.sym("s", ng)
    target = ca.SX.sym("target")
    r, w = ca.SX.sym("r"), ca.SX.sym("w")
    signals = list(chain) + [("target_lp", "rad/s")]
    states = [s, target]
    g = ca.mtimes(ca.DM(c_g), s) + float(d_g[0, 0]) * w if ng else w
    if flte > 0.0:
        e_prev = ca.SX.sym("error")
        states.append(e_prev)
        signals.append(("error_lp", "rad/s"))
        e = e_prev + a_e * (target - g - e_prev)
    else:
        e = target - g
    pd = p * e
    nxt = [ca.mtimes(ca.DM(phi_g), s) + ca.mtimes(ca.DM(gam_g), w) if ng else s,
           target + a_t * (r - target)] + ([e] if flte > 0.0 else [])
    if d != 0.0:
        beta = ca.SX.sym("beta")
        states.append(beta)
        signals.append(("derivative_lp", "rad/s^2"))
        deriv = beta + a_d / dt * e
        pd = pd + d * deriv
        nxt.append((1.0 - a_d) * deriv - a_d / dt * e)
    out = pd + ff * target
    integrator = None
    if i != 0.0:
        i_prev = ca.SX.sym("integrator")
        integrator = sum(int(v.numel()) for v in states)
        states.append(i_prev)
        signals.append(("integrator", "1"))
        i_next = i_prev + i * dt * e
        out = out + i_next
        nxt.append(i_next)
    z, v = ca.vertcat(*states), ca.vertcat(r, w)
    rows = ca.Function("rows", [z, v], [ca.jacobian(f, x) for f in (ca.vertcat(*nxt), out, e, pd)
                                        for x in (z, v)])
    phi, gamma, h, j, e_z, e_v, pd_z, pd_v = (
        np.asarray(block, float) for block in rows(np.zeros(z.numel()), np.zeros(2)))
    limit = values[names["pdmx"]]
    return RateMap(names=tuple(Signal(f"{axis}_{n}", u, f"{axis} {n.replace('_', ' ')}")
                               for n, u in signals),
                   Phi=phi, Gamma=gamma, H=h, J=j, E=e_z, Ev=e_v, integrator=integrator,
                   limit=values[names["imax"]], ki_dt=i * dt, PD=pd_z, PDv=pd_v,
                   pd_limit=limit if limit > 0.0 else np.inf)


def ardupilot_rate_loop(values: dict[str, float], axes: tuple[str, ...], imu_rate_hz: float,
                        rate_hz: float) -> tuple[list[RateMap], dict[str, np.ndarray]]:
    """Every axis's :class:`~recoilctl.design.autopilot.held_map.RateMap`, and together with
    their continuous equivalent at the loop rate
    (:func:`~recoilctl.design.autopilot.held_map.stack`).

    Raises
    ------
    ControllerError
        As :func:`rate_map`; where the map has no real logarithm, naming the cutoffs.
    """
    maps = [rate_map(a, values=values, imu_rate_hz=imu_rate_hz, rate_hz=rate_hz) for a in axes]
    cutoffs = ", ".join(f"{ap_names(a)[t]} {values[ap_names(a)[t]]:g} Hz" for a in axes
                        for t in ("fltt", "flte", "fltd"))
    return maps, stack(maps, rate_hz, f"INS_GYRO_FILTER {values['INS_GYRO_FILTER']:g} Hz, "
                       + cutoffs)
