"""The cascade's linearised law as an exact function of its own gains, from a few builds.

Per axis the gains a structured design chooses are the attitude P :math:`A` and the rate
loop's effective P and D (:math:`k_p = K P`, :math:`k_d = K D` on PX4, where ``MC_*RATE_K``
multiplies P, I and D but not FF: ``mc_rate_control_params.yaml`` @ 0227117ffe33,
:mod:`recoilctl.design.autopilot.px4_rate_map`; :math:`P`, :math:`D` on ArduPilot). The
cascade's continuous law is affine in the rate gains for a fixed set of filter states, and the
rate set-point :math:`r = A e` multiplies them by :math:`A`: every Jacobian of the law at trim
(:class:`~recoilctl.design.autopilot.sampled_loop.LawJacobian`, stacked as one matrix
:math:`L`) is multi-affine in :math:`(A, k_p, k_d)` on each axis, and
the axes add (each drives its own torque and filters). So with the axis's gains at the
corners :math:`\\theta_j \\in \\{s_j, 2 s_j\\}` of a box and :math:`t_j = \\theta_j/s_j - 1`,

.. math::
    L(\\theta) = L_0 + \\sum_{axes} \\Big(\\sum_{c \\in \\{0,1\\}^3}
                 \\prod_j t_j^{c_j} (1 - t_j)^{1 - c_j}\\, L_c - L_0\\Big)

holds exactly at any gains (trilinear interpolation of a multi-affine map), and so does its
derivative; :math:`1 + 7 n_{axes}` automatic-differentiation linearisations of built
cascades give the basis (the same idea as the analogy grid's affine loop,
:mod:`recoilctl.design.analogy.gain_basis`). The rate I, feed-forward and filters stay as
given; a D whose derivative filter is off stays at zero.

PX4's ``K`` is 1 unless the rate P would leave its documented range, when ``K`` carries the
excess (as :func:`recoilctl.design.autopilot.mapping.to_cascade` does); the bounds keep every
parameter in its range (:mod:`recoilctl.design.autopilot.ranges`).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np

from recoilctl.design.autopilot.cascade import Cascade, cascade
from recoilctl.design.autopilot.cascade_settings import (DEFAULTS, CascadeSettings, ap_names,
                                                         px4_names)
from recoilctl.design.autopilot.ranges import RANGES
from recoilctl.design.autopilot.sampled_loop import HeldPlant, LawJacobian, law_jacobian
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint

TERMS = ("att_p", "p", "d")
"""The gains a structured design chooses per axis: attitude P, effective rate P and D."""


@dataclass(frozen=True)
class GainVariable:
    """One gain a structured design chooses.

    Parameters
    ----------
    axis, term : str
        Its axis and term (:data:`TERMS`).
    lo, hi : float
        Bounds that keep the autopilot's parameters in their documented ranges
        [the term's unit; ``hi`` is ``inf`` where the range is open].
    scale : float
        Its size: the start's value, else the autopilot's default (on pitch when the axis's
        default is zero); the basis's corners are ``scale`` and ``2 scale``.
    """

    axis: str
    term: str
    lo: float
    hi: float
    scale: float


def _names(autopilot: str, axis: str) -> dict[str, str]:
    return px4_names(axis) if autopilot == "px4" else ap_names(axis)


def _derivative_filter(autopilot: str, axis: str) -> str:
    """The parameter of the low-pass a D term needs (:mod:`.px4_rate_map`, :mod:`.ardupilot_rate_map`)."""
    return "IMU_DGYRO_CUTOFF" if autopilot == "px4" else ap_names(axis)["fltd"]


def effective(values: dict[str, float], autopilot: str, axis: str) -> dict[str, float]:
    """An axis's :data:`TERMS` and rate I as the law sees them (PX4: times ``K``)."""
    n = _names(autopilot, axis)
    k = values[n["k"]] if autopilot == "px4" else 1.0
    return {"att_p": values[n["att_p"]], "p": k * values[n["p"]], "d": k * values[n["d"]],
            "i": k * values[n["i"]]}


def parameters(values: dict[str, float], autopilot: str, axis: str,
               gains: dict[str, float]) -> dict[str, float]:
    """The autopilot's parameters of an axis for effective ``gains`` (module docstring), the
    rate I's effective value kept."""
    n = _names(autopilot, axis)
    kept = effective(values, autopilot, axis)["i"]
    if autopilot == "ardupilot":
        return {n["att_p"]: gains["att_p"], n["p"]: gains["p"], n["d"]: gains["d"]}
    k = max(1.0, gains["p"] / RANGES[n["p"]][1])
    return {n["att_p"]: gains["att_p"], n["p"]: gains["p"] / k, n["d"]: gains["d"] / k,
            n["i"]: kept / k, n["k"]: k}


def _bounds(autopilot: str, axis: str, term: str) -> tuple[float, float]:
    n = _names(autopilot, axis)
    lo, hi = RANGES[n[term]][:2]
    if autopilot == "px4" and term == "p":
        hi = hi * RANGES[n["k"]][1]
    return float(lo or 0.0), float("inf") if hi is None else float(hi)


def gain_variables(settings: CascadeSettings, axes: tuple[str, ...]) -> tuple[GainVariable, ...]:
    """The gains a structured design of ``settings`` chooses, in axis then :data:`TERMS`
    order."""
    autopilot = settings.autopilot
    values = settings.full(axes)
    pitch = effective(DEFAULTS[autopilot], autopilot, "pitch")
    out = []
    for axis in axes:
        start = effective(values, autopilot, axis)
        own = effective(DEFAULTS[autopilot], autopilot, axis)
        for term in TERMS:
            if term == "d" and values[_derivative_filter(autopilot, axis)] <= 0.0:
                continue
            scale = start[term] or own[term] or pitch[term]
            lo, hi = _bounds(autopilot, axis, term)
            out.append(GainVariable(axis, term, lo, hi, float(scale)))
    return tuple(out)


def settings_at(settings: CascadeSettings, variables: tuple[GainVariable, ...],
                theta: np.ndarray, axes: tuple[str, ...]) -> CascadeSettings:
    """``settings`` with the chosen gains ``theta`` (one per variable) as parameters."""
    values = settings.full(axes)
    out = dict(values)
    for axis in axes:
        gains = {t: v for t, v in effective(values, settings.autopilot, axis).items()
                 if t in TERMS}
        gains |= {var.term: float(th) for var, th in zip(variables, theta) if var.axis == axis}
        out |= parameters(values, settings.autopilot, axis, gains)
    return dataclasses.replace(settings, values=out)


def _stack(law: LawJacobian) -> np.ndarray:
    return np.block([[law.Ux, law.Uz], [law.Gx, law.Gz]])


@dataclass(frozen=True)
class CascadeBasis:
    """The law's Jacobians as an exact function of the chosen gains (module docstring).

    Parameters
    ----------
    variables : tuple of GainVariable
        The gains, in order.
    base : numpy.ndarray
        :math:`L_0`, every gain at its ``scale``.
    corners : dict
        Per axis, :math:`L_c` by corner (tuple of 0/1 over the axis's variables).
    shape : tuple of int
        :math:`(n_u, n_x, n_z)`: the blocks of :math:`L`.
    internal : tuple of str
        The cascade's own states, every D on (each axis's derivative filter included).
    """

    variables: tuple[GainVariable, ...]
    base: np.ndarray
    corners: dict[str, dict[tuple[int, ...], np.ndarray]]
    shape: tuple[int, int, int]
    internal: tuple[str, ...]

    def _split(self, stacked: np.ndarray) -> LawJacobian:
        nu, nx, _ = self.shape
        return LawJacobian(Ux=stacked[:nu, :nx], Uz=stacked[:nu, nx:], Gx=stacked[nu:, :nx],
                           Gz=stacked[nu:, nx:])

    def law(self, theta: np.ndarray) -> tuple[LawJacobian, list[LawJacobian]]:
        """:math:`L(\\theta)` and its derivative by each gain."""
        t = np.asarray(theta, float) / np.array([v.scale for v in self.variables]) - 1.0
        total = self.base.copy()
        grads = [np.zeros_like(self.base) for _ in self.variables]
        for axis, corners in self.corners.items():
            own = [i for i, v in enumerate(self.variables) if v.axis == axis]
            total -= self.base
            for corner, mat in corners.items():
                factors = [t[i] if c else 1.0 - t[i] for i, c in zip(own, corner)]
                total += np.prod(factors) * mat
                for j, (i, c) in enumerate(zip(own, corner)):
                    rest = np.prod(factors[:j] + factors[j + 1:])
                    grads[i] += (rest if c else -rest) / self.variables[i].scale * mat
        return self._split(total), [self._split(g) for g in grads]


def cascade_basis(model: PlantModel, op: OperatingPoint, settings: CascadeSettings, *,
                  rate_hz: float, plant: HeldPlant, axes: tuple[str, ...]) -> CascadeBasis:
    """Build the basis of ``settings``'s cascade on ``model`` (module docstring).

    Parameters
    ----------
    model, op : PlantModel, OperatingPoint
        Plant and trim.
    settings : CascadeSettings
        The cascade whose rate I, feed-forward, filters and height loop the basis keeps; its
        gains set the corners (:class:`GainVariable`).
    rate_hz : float
        Rate-loop rate [Hz].
    plant : HeldPlant
        ``model`` sampled at ``rate_hz`` (:func:`~.sampled_loop.held_plant`).
    axes : tuple of str
        The cascade's axes.
    """
    variables = gain_variables(settings, axes)
    scales = np.array([v.scale for v in variables])

    def built(theta: np.ndarray) -> Cascade:
        return cascade(model, op, settings=settings_at(settings, variables, theta, axes),
                       rate_hz=rate_hz)

    base_ctrl = built(scales)
    base = _stack(law_jacobian(base_ctrl, plant))
    corners: dict[str, dict[tuple[int, ...], np.ndarray]] = {}
    for axis in axes:
        own = [i for i, v in enumerate(variables) if v.axis == axis]
        corners[axis] = {}
        for corner in itertools.product((0, 1), repeat=len(own)):
            theta = scales.copy()
            theta[own] *= 1.0 + np.array(corner)
            corners[axis][corner] = base if not any(corner) else \
                _stack(law_jacobian(built(theta), plant))
    nx = len(plant.held)
    return CascadeBasis(variables=variables, base=base, corners=corners,
                        shape=(model.nu, nx, base.shape[1] - nx),
                        internal=tuple(s.name for s in base_ctrl.internal_states))
