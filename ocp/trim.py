"""Trim: the operating point (hover by default) that linearisation and design start from."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.signals import Signal

RESIDUAL_TOL = 1e-8
_TIE_BREAK = 1e-3


class TrimError(ValueError):
    """The model has no equilibrium at the requested state within its actuator limits."""


@dataclass(frozen=True)
class OperatingPoint:
    """An equilibrium :math:`f(x^*, u^*, 0, p) \\approx 0` of a plant.

    Parameters
    ----------
    model : str
        Name of the plant it belongs to.
    states, controls : tuple of Signal
        Names and units of ``x`` and ``u``.
    x, u : numpy.ndarray
        Trim state and control.
    residual : float
        :math:`\\|f(x^*, u^*, 0, p)\\|_\\infty` in the states' derivative units.
    """

    model: str
    states: tuple[Signal, ...]
    controls: tuple[Signal, ...]
    x: np.ndarray
    u: np.ndarray
    residual: float

    def as_dict(self) -> dict[str, object]:
        """Plain data: state and control values by name, and the residual."""
        return {"model": self.model,
                "x": {s.name: float(v) for s, v in zip(self.states, self.x)},
                "u": {s.name: float(v) for s, v in zip(self.controls, self.u)},
                "residual": self.residual}


def operating_point(model: PlantModel, *, state: dict[str, float] | None = None,
                    tol: float = RESIDUAL_TOL) -> OperatingPoint:
    """Find the trim control (and free states) that hold ``state`` in equilibrium.

    States not in ``model.trim_free`` are fixed at ``state`` (unnamed ones at 0: hover at the
    origin). The controls ``u`` and free states ``a`` solve, within the actuator bounds,

    .. math:: \\min_{u, a} \\|f(x, u, 0, p)\\|^2 + \\epsilon^2 \\|(u - u_{nom}) / s\\|^2

    (the small tie-break picks ``u_nom`` where trim is not unique, e.g. the rig's total
    thrust), then the same without the tie-break, so that the residual reaches round-off.

    Parameters
    ----------
    model : PlantModel
        The plant.
    state : dict, optional
        Fixed state values by name [state units]; defaults to hover at the origin.
    tol : float
        Largest acceptable residual :math:`\\|f\\|_\\infty`.

    Raises
    ------
    TrimError
        If the state cannot be held within the actuator limits (e.g. thrust-to-weight below
        1), naming the residual and the model's thrust-to-weight ratio.
    """
    state = dict(state or {})
    names = model.state_names()
    unknown = set(state) - set(names)
    if unknown:
        raise TrimError(f"unknown state(s) {sorted(unknown)} for model {model.name}")
    free = [i for i, n in enumerate(names) if n in model.trim_free]
    x_fixed = np.array([state.get(n, 0.0) for n in names], dtype=float)

    u = ca.SX.sym("u", model.nu)
    a = ca.SX.sym("a", len(free))
    x = ca.SX(x_fixed)
    for k, i in enumerate(free):
        x[i] = a[k]
    w = ca.vertcat(u, a)
    xdot = model.f(x, u, ca.DM.zeros(model.nd), model.p)
    scale = np.maximum(np.abs(model.u_nominal), 1.0)
    tie = _TIE_BREAK * (u - model.u_nominal) / scale
    fns = [ca.Function(f"trim_{k}", [w], [r, ca.jacobian(r, w)])
           for k, r in enumerate((ca.vertcat(xdot, tie), xdot))]

    lb = np.concatenate([model.u_min, np.full(len(free), -np.inf)])
    ub = np.concatenate([model.u_max, np.full(len(free), np.inf)])
    w0 = np.concatenate([model.u_nominal, x_fixed[free]])
    w0 = np.clip(w0, lb, ub)
    for fn in fns:
        sol = least_squares(lambda v, fn=fn: np.asarray(fn(v)[0]).ravel(), w0,
                            jac=lambda v, fn=fn: np.asarray(fn(v)[1]), bounds=(lb, ub),
                            method="trf", ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=200)
        w0 = sol.x
    u_opt = w0[:model.nu]
    x_opt = x_fixed.copy()
    x_opt[free] = w0[model.nu:]
    rates = np.abs(model.xdot(x_opt, u_opt))
    residual = float(np.max(rates, initial=0.0))
    if residual > tol:
        worst = names[int(np.argmax(rates))]
        ratio = ("" if model.thrust_to_weight is None
                 else f"; thrust-to-weight ratio is {model.thrust_to_weight:.3g}")
        raise TrimError(f"{model.name} has no equilibrium at the requested state within its "
                        f"actuator limits (residual {residual:.3g} in d{worst}/dt{ratio})")
    return OperatingPoint(model=model.name, states=model.states, controls=model.controls,
                          x=x_opt, u=u_opt, residual=residual)
