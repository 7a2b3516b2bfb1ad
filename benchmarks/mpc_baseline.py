"""What the MPC benchmark's baselines share: the reference MPC's horizon problem handed to
another tool, in that tool's form, and the step that turns the tool's answer into a command.

Each baseline (:mod:`recoilctl.benchmarks.mpc_cvxpy`, :mod:`recoilctl.benchmarks.mpc_do_mpc`)
solves *the same* horizon QP (:mod:`recoilctl.design.mpc.qp`) as the reference
:class:`~recoilctl.design.mpc.mpc_controller.MPCController` at every sample, and sees the MPC's
scaling: inputs to [-1, 1]-sized ranges, actuator states likewise, the cost by the MPC's scale.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable
from recoilctl.design.mpc.mpc_controller import MPCController
from recoilctl.design.mpc.qp import PreviewQP, condense

SOLVER_TOL = 1e-8
"""Stopping tolerance of the baselines' solvers: CLARABEL (gap and feasibility) and IPOPT."""


def sqrt_factor(m: np.ndarray) -> np.ndarray:
    """:math:`L` with :math:`L^T L = M` for a symmetric positive semidefinite ``m``."""
    values, vectors = np.linalg.eigh((m + m.T) / 2)
    return np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.T


@dataclass(frozen=True)
class PhaseData:
    """What changes with the phase, in the form every tool takes it (scaled inputs).

    Parameters
    ----------
    qp : PreviewQP
        The phase's problem.
    w : numpy.ndarray
        Its disturbance preview ``(N, nx)``.
    aim : numpy.ndarray
        Coefficient of :math:`C_p^T C_p` added to each of the states :math:`x_0 .. x_N`,
        ``(N + 1,)`` [1/rad^2].
    row_sample : numpy.ndarray
        Sample :math:`j_r` of each exit row.
    row_x, row_u, row_f : numpy.ndarray
        The rows :math:`\\sqrt{\\rho_r}\\,(c_r, d_r, f_r)`.
    """

    qp: PreviewQP
    w: np.ndarray
    aim: np.ndarray
    row_sample: np.ndarray
    row_x: np.ndarray
    row_u: np.ndarray
    row_f: np.ndarray


