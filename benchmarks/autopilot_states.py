"""The autopilot replay benchmark's state sequences in each firmware's frames
(:mod:`recoilctl.benchmarks.bench_autopilot`, its Eq. (1)): the plant's Z-Y-X angles and FLU
body vectors as PX4's FRD-to-NED quaternion, ArduPilot's 3-2-1 angles and FRD vectors, and the
random attitude trajectory with its exact body rates."""

from __future__ import annotations

import numpy as np

SEED = 25
"""The random trajectory's seed."""
RANDOM_RMS = (0.2, 0.2, 0.3)
"""RMS of the random roll, pitch and yaw [rad]."""
RANDOM_BAND_HZ = (0.5, 6.0)
"""Frequencies of the random angles' sines, drawn log-uniform [Hz]; each sine's amplitude is
inversely proportional to its frequency, so that each adds the same rate."""
RANDOM_SINES = 8
RANDOM_RAMP_S = 0.25
"""The random angles fade in over this long from rest (a smoothstep) [s]."""


def plant_quaternion(euler: np.ndarray) -> np.ndarray:
    """The Hamilton quaternion :math:`(w, x, y, z)` of :math:`R_z(\\psi) R_y(\\theta)
    R_x(\\phi)` (``euler`` = roll, pitch, yaw [rad])."""
    c, s = np.cos(np.asarray(euler, float) / 2), np.sin(np.asarray(euler, float) / 2)
    return np.array([c[0] * c[1] * c[2] + s[0] * s[1] * s[2],
                     s[0] * c[1] * c[2] - c[0] * s[1] * s[2],
                     c[0] * s[1] * c[2] + s[0] * c[1] * s[2],
                     c[0] * c[1] * s[2] - s[0] * s[1] * c[2]])


def frd_quaternion(euler: np.ndarray) -> np.ndarray:
    """PX4's attitude, FRD body to NED earth, of the plant's Z-Y-X angles [rad], Eq. (1)."""
    return plant_quaternion(euler) * np.array([1.0, 1.0, -1.0, -1.0])


def ned_euler(euler: np.ndarray) -> np.ndarray:
    """ArduPilot's 3-2-1 Euler angles [rad] of the plant's Z-Y-X angles, Eq. (1)."""
    return np.asarray(euler, float) * np.array([1.0, -1.0, -1.0])


def frd(vector: np.ndarray) -> np.ndarray:
    """A body vector (or the rows of an ``(n, 3)`` array) from FLU to FRD axes, :math:`T v`."""
    return np.asarray(vector, float) * np.array([1.0, -1.0, -1.0])


def _smoothstep(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:math:`3 s^2 - 2 s^3` of :math:`s = t / T` clipped to [0, 1], and its time derivative."""
    s = np.clip(t / RANDOM_RAMP_S, 0.0, 1.0)
    inside = (t > 0.0) & (t < RANDOM_RAMP_S)
    return 3 * s**2 - 2 * s**3, np.where(inside, 6 * s * (1 - s) / RANDOM_RAMP_S, 0.0)


def random_attitude(t: np.ndarray, *, seed: int = SEED,
                    rms: tuple[float, float, float] = RANDOM_RMS
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Random Z-Y-X angles and their body rates at the times ``t`` [s].

    Each angle is :math:`\\eta(t) = w(t) \\sum_j a_j \\sin(2\\pi f_j t + \\varphi_j)` over
    :data:`RANDOM_SINES` sines (:data:`RANDOM_BAND_HZ`, :math:`a_j \\propto 1/f_j` scaled to the
    axis's ``rms`` [rad]) and :math:`w` the smoothstep of :data:`RANDOM_RAMP_S` (zero before
    :math:`t = 0`); the body rates are the exact kinematics of the Euler rates,

    .. math::
        \\omega = \\begin{pmatrix} \\dot\\phi - \\sin\\theta\\,\\dot\\psi \\\\
        \\cos\\phi\\,\\dot\\theta + \\sin\\phi\\cos\\theta\\,\\dot\\psi \\\\
        -\\sin\\phi\\,\\dot\\theta + \\cos\\phi\\cos\\theta\\,\\dot\\psi \\end{pmatrix}

    Returns
    -------
    tuple of numpy.ndarray
        ``(N, 3)`` angles [rad] and ``(N, 3)`` body rates (FLU) [rad/s].
    """
    rng = np.random.default_rng(seed)
    low, high = np.log(RANDOM_BAND_HZ)
    omega = 2 * np.pi * np.exp(rng.uniform(low, high, (3, RANDOM_SINES)))
    phase = rng.uniform(0.0, 2 * np.pi, (3, RANDOM_SINES))
    a = 1.0 / omega
    a *= np.asarray(rms)[:, None] / np.sqrt(0.5 * np.sum(a**2, axis=1, keepdims=True))
    arg = omega[:, :, None] * np.asarray(t, float)[None, None, :] + phase[:, :, None]
    sines = np.sum(a[:, :, None] * np.sin(arg), axis=1)
    rates = np.sum((a * omega)[:, :, None] * np.cos(arg), axis=1)
    w, w_dot = _smoothstep(np.asarray(t, float))
    eta, eta_dot = w * sines, w_dot * sines + w * rates
    phi, theta = eta[0], eta[1]
    body = np.array([eta_dot[0] - np.sin(theta) * eta_dot[2],
                     np.cos(phi) * eta_dot[1] + np.sin(phi) * np.cos(theta) * eta_dot[2],
                     -np.sin(phi) * eta_dot[1] + np.cos(phi) * np.cos(theta) * eta_dot[2]])
    return eta.T, body.T
