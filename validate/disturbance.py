"""The recoil disturbance both simulators apply and record: one pulse's force at an age, and
the disturbance inputs of every shot.

A shot's pulse :math:`F` (:class:`~recoilctl.ocp.recoil.pulse.Pulse`, defined on :math:`[0, T]`)
started at :math:`t_f` pushes with

.. math::
    R(t) = F\\bigl(\\operatorname{clip}(t - t_f, 0, T)\\bigr)\\quad\\text{on its support}
    \\quad t_f \\le t \\le t_f + T,

the support closed at both ends, as the pulse's own, and decided in absolute time against
the instant :math:`t_f + T` (:attr:`ShotEvent.end <recoilctl.validate.scenario.ShotEvent.end>`)
where both integrators cut the pulse; the clipped age gives that instant :math:`F(T)` however
:math:`t - t_f` rounds (:math:`0.501 - 0.5 > 0.001` in floating point). The batch simulator
compiles one shape for worlds of different pulses: it evaluates :math:`F` as the shape of unit
impulse and duration :math:`u` (:meth:`Pulse.unit <recoilctl.ocp.recoil.pulse.Pulse.unit>`) at the
age :math:`(t - t_f)/T`, scaled by :math:`I/T` (:meth:`Pulse.scaled
<recoilctl.ocp.recoil.pulse.Pulse.scaled>`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.validate.scenario import ShotEvent

Shape = tuple[str, tuple[float, ...], tuple[float, ...]]
"""A pulse's shape alone (:meth:`Pulse.unit <recoilctl.ocp.recoil.pulse.Pulse.unit>`)."""


def unit_pulse(shape: Shape) -> Pulse:
    """The pulse of ``shape`` with unit impulse [N*s] on a unit duration [s]."""
    return Pulse(shape[0], 1.0, 1.0, shape[1], shape[2])


def force(pulse: Pulse, age: Any) -> Any:
    """The force [N] of ``pulse`` at ``age`` [s] since it started, the age held to
    ``[0, duration]`` (module docstring): numeric (a number or an array) or symbolic (CasADi).

    The integrators of both simulators evaluate it only on the segments their pulse cuts
    bound; :func:`recoil` masks it with the support.
    """
    if isinstance(age, (ca.SX, ca.MX)):
        return pulse.casadi_force(ca.fmin(ca.fmax(age, 0), pulse.duration))
    return pulse.force(np.clip(age, 0.0, pulse.duration))


def recoil(pulse: Pulse | None, events: tuple[ShotEvent, ...], b: np.ndarray,
           t: np.ndarray) -> np.ndarray:
    """The recoil disturbance inputs :math:`d = b\\,\\sum_i R_i(t)` at ``t`` [s], each pulse
    on its closed support :math:`t_{f,i} \\le t \\le t_{f,i} + T` (module docstring),
    ``(len(t), nd)``.

    Parameters
    ----------
    pulse : Pulse or None
        Every shot's pulse; None when nothing fires.
    events : tuple of ShotEvent
        The shots, each with its pulse's start [s].
    b : numpy.ndarray
        Disturbance inputs per newton of recoil, ``(nd,)``.
    t : numpy.ndarray
        Times [s], ``(N,)``.
    """
    total = np.zeros(len(t))
    for ev in events:
        inside = (ev.fired <= t) & (t <= ev.end)
        total[inside] += force(pulse, t[inside] - ev.fired)
    return total[:, None] * np.asarray(b, dtype=float)
