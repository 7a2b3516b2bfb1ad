"""The thesis's planar PID law (Table 5.6) for ``planar3dof``, ``planar6dof`` and ``rig2d``.

Errors are measured minus reference, ``e = q - q_ref``; derivatives act on the measured rates
(the reference is constant), so there is no derivative kick and no filter to tune.

.. math::
    F_1 + F_2 &= T^* - (k_{p,y} e_y + k_{i,y} \\textstyle\\int e_y + k_{d,y} \\dot e_y) \\\\
    F_2 L_2 - F_1 L_1 &= -(k_{p,\\theta} e_\\theta + k_{i,\\theta} \\textstyle\\int e_\\theta
        + k_{d,\\theta} \\dot e_\\theta) + (k_{p,x} e_x + k_{i,x} \\textstyle\\int e_x
        + k_{d,x} \\dot e_x)

where :math:`T^*` is the trim thrust (``m g`` at hover). Positive x-gains are restoring with the
sign convention of Eq. (3.7): a positive torque raises ``theta``, which tilts the thrust to -x.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import casadi as ca
import numpy as np

from recoilctl.design.controller import Controller, ControllerError, sampled_law
from recoilctl.design.evaluator import Evaluator
from recoilctl.design.gains import Gain, GainTable
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.plants.trim import OperatingPoint

AXES = ("theta", "x", "y")
GAIN_UNITS = {
    "kp_theta": "N*m/rad", "ki_theta": "N*m/(rad*s)", "kd_theta": "N*m*s/rad",
    "kp_x": "N*m/m", "ki_x": "N*m/(m*s)", "kd_x": "N*m*s/m",
    "kp_y": "N/m", "ki_y": "N/(m*s)", "kd_y": "N*s/m",
}
GAIN_NAMES = tuple(GAIN_UNITS)
_RATES = {"theta": "theta_dot", "x": "x_dot", "y": "y_dot"}


@dataclass(frozen=True)
class PIDSettings:
    """Implementation options of the sampled PID.

    Parameters
    ----------
    saturate : bool
        Clip commands to the plant's actuator bounds.
    anti_windup : bool
        Conditional integration: hold the integrators while a command is clipped.
    """

    saturate: bool = False
    anti_windup: bool = False


class PlanarPID(Controller):
    """PID law of thesis Table 5.6 around an operating point, sampled at ``rate_hz``.

    The continuous law ``law(x, z) -> (u, z_dot)`` (a CasADi Function, also used by
    :func:`recoilctl.linearize.linearize`) is evaluated at each sample; the integrators
    accumulate :math:`z_{k+1} = z_k + e_k / f_s`.

    Internal states are ``int_<axis>``, one per axis with a non-zero integral gain.
    """

    def __init__(self, *, gains: Mapping[str, float], rate_hz: float, states: tuple[Signal, ...],
                 controls: tuple[Signal, ...], internal_states: tuple[Signal, ...],
                 law: ca.Function, setpoint: Mapping[str, float], operating_point: OperatingPoint,
                 u_min: np.ndarray, u_max: np.ndarray, settings: PIDSettings,
                 attitude: ca.Function):
        super().__init__(kind="pid", rate_hz=rate_hz, states=states, controls=controls,
                         internal_states=internal_states, law=law)
        self.gains = MappingProxyType(dict(gains))
        self.setpoint = MappingProxyType(dict(setpoint))
        self.operating_point = operating_point
        self.settings = settings
        self._attitude = Evaluator(attitude)
        self._sampled = sampled_law(law, attitude, rate_hz=rate_hz, u_min=u_min, u_max=u_max,
                                    saturate=settings.saturate,
                                    anti_windup=settings.anti_windup)
        self._step = Evaluator(self._sampled)

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Command and next integrator state for the sample at ``t`` [s] (:meth:`sampled`)."""
        u, z_next, _ = self._step(x, z)
        return u, z_next

    def sampled(self) -> ca.Function:
        """One sample: the law, saturation, anti-windup and the pitch command
        (:func:`~recoilctl.design.controller.sampled_law`)."""
        return self._sampled

    @property
    def attitude_states(self) -> tuple[str, ...]:
        """The planar law aims ``theta``."""
        return ("theta",)

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        r"""Pitch the inner loop is asked for [rad]: the x terms folded into the theta error.

        .. math:: \theta_{cmd} = \theta_{ref} + (k_{p,x} e_x + k_{i,x} \textstyle\int e_x
                  + k_{d,x} \dot e_x) / k_{p,\theta}

        (the aim ``theta_ref`` when there is no x loop or no proportional theta gain).
        """
        return self._attitude(x, z)[0]

    def gain_table(self) -> GainTable:
        """The nine gains with their units and what each multiplies."""
        rows = []
        for name, value in self.gains.items():
            term, axis = name.split("_", 1)
            what = {"kp": "error in", "ki": "integral of the error in",
                    "kd": "rate of the error in"}[term]
            rows.append(Gain(name, float(value), GAIN_UNITS[name], f"{what} {axis}"))
        return GainTable(kind="pid", rate_hz=self.rate_hz, gains=tuple(rows),
                         operating_point=self.operating_point.as_dict(),
                         extra={"setpoint": dict(self.setpoint),
                                "saturate": self.settings.saturate,
                                "anti_windup": self.settings.anti_windup})


