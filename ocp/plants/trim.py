"""Trim: the operating point (hover by default) that linearisation and design start from."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal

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


def trim_variants(model: PlantModel, op: OperatingPoint, params: np.ndarray, *,
                  iterations: int = 8, tol: float = RESIDUAL_TOL) -> tuple[np.ndarray, np.ndarray]:
    """Trims of ``model`` with each row of ``params`` as its parameter vector, from ``op``.

    The same equilibrium as :func:`operating_point` (states outside ``model.trim_free`` held at
    ``op``'s values; controls and free states solved, the controls tie-broken towards
    ``op.u``), found for many parameter sets at once by Gauss-Newton from ``op`` on

    .. math:: r(w; p) = \\big(f(x(w), u(w), 0, p),\\ \\epsilon\\,(u - u^*) / s\\big)

    (the batch's campaigns draw plants a few per cent from nominal, where Newton converges in
    a handful of iterations), the controls clipped to the actuator bounds.

    Parameters
    ----------
    model : PlantModel
        The nominal plant (its structure; ``model.p`` is replaced by each row).
    op : OperatingPoint
        Its trim: the start, and the fixed states.
    params : numpy.ndarray
        ``(n, len(model.p))`` parameter vectors.

    Returns
    -------
    x, u : numpy.ndarray
        ``(n, nx)`` trim states and ``(n, nu)`` controls.

    Raises
    ------
    TrimError
        Naming the first parameter set with no equilibrium within the actuator limits.
    """
    params = np.atleast_2d(np.asarray(params, dtype=float))
    names = model.state_names()
    free = [i for i, n in enumerate(names) if n in model.trim_free]
    w = ca.SX.sym("w", model.nu + len(free))
    p = ca.SX.sym("p", len(model.p))
    x = ca.SX(np.asarray(op.x, dtype=float))
    for k, i in enumerate(free):
        x[i] = w[model.nu + k]
    u = w[:model.nu]
    xdot = model.f(x, u, ca.DM.zeros(model.nd), p)
    scale = np.maximum(np.abs(model.u_nominal), 1.0)
    r = ca.vertcat(xdot, _TIE_BREAK * (u - ca.DM(op.u)) / scale)
    n = len(params)
    lb = np.concatenate([model.u_min, np.full(len(free), -np.inf)])
    ub = np.concatenate([model.u_max, np.full(len(free), np.inf)])
    W = np.tile(np.concatenate([op.u, np.asarray(op.x)[free]])[:, None], (1, n))
    # As operating_point: the tie-broken problem first, then the equations alone (minimum-norm
    # steps) so that the residual reaches round-off.
    for residual, count in ((r, iterations), (xdot, 3)):
        newton = ca.Function("trim_newton", [w, p], [residual, ca.jacobian(residual, w)]).map(n)
        for _ in range(count):
            res, jac = (np.asarray(v) for v in newton(W, params.T))
            jac = jac.reshape(res.shape[0], n, W.shape[0]).transpose(1, 0, 2)
            step = np.stack([np.linalg.lstsq(jac[k], res[:, k], rcond=None)[0]
                             for k in range(n)])
            W = np.clip(W - step.T, lb[:, None], ub[:, None])
    rates = np.abs(np.asarray(newton(W, params.T)[0]))
    worst = int(np.argmax(rates.max(axis=0)))
    if rates[:, worst].max() > tol:
        raise TrimError(f"{model.name} with parameter set {worst} has no equilibrium near the "
                        f"nominal one within its actuator limits (residual "
                        f"{rates[:, worst].max():.3g})")
    xs = np.tile(np.asarray(op.x, dtype=float), (n, 1))
    xs[:, free] = W[model.nu:].T
    return xs, W[:model.nu].T.copy()
