"""Linearisation by CasADi automatic differentiation, open or closed loop, names kept."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import control
import numpy as np

from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal, names
from recoilctl.ocp.plants.trim import OperatingPoint


class FeedbackLaw(Protocol):
    """What :func:`linearize` needs of a controller: a symbolic law and its internal states.

    ``law`` is ``(x, z) -> (u, z_dot)``, or None for a design without a closed-form law (an
    MPC), which cannot be linearised in closed loop.
    """

    internal_states: tuple[Signal, ...]
    law: ca.Function | None


@dataclass(frozen=True)
class LinearModel:
    """:math:`\\dot{\\delta x} = A\\,\\delta x + B\\,\\delta u + E\\,\\delta d`,
    :math:`\\delta y = C\\,\\delta x + D\\,\\delta u`, deviations from an operating point.

    Parameters
    ----------
    A, B, E, C, D : numpy.ndarray
        System matrices; ``B``/``D`` act on ``inputs``, ``E`` on ``disturbances``.
    states, inputs, disturbances, outputs : tuple of Signal
        Names and units of the deviation vectors. Closed loop, ``inputs`` are the recoil
        disturbance channels (so ``B == E``) and ``states`` include the controller's own.
    operating_point : OperatingPoint
        Where the model was linearised.
    plant : str
        Name of the plant model.
    controller : dict or None
        Kind and gains of the controller closed around the plant, ``None`` for open loop.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    disturbances: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    operating_point: OperatingPoint
    plant: str
    controller: dict[str, Any] | None = None

    @property
    def closed_loop(self) -> bool:
        """Whether a controller is closed around the plant."""
        return self.controller is not None

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A`` [1/s], sorted by real part then imaginary part."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.lexsort((ev.imag, ev.real))]

    def to_statespace(self) -> control.StateSpace:
        """The input->output system as a named ``control.StateSpace``."""
        return control.ss(self.A, self.B, self.C, self.D, states=list(names(self.states)),
                          inputs=list(names(self.inputs)), outputs=list(names(self.outputs)),
                          name=self.plant)


def _jac(expr: ca.SX, wrt: ca.SX, args: list[ca.SX], values: list[np.ndarray]) -> np.ndarray:
    fn = ca.Function("jacobian_at_trim", args, [ca.jacobian(expr, wrt)])
    return np.asarray(fn(*values), dtype=float).reshape(expr.numel(), wrt.numel())


def linearize(model: PlantModel, op: OperatingPoint, *, controller: FeedbackLaw | None = None
              ) -> LinearModel:
    """Linearise ``model`` at ``op`` by automatic differentiation.

    Open loop the result maps controls (``B``, ``D``) and recoil disturbances (``E``) to the
    outputs. With ``controller`` its law :math:`u = k(x, z)`, :math:`\\dot z = g(x, z)` is closed
    around the plant and the result is the closed-loop map from the recoil inputs to the
    outputs (thesis §3.1.2):

    .. math::
        A_{cl} = \\begin{bmatrix} f_x + f_u k_x & f_u k_z \\\\ g_x & g_z \\end{bmatrix},\\quad
        B_{cl} = \\begin{bmatrix} f_d \\\\ 0 \\end{bmatrix}

    Parameters
    ----------
    model : PlantModel
        Nonlinear plant.
    op : OperatingPoint
        Trim point of ``model``.
    controller : FeedbackLaw, optional
        Feedback law to close around the plant; its integrators start at zero.
    """
    if op.model != model.name:
        raise ValueError(f"operating point is for {op.model}, not {model.name}")
    x = ca.SX.sym("x", model.nx)
    u = ca.SX.sym("u", model.nu)
    d = ca.SX.sym("d", model.nd)
    d0 = np.zeros(model.nd)
    if controller is None:
        xdot = model.f(x, u, d, model.p)
        y = model.h(x, u, d, model.p)
        args, vals = [x, u, d], [op.x, op.u, d0]
        fd = _jac(xdot, d, args, vals)
        return LinearModel(A=_jac(xdot, x, args, vals), B=_jac(xdot, u, args, vals), E=fd,
                           C=_jac(y, x, args, vals), D=_jac(y, u, args, vals),
                           states=model.states, inputs=model.controls,
                           disturbances=model.disturbances, outputs=model.outputs,
                           operating_point=op, plant=model.name)
    if controller.law is None:
        raise ValueError(f"{getattr(controller, 'kind', 'the controller')} has no closed-form "
                         "law to close the loop with; linearise the plant open loop")
    z = ca.SX.sym("z", len(controller.internal_states))
    u_law, z_dot = controller.law(x, z)
    xdot = ca.vertcat(model.f(x, u_law, d, model.p), z_dot)
    y = model.h(x, u_law, d, model.p)
    big_x = ca.vertcat(x, z)
    args, vals = [x, z, d], [op.x, np.zeros(z.numel()), d0]
    b = _jac(xdot, d, args, vals)
    states = model.states + tuple(controller.internal_states)
    return LinearModel(A=_jac(xdot, big_x, args, vals), B=b, E=b, C=_jac(y, big_x, args, vals),
                       D=_jac(y, d, args, vals), states=states, inputs=model.disturbances,
                       disturbances=model.disturbances, outputs=model.outputs,
                       operating_point=op, plant=model.name,
                       controller={"kind": getattr(controller, "kind", "custom"),
                                   "gains": dict(getattr(controller, "gains", {}))})
