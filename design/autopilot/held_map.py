"""A rate loop as the exact linear map it is at the loop rate, for either autopilot: the gyro
filtered at the IMU rate with the gyro held over each loop sample, the per-axis map
:math:`z_{k+1} = \\Phi z_k + \\Gamma v_k`, :math:`\\tau_k = H z_k + J v_k` over the inputs
:math:`v = (r, \\omega)`, its modal coordinates, and the continuous law that is exactly that map
when its input is held over a sample.

The autopilots' own maps are :mod:`recoilctl.design.autopilot.px4_rate_map` and
:mod:`recoilctl.design.autopilot.ardupilot_rate_map`.

**Held over a loop sample.** An IMU-rate system :math:`s_{j+1} = A s_j + B x_j`,
:math:`y_j = C s_j + D x_j` at :math:`f_s = m f`, its input held at the loop sample's
:math:`\\omega_k` over its :math:`m` IMU samples and the last one published:

.. math::
    s_{k+1} = A^m s_k + \\textstyle\\sum_{i<m} A^i B\\, \\omega_k, \\qquad
    y_k = C A^{m-1} s_k + (C \\textstyle\\sum_{i<m-1} A^i B + D)\\, \\omega_k \\qquad (1)

**Continuous equivalent** at the loop rate :math:`f = 1/h` (principal matrix logarithm):

.. math::
    h \\begin{bmatrix} F & G \\\\ 0 & 0 \\end{bmatrix}
    = \\log \\begin{bmatrix} \\Phi & \\Gamma \\\\ 0 & I \\end{bmatrix} \\qquad (2)

held over a sample, :math:`\\dot z = F z + G v` is exactly the map; it exists where no
eigenvalue of :math:`\\Phi` is zero or negative real (no pure delay, no pole the loop rate folds
onto the negative axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, logm

from recoilctl.design.controller import ControllerError
from recoilctl.ocp.plants.signals import Signal


@dataclass(frozen=True)
class RateMap:
    """One axis's rate loop at the loop rate, inputs :math:`v = (r, \\omega)`.

    Attributes
    ----------
    names : tuple of Signal
        The states :math:`z`, in order.
    Phi, Gamma : numpy.ndarray
        :math:`z_{k+1} = \\Phi z_k + \\Gamma v_k` (``n x n``, ``n x 2``).
    H, J : numpy.ndarray
        :math:`\\tau_k = H z_k + J v_k` (``1 x n``, ``1 x 2``) [normalised torque].
    E, Ev : numpy.ndarray
        :math:`\\epsilon_k = E z_k + E_v v_k`, the rate error the integrator takes [rad/s].
    integrator : int or None
        Index of the integrator in :math:`z`, if the axis has an I term.
    limit : float
        The integrator's limit [normalised torque].
    ki_dt : float
        The integrator's step per unit rate error [s/rad].
    PD, PDv : numpy.ndarray
        :math:`P + D = PD\\, z_k + PD_v v_k`, the part a P + D limit cuts [normalised torque]
        (zeros where the autopilot has none).
    pd_limit : float
        That limit [normalised torque] (infinite: none).
    """

    names: tuple[Signal, ...]
    Phi: np.ndarray
    Gamma: np.ndarray
    H: np.ndarray
    J: np.ndarray
    E: np.ndarray
    Ev: np.ndarray
    integrator: int | None
    limit: float
    ki_dt: float
    PD: np.ndarray | None = None
    PDv: np.ndarray | None = None
    pd_limit: float = math.inf


def held(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, m: int
         ) -> tuple[np.ndarray, ...]:
    """Eq. (1): the IMU-rate system over ``m`` samples of one held input, its output at the
    last: :math:`(A^m, \\sum_{i<m} A^i B, C A^{m-1}, C \\sum_{i<m-1} A^i B + D)`."""
    n = a.shape[0]
    power, acc = np.eye(n), np.zeros((n, 1))
    for _ in range(m - 1):
        acc = acc + power @ b
        power = a @ power
    return a @ power, acc + power @ b, c @ power, c @ acc + d


def modal(phi: np.ndarray, gamma: np.ndarray, c: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[str, str]]]:
    """A loop-rate gyro chain of Eq. (1) in real modal coordinates :math:`s = V \\sigma`
    (a complex pair's real and imaginary parts, a real mode's vector), each state scaled to its
    share of the published rate :math:`y` [rad/s] (``c``'s first row), or of the second row's
    output [rad/s^2] for a mode that only it sees: the direct-form states are nearly parallel at
    a low cutoff (:math:`w_1 \\approx w_2`), which the modal ones are not. Returns
    :math:`(V^{-1}\\Phi V, V^{-1}\\Gamma, C V)` and the states' names and units."""
    n = phi.shape[0]
    if n == 0:
        return phi, gamma, c, []
    lam, vec = np.linalg.eig(phi)
    cols, done = [], set()
    for j in np.argsort(-np.abs(lam.imag)):
        if j in done:
            continue
        done.add(j)
        if abs(lam[j].imag) > 1e-12 * max(1.0, abs(lam[j])):
            cols += [vec[:, j].real, vec[:, j].imag]
            done.add(int(np.argmin(np.abs(lam - np.conj(lam[j])) + (np.arange(n) == j))))
        else:
            cols.append(vec[:, j].real)
    v = np.array(cols).T
    names = []
    for j in range(n):
        share = c @ v[:, j]
        row = 0 if abs(share[0]) > 1e-9 * np.max(np.abs(share)) else 1
        v[:, j] /= share[row]
        names.append((f"gyro_mode{j + 1}", ("rad/s", "rad/s^2")[row]))
    inv = np.linalg.inv(v)
    return inv @ phi @ v, inv @ gamma, c @ v, names


def stack(maps: list[RateMap], rate_hz: float, what: str) -> dict[str, np.ndarray]:
    """Every axis's map together over :math:`v = (r_1 \\ldots r_n, \\omega_1 \\ldots
    \\omega_n)`: ``Phi, Gamma, H, J, E, Ev, PD, PDv`` (block-diagonal), ``ki_dt`` and
    ``pd_limit`` per axis, and ``F, G``, the continuous equivalent of Eq. (2).

    Raises
    ------
    ControllerError
        Where the map has no accurate real logarithm, naming ``what`` (the parameters that
        shape it).
    """
    na, n = len(maps), sum(len(m.names) for m in maps)
    out = {k: np.zeros(s) for k, s in (("Phi", (n, n)), ("Gamma", (n, 2 * na)),
                                       ("H", (na, n)), ("J", (na, 2 * na)),
                                       ("E", (na, n)), ("Ev", (na, 2 * na)),
                                       ("PD", (na, n)), ("PDv", (na, 2 * na)))}
    start = 0
    for i, m in enumerate(maps):
        sl, cols = slice(start, start + len(m.names)), [i, na + i]
        out["Phi"][sl, sl], out["Gamma"][sl][:, cols] = m.Phi, m.Gamma
        out["H"][i, sl], out["J"][i, cols] = m.H[0], m.J[0]
        out["E"][i, sl], out["Ev"][i, cols] = m.E[0], m.Ev[0]
        if m.PD is not None:
            out["PD"][i, sl], out["PDv"][i, cols] = m.PD[0], m.PDv[0]
        start += len(m.names)
    out["ki_dt"] = np.array([m.ki_dt for m in maps])
    out["pd_limit"] = np.array([m.pd_limit for m in maps])
    big = np.eye(n + 2 * na)
    big[:n, :n], big[:n, n:] = out["Phi"], out["Gamma"]
    log = logm(big) * rate_hz if n else np.zeros_like(big)
    if np.iscomplexobj(log) and np.max(np.abs(log.imag)) > 1e-9 * max(1.0, np.max(np.abs(log))):
        raise ControllerError(f"{what} at a {rate_hz:g} Hz rate loop: the filters' sampled map "
                              "has no continuous equivalent")
    log = np.real(log)
    if n and not np.allclose(expm(log / rate_hz), big, rtol=1e-9, atol=1e-9):
        raise ControllerError(f"the rate loop's sampled map at {rate_hz:g} Hz has no accurate "
                              f"continuous equivalent ({what})")
    out["F"], out["G"] = log[:n, :n], log[:n, n:]
    return out
