"""Zero-order-hold discretisation of a linear model at a controller's sample period."""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from scipy.signal import cont2discrete

from recoilctl.linearize.linear_model import LinearModel
from recoilctl.ocp.plants.signals import Signal, names


@dataclass(frozen=True)
class DiscreteLinearModel:
    """:math:`\\delta x_{k+1} = A_d\\,\\delta x_k + B_d\\,\\delta u_k + E_d\\,\\delta d_k`,
    :math:`\\delta y_k = C\\,\\delta x_k + D\\,\\delta u_k`, with inputs held over each sample.

    Parameters
    ----------
    Ad, Bd, Ed : numpy.ndarray
        Sampled state, input and disturbance matrices.
    C, D : numpy.ndarray
        Output matrices (unchanged by sampling).
    dt : float
        Sample period [s].
    states, inputs, disturbances, outputs : tuple of Signal
        Names and units, as in ``source``.
    source : LinearModel
        The continuous model that was sampled.
    """

    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    disturbances: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    source: LinearModel

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``Ad`` (z-plane), sorted by real part then imaginary part."""
        ev = np.linalg.eigvals(self.Ad)
        return ev[np.lexsort((ev.imag, ev.real))]

    def to_statespace(self) -> control.StateSpace:
        """The input->output system as a named discrete-time ``control.StateSpace``."""
        return control.ss(self.Ad, self.Bd, self.C, self.D, self.dt,
                          states=list(names(self.states)), inputs=list(names(self.inputs)),
                          outputs=list(names(self.outputs)), name=self.source.plant)


def discretize(lin: LinearModel, dt: float) -> DiscreteLinearModel:
    """Sample ``lin`` with a zero-order hold on inputs and disturbances.

    .. math::
        A_d = e^{A\\,\\Delta t},\\qquad
        [B_d\\; E_d] = \\int_0^{\\Delta t} e^{A s}\\,\\mathrm ds\\,[B\\; E]

    (``scipy.signal.cont2discrete``, method ``"zoh"``). The disturbance is held too, which is
    exact for a constant bias; a sub-millisecond recoil pulse is better entered as its impulse.

    Parameters
    ----------
    lin : LinearModel
        Continuous-time model.
    dt : float
        Sample period [s], > 0.

    Raises
    ------
    ValueError
        For a non-positive or non-finite ``dt``.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds (got {dt!r})")
    nu = lin.B.shape[1]
    inputs = np.hstack([lin.B, lin.E])
    feedthrough = np.hstack([lin.D, np.zeros((lin.D.shape[0], lin.E.shape[1]))])
    ad, bd, _, _, _ = cont2discrete((lin.A, inputs, lin.C, feedthrough), dt, method="zoh")
    return DiscreteLinearModel(Ad=ad, Bd=bd[:, :nu], Ed=bd[:, nu:], C=lin.C, D=lin.D,
                               dt=float(dt), states=lin.states, inputs=lin.inputs,
                               disturbances=lin.disturbances, outputs=lin.outputs, source=lin)