def _levers(model: PlantModel) -> tuple[float, float]:
    params = model.params
    if hasattr(params, "L1") and hasattr(params, "L2"):
        return float(params.L1), float(params.L2)
    if hasattr(params, "L"):
        return float(params.L), float(params.L)
    raise ControllerError(f"the planar PID needs a two-rotor planar model, not {model.name}")


def planar_pid(model: PlantModel, op: OperatingPoint, *, gains: Mapping[str, float],
               rate_hz: float, setpoint: Mapping[str, float] | None = None,
               settings: PIDSettings = PIDSettings()) -> PlanarPID:
    """Build the planar PID law for ``model`` around ``op``.

    Parameters
    ----------
    model : PlantModel
        A two-rotor planar plant (controls ``F1``, ``F2``).
    op : OperatingPoint
        Trim point; its total thrust is :math:`T^*`.
    gains : Mapping[str, float]
        Gains by name; unknown names are rejected.
    rate_hz : float
        Controller sample rate [Hz], > 0.
    setpoint : Mapping[str, float], optional
        References ``theta``, ``x``, ``y`` [rad, m]; default the trim state.
    settings : PIDSettings
        Saturation and anti-windup.

    Raises
    ------
    ControllerError
        For unknown gains, a non-positive rate, or gains on an axis the plant does not have.
    """
    unknown = set(gains) - set(GAIN_NAMES)
    if unknown:
        raise ControllerError(f"unknown PID gain(s) {sorted(unknown)}; expected "
                              f"{', '.join(GAIN_NAMES)}")
    if tuple(c.name for c in model.controls) != ("F1", "F2"):
        raise ControllerError(f"the planar PID needs controls F1, F2, not {model.name}'s")
    l1, l2 = _levers(model)
    names = model.state_names()
    full = {k: float(gains.get(k, 0.0)) for k in GAIN_NAMES}
    ref = {a: float(op.x[names.index(a)]) if a in names else 0.0 for a in AXES}
    ref.update(setpoint or {})

    x = ca.SX.sym("x", model.nx)
    integrated = [a for a in AXES if full[f"ki_{a}"] != 0.0]
    z = ca.SX.sym("z", len(integrated))
    effort = {}
    errors = []
    for a in AXES:
        if a not in names:
            if any(full[f"k{t}_{a}"] != 0.0 for t in "pid"):
                raise ControllerError(f"gains on {a} but {model.name} has no state {a}")
            effort[a] = 0.0
            continue
        e = x[names.index(a)] - ref[a]
        e_dot = x[names.index(_RATES[a])]
        integral = z[integrated.index(a)] if a in integrated else 0.0
        if a in integrated:
            errors.append(e)
        effort[a] = full[f"kp_{a}"] * e + full[f"ki_{a}"] * integral + full[f"kd_{a}"] * e_dot
    thrust = float(np.sum(op.u)) - effort["y"]
    torque = -effort["theta"] + effort["x"]
    # Invert F1 + F2 = T, F2 L2 - F1 L1 = M exactly.
    u = ca.vertcat((thrust * l2 - torque) / (l1 + l2), (thrust * l1 + torque) / (l1 + l2))
    z_dot = ca.vertcat(*errors) if errors else ca.SX(0, 1)
    law = ca.Function("planar_pid", [x, z], [u, z_dot], ["x", "z"], ["u", "z_dot"])
    outer = effort["x"] / full["kp_theta"] if full["kp_theta"] else 0.0
    attitude = ca.Function("planar_pid_attitude", [x, z], [ref["theta"] + outer])
    internal = tuple(Signal(f"int_{a}", "rad*s" if a == "theta" else "m*s",
                            f"integral of the {a} error") for a in integrated)
    return PlanarPID(gains=full, rate_hz=rate_hz, states=model.states, controls=model.controls,
                     internal_states=internal, law=law, setpoint=ref, operating_point=op,
                     u_min=model.u_min, u_max=model.u_max, settings=settings,
                     attitude=attitude)
