"""The planar PID loop's channel as an affine function of ``(kp_theta, kd_theta)``.

The planar PID law is affine in its gains, so the closed-loop matrix is

.. math:: A(k_p, k_d) = A_0 + k_p A_{k_p} + k_d A_{k_d}

and three AD linearisations give the basis exactly: a grid of gains then costs no further
linearisation (:func:`recoilctl.design.analogy.grid.fit_grid`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from recoilctl.design.laws.pid import planar_pid
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal, index_of
from recoilctl.ocp.plants.trim import OperatingPoint

_ANY_RATE_HZ = 1.0  # the continuous law that linearize() closes does not use the sample rate


@dataclass(frozen=True)
class ClosedLoopBasis:
    """One channel of the closed loop as an affine function of ``(kp_theta, kd_theta)``.

    Parameters
    ----------
    A0, A_kp, A_kd : numpy.ndarray
        :math:`A = A_0 + k_p A_{k_p} + k_d A_{k_d}` over all closed-loop states.
    b, c : numpy.ndarray
        The channel's input column of :math:`B` and output row of :math:`C`.
    states : tuple of Signal
        Closed-loop states (plant, then controller).
    keep : numpy.ndarray
        States both structurally reachable from ``b`` and observable from ``c`` through the
        sparsity of :math:`A` at any gains; the others cannot appear in the channel.
    input, output : Signal
        The channel.
    """

    A0: np.ndarray
    A_kp: np.ndarray
    A_kd: np.ndarray
    b: np.ndarray
    c: np.ndarray
    states: tuple[Signal, ...]
    keep: np.ndarray
    input: Signal
    output: Signal

    def A(self, kp: Any, kd: Any, *, reduced: bool = False) -> np.ndarray:
        """:math:`A(k_p, k_d)`, stacked over the broadcast shape of ``kp`` and ``kd``."""
        kp, kd = (np.asarray(v, float)[..., None, None] for v in (kp, kd))
        a = self.A0 + kp * self.A_kp + kd * self.A_kd
        return a[..., self.keep, :][..., self.keep] if reduced else a


def _closure(pattern: np.ndarray, start: np.ndarray) -> np.ndarray:
    seen = start.copy()
    while True:
        grown = seen | (pattern.astype(int) @ seen.astype(int) > 0)
        if np.array_equal(grown, seen):
            return seen
        seen = grown


def closed_loop_basis(model: PlantModel, op: OperatingPoint, *, base_gains: Mapping[str, float],
                      channel: tuple[str, str] = ("tau", "theta")) -> ClosedLoopBasis:
    """Linearise the planar PID loop at three gain points to get the affine basis of :math:`A`.

    With every other gain from ``base_gains``, :math:`A_0 = A(0, 0)`,
    :math:`A_{k_p} = A(1, 0) - A_0` and :math:`A_{k_d} = A(0, 1) - A_0`; this is exact because
    the law of :func:`recoilctl.design.laws.pid.planar_pid` is linear in its gains.

    Parameters
    ----------
    model : PlantModel
        Any planar plant with controls ``F1``, ``F2``.
    op : OperatingPoint
        Its trim.
    base_gains : Mapping[str, float]
        The fixed gains (``kp_theta``/``kd_theta`` in it are ignored).
    channel : tuple of str
        ``(disturbance input, output)`` names.

    Raises
    ------
    ValueError
        If the channel is zero, has a direct feedthrough, or its ``b``/``c`` depend on the
        gains.
    """
    lins = [linearize(model, op, controller=planar_pid(
        model, op, gains={**base_gains, "kp_theta": kp, "kd_theta": kd}, rate_hz=_ANY_RATE_HZ))
        for kp, kd in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))]
    lin = lins[0]
    j, i = index_of(lin.inputs, channel[0]), index_of(lin.outputs, channel[1])
    if any(not (np.array_equal(x.B, lin.B) and np.array_equal(x.C, lin.C)
                and np.array_equal(x.D, lin.D)) for x in lins) or lin.D[i, j] != 0.0:
        raise ValueError(f"{channel[0]} -> {channel[1]} must be strictly proper with input and "
                         "output maps independent of the gains")
    a0 = lin.A
    a_kp, a_kd = lins[1].A - a0, lins[2].A - a0
    b, c = lin.B[:, j], lin.C[i, :]
    pattern = (a0 != 0) | (a_kp != 0) | (a_kd != 0)
    keep = _closure(pattern, b != 0) & _closure(pattern.T, c != 0)
    if not keep.any():
        raise ValueError(f"{channel[0]} -> {channel[1]} is identically zero")
    return ClosedLoopBasis(A0=a0, A_kp=a_kp, A_kd=a_kd, b=b, c=c, states=lin.states, keep=keep,
                           input=lin.inputs[j], output=lin.outputs[i])