class HorizonController(Controller):
    """Solves the horizon problem of ``reference`` (an :class:`MPCController`) at each sample
    with another tool; the command is its first input, or the reference's LQR fallback when
    the tool fails (counted).

    Parameters
    ----------
    reference : MPCController
        The MPC whose problem is solved.
    kind : str
        Controller kind reported in results.
    backend : str
        The tool and its solver, with versions.
    """

    def __init__(self, reference: MPCController, *, kind: str, backend: str):
        extra = reference.gain_table().extra
        op = reference.operating_point
        self._ref = reference
        self._x_trim = np.asarray(op.x, dtype=float)
        self._u_trim = np.asarray(op.u, dtype=float)
        self._scale_u = np.asarray(extra["input_scale"], dtype=float)
        self._lower = np.asarray(extra["bounds"]["lower"], dtype=float)
        self._upper = np.asarray(extra["bounds"]["upper"], dtype=float)
        nx, nu = len(reference.states), len(reference.controls)
        self._fallback = np.array([g.value for g in reference.gain_table().gains]).reshape(nu, nx)
        self._pointing = np.asarray(extra["pointing_rows"], dtype=float)
        self._q = np.asarray(extra["weights"]["Q"], dtype=float)
        self._terminal = np.asarray(extra["terminal"], dtype=float)
        self.horizon = int(extra["horizon"])
        # Every shot may put its exit rows in view at once.
        per_shot = max((len(p["exit_interval"]) for p in extra["shot_profiles"]), default=0)
        self.max_rows = max(1, len(extra["shots_s"]) * per_shot)
        qp = reference.horizon_problem(0.0)[0]
        base = np.repeat(self._q[None], self.horizon, axis=0)
        base[-1] = self._terminal
        self.base_qp = replace(qp, state_weights=base, row_sample=np.zeros(0, int),
                               row_state=np.zeros((0, qp.nx)), row_input=np.zeros((0, qp.nu)),
                               row_weight=np.zeros(0))
        # The MPC's own cost scale, so that every solver sees the same numbers.
        self.cost_scale = 1.0 / float(np.max(condense(self.base_qp).P.diagonal()))
        # The actuator states are in control units: scaled as the MPC scales the controls.
        state = [sig.name for sig in reference.states]
        self.state_scale = np.ones(nx)
        for j, c in enumerate(reference.controls):
            if f"{c.name}_act" in state:
                self.state_scale[state.index(f"{c.name}_act")] = self._scale_u[j]
        self.backend = backend
        self.failures = 0
        self.solver_s: list[float] = []
        self._phases: dict[int, PhaseData] = {}
        super().__init__(kind=kind, rate_hz=reference.rate_hz, states=reference.states,
                         controls=reference.controls,
                         internal_states=reference.internal_states)

    def initial_internal(self) -> np.ndarray:
        """The trim command, as the reference MPC."""
        return self._u_trim.copy()

    def phase_data(self, t: float) -> PhaseData:
        """The problem solved at ``t`` [s], cached by phase."""
        key = self._ref.phase(t)
        if key not in self._phases:
            qp, w, f = self._ref.horizon_problem(t)
            mat = self._pointing.T @ self._pointing
            extra = qp.state_weights - self.base_qp.state_weights
            aim = np.einsum("kij,ij->k", extra, mat) / np.sum(mat * mat)
            if not np.allclose(extra, aim[:, None, None] * mat, rtol=0.0,
                               atol=1e-9 * max(1.0, float(np.abs(extra).max()))):
                raise ValueError("phase weights are not the base plus the aim weight")
            root = np.sqrt(qp.row_weight)
            self._phases[key] = PhaseData(
                qp=qp, w=w, aim=np.concatenate([[0.0], aim]), row_sample=qp.row_sample,
                row_x=root[:, None] * qp.row_state, row_u=root[:, None] * qp.row_input,
                row_f=root * f)
        return self._phases[key]

    @abstractmethod
    def solve(self, t: float, dx: np.ndarray, u_prev: np.ndarray) -> np.ndarray | None:
        """Inputs ``(N, nu)`` (scaled) solving the problem at ``t`` [s] from the state
        deviation ``dx`` and the scaled previous command; None when the tool fails."""

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Command for the sample at ``t`` [s]; ``z`` is the previous command."""
        dx = x - self._x_trim
        u_s = self.solve(t, dx, (z - self._u_trim) / self._scale_u)
        if u_s is None:
            self.failures += 1
            u = np.clip(self._u_trim - self._fallback @ dx, self._lower, self._upper)
        else:
            u = self._u_trim + self._scale_u * u_s[0]
        return u, u.copy()

    def reset(self) -> None:
        """Previous command back to trim; the failure count and solver times cleared."""
        super().reset()
        self.failures = 0
        self.solver_s = []

    def stats(self) -> dict[str, Any]:
        """Since the last reset: solver failures (steps that applied the LQR fallback) and
        the median time the solver itself reported [us] (the rest of a step is the tool's
        own overhead)."""
        out: dict[str, Any] = {"failures": self.failures}
        if self.solver_s:
            out["solver_median_us"] = 1e6 * float(np.median(self.solver_s))
        return out

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The reference's (trim) attitude [rad]."""
        return self._ref.attitude_command(x, z)

    def gain_table(self) -> GainTable:
        """The reference's fallback gains and QP data; the tool in ``extra["backend"]``."""
        table = self._ref.gain_table()
        return GainTable(kind=self.kind, rate_hz=self.rate_hz, gains=table.gains,
                         operating_point=table.operating_point,
                         extra={**table.extra, "backend": self.backend})
