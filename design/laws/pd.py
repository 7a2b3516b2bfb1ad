"""The thesis's PD attitude law, Eq. (2.61)-(2.64), for ``quad3d`` in inertia-normalised form.

The thesis reproduces the controller of its reference [5] (Gibiansky 2012). Written, as there,
as commanded body torques and a total thrust that the exact inverse of the rotor mixing
(Eq. (2.28)) turns into squared rotor speeds:

.. math::
    \\tau &= -\\operatorname{diag}(I_{xx}, I_{yy}, I_{zz})
             \\,(k_d\\,\\dot\\eta + k_p\\,(\\eta - \\eta_{ref})),
    \\qquad \\dot\\eta = W^{-1}(\\phi, \\theta)\\,\\omega \\\\
    T &= \\frac{m\\,(g - k_{p,z}\\,(z - z_{ref}) - k_{d,z}\\,\\dot z)}{\\cos\\phi\\cos\\theta}
    \\\\
    \\gamma &= M^{-1} (T, \\tau_x, \\tau_y, \\tau_z),\\quad
    M = \\begin{bmatrix} k & k & k & k \\\\ Lk & 0 & -Lk & 0 \\\\ 0 & -Lk & 0 & Lk \\\\
                         b & -b & b & -b \\end{bmatrix}

with :math:`\\eta = (\\phi, \\theta, \\psi)`. The Euler-angle rates come from the measured body
rates through the exact :math:`W^{-1}` of Eq. (2.11) (corrected, ``ocp/ERRATA.md``), as the
reference differentiates :math:`\\eta`; at level attitude :math:`W^{-1} = I`, so each axis
linearises to :math:`s^2 + k_d s + k_p`. The thrust divides by :math:`\\cos\\phi\\cos\\theta`
(Eq. (2.56)) so that its vertical component is :math:`m g` plus the height loop, whatever the
tilt; the height loop does not cancel the translational drag :math:`c` (``kd`` of the plant),
so the vertical axis linearises to :math:`s^2 + (k_{d,z} + c/m) s + k_{p,z}`. The printed
per-rotor rows (2.61)-(2.64) are this law's mixer with their misprints corrected: roll acts on
:math:`\\phi`, pitch on :math:`\\theta`, and the yaw term alternates in sign over the rotors.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Mapping

import casadi as ca
import numpy as np

from recoilctl.design.controller import Controller, ControllerError, sampled_law
from recoilctl.design.evaluator import Evaluator
from recoilctl.design.gains import Gain, GainTable
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.quad3d import Quad3dParams, euler_rate_matrix
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.plants.trim import OperatingPoint

GAIN_UNITS = {"kp": "1/s^2", "kd": "1/s", "kp_z": "1/s^2", "kd_z": "1/s"}
GAIN_NAMES = tuple(GAIN_UNITS)
_MULTIPLIES = {
    "kp": "error in phi, theta, psi (torque per unit inertia)",
    "kd": "Euler-angle rates phi_dot, theta_dot, psi_dot (torque per unit inertia)",
    "kp_z": "error in z (vertical acceleration)",
    "kd_z": "vertical velocity z_dot (vertical acceleration)",
}
ATTITUDE = ("phi", "theta", "psi")
SETPOINTS = ATTITUDE + ("z",)


class QuadPD(Controller):
    """PD attitude law of thesis Eq. (2.61)-(2.64) (module docstring), sampled at ``rate_hz``.

    The continuous law ``law(x, z) -> (u, z_dot)`` (a CasADi Function, also used by
    :func:`recoilctl.linearize.linearize`) is evaluated at each sample; the law has no
    internal state.
    """

    def __init__(self, *, gains: Mapping[str, float], rate_hz: float, states: tuple[Signal, ...],
                 controls: tuple[Signal, ...], law: ca.Function, setpoint: Mapping[str, float],
                 operating_point: OperatingPoint, u_min: np.ndarray, u_max: np.ndarray,
                 saturate: bool):
        super().__init__(kind="pd", rate_hz=rate_hz, states=states, controls=controls, law=law)
        self.gains = MappingProxyType(dict(gains))
        self.setpoint = MappingProxyType(dict(setpoint))
        self.operating_point = operating_point
        self.saturate = saturate
        x, z = ca.SX.sym("x", law.size1_in(0)), ca.SX.sym("z", 0)
        attitude = ca.Function("quad_pd_attitude", [x, z],
                               [ca.DM([self.setpoint[a] for a in ATTITUDE])])
        self._sampled = sampled_law(law, attitude, rate_hz=rate_hz, u_min=u_min, u_max=u_max,
                                    saturate=saturate)
        self._step = Evaluator(self._sampled)

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Squared rotor speeds [rad^2/s^2] for the sample at ``t`` [s]; ``z`` is empty."""
        return self._step(x, z)[0], z

    def sampled(self) -> ca.Function:
        """One sample: the law, saturation, and the attitude setpoint
        (:func:`~recoilctl.design.controller.sampled_law`)."""
        return self._sampled

    @property
    def attitude_states(self) -> tuple[str, ...]:
        """The law aims ``phi``, ``theta``, ``psi``."""
        return ATTITUDE

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The attitude setpoint ``(phi, theta, psi)`` [rad]: the law has no outer loop."""
        return np.array([self.setpoint[a] for a in ATTITUDE])

    def gain_table(self) -> GainTable:
        """The four gains with their units and what each multiplies."""
        rows = tuple(Gain(name, float(value), GAIN_UNITS[name], _MULTIPLIES[name])
                     for name, value in self.gains.items())
        return GainTable(kind="pd", rate_hz=self.rate_hz, gains=rows,
                         operating_point=self.operating_point.as_dict(),
                         extra={"setpoint": dict(self.setpoint), "saturate": self.saturate,
                                "euler_rates": "exact W^-1(phi, theta) omega"})


def _finite(kind: str, values: Mapping[str, float], allowed: tuple[str, ...]) -> dict[str, float]:
    unknown = set(values) - set(allowed)
    if unknown:
        raise ControllerError(f"unknown PD {kind}(s) {sorted(unknown)}; expected "
                              f"{', '.join(allowed)}")
    out = {}
    for name, value in values.items():
        if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
                or not math.isfinite(value)):
            raise ControllerError(f"PD {kind} {name} must be a finite number (got {value!r})")
        out[name] = float(value)
    return out


def _mixer(params: Quad3dParams) -> np.ndarray:
    """Rotor mixing of Eq. (2.28): ``(T, tau_x, tau_y, tau_z) = M gamma``, as ``quad3d``."""
    k, arm, b = params.k, params.L, params.b
    return np.array([[k, k, k, k],
                     [arm * k, 0.0, -arm * k, 0.0],
                     [0.0, -arm * k, 0.0, arm * k],
                     [b, -b, b, -b]])


def quad_pd(model: PlantModel, op: OperatingPoint, *, gains: Mapping[str, float],
            rate_hz: float, setpoint: Mapping[str, float] | None = None,
            saturate: bool = False) -> QuadPD:
    """Build the PD attitude law (with optional height PD) for ``quad3d`` around ``op``.

    Parameters
    ----------
    model : PlantModel
        A ``quad3d`` plant (with or without motor lag; the law reads only the rigid-body
        states).
    op : OperatingPoint
        Trim point of ``model``; recorded in the gain table, and its attitude and height are
        the default setpoint.
    gains : Mapping[str, float]
        ``kp`` [1/s^2] and ``kd`` [1/s], shared by the three attitude axes, and ``kp_z``
        [1/s^2], ``kd_z`` [1/s] for height; missing gains are 0, unknown names rejected.
    rate_hz : float
        Controller sample rate [Hz], > 0.
    setpoint : Mapping[str, float], optional
        ``phi``, ``theta``, ``psi`` [rad] and ``z`` [m]; those not given are ``op``'s.
    saturate : bool
        Clip the commands to ``[0, gamma_max]``.

    Raises
    ------
    ControllerError
        For a plant other than ``quad3d``, an operating point of another plant, unknown or
        non-finite gains or setpoints, or a non-positive rate.
    """
    if model.name != "quad3d":
        raise ControllerError(f"the quadcopter PD needs the quad3d model, not {model.name}")
    if op.model != model.name:
        raise ControllerError(f"operating point is for {op.model}, not {model.name}")
    full = {name: 0.0 for name in GAIN_NAMES} | _finite("gain", gains, GAIN_NAMES)
    index = model.state_index
    ref = {name: float(op.x[index(name)]) for name in SETPOINTS}
    ref.update(_finite("setpoint", setpoint or {}, SETPOINTS))

    prm = model.params
    x = ca.SX.sym("x", model.nx)
    z = ca.SX.sym("z", 0)
    phi, theta, height, climb = (x[index(n)] for n in ("phi", "theta", "z", "z_dot"))
    eta = ca.vertcat(*(x[index(a)] - ref[a] for a in ATTITUDE))
    eta_dot = euler_rate_matrix(phi, theta) @ ca.vertcat(*(x[index(w)] for w in "pqr"))
    inertia = ca.DM([prm.Ixx, prm.Iyy, prm.Izz])
    torque = -inertia * (full["kd"] * eta_dot + full["kp"] * eta)
    thrust = prm.m * (prm.g - full["kp_z"] * (height - ref["z"]) - full["kd_z"] * climb) / (
        ca.cos(phi) * ca.cos(theta))
    u = ca.DM(np.linalg.inv(_mixer(prm))) @ ca.vertcat(thrust, torque)
    law = ca.Function("quad_pd", [x, z], [u, ca.SX(0, 1)], ["x", "z"], ["u", "z_dot"])
    return QuadPD(gains=full, rate_hz=rate_hz, states=model.states, controls=model.controls,
                  law=law, setpoint=ref, operating_point=op, u_min=model.u_min,
                  u_max=model.u_max, saturate=saturate)
