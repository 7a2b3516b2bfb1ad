"""The flight controller's sample, one definition for the CVODES and the batch simulators.

At :math:`t_k` the controller reads the true state at :math:`\\max(t_k - \\delta, 0)` (the
sensor delay; :func:`reading_time`) with the world's seeded noise, the angles through the
attitude estimator (:func:`recoilctl.validate.sensing.measure`), asks its law for a command
and the plant gets it clipped to the actuators' limits (:func:`clip`). A state that stops
being finite, or an aim or attitude angle past :data:`ATTITUDE_LIMIT`, is a divergence
(:func:`within_limits`). :class:`Sampler` strings these together; each simulator only finds
the reading on its own time grid and integrates the plant.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import casadi as ca
import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.validate.sensing import Draws, Sensing, measure

ATTITUDE_LIMIT = np.pi / 2
"""An aim or attitude angle past this [rad] is a divergence."""

Law = Callable[[float, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""A controller's sample ``(t [s], measured (..., nx)) -> (command (..., nu), attitude command
(..., n_attitude) [rad])``; it keeps its own internal state."""


def reading_time(t: Any, delay: float) -> Any:
    """When the reading the controller sees at ``t`` [s] was taken, :math:`\\max(t - \\delta,
    0)` [s] (before the start the state is the initial one)."""
    return np.maximum(t - delay, 0.0)


def clip(command: Any, u_min: np.ndarray, u_max: np.ndarray) -> tuple[Any, Any]:
    """The command clipped to ``[u_min, u_max]`` and whether any entry was, numeric
    ``(..., nu)`` (the flag per leading index) or a CasADi SX column."""
    if isinstance(command, ca.SX):
        applied = ca.fmin(ca.fmax(command, ca.DM(u_min)), ca.DM(u_max))
        return applied, ca.sum1(applied != command) > 0
    applied = np.minimum(np.maximum(command, u_min), u_max)
    return applied, (applied != command).any(axis=-1)


def limits(model: PlantModel, controller: Controller) -> np.ndarray:
    """The largest magnitude each state may reach [state unit], ``(nx,)``:
    :data:`ATTITUDE_LIMIT` for the aim and attitude states, the largest finite float for the
    others (so that only a non-finite value passes it)."""
    bound = np.full(model.nx, np.finfo(float).max)
    bound[[model.state_index(a) for a in model.aim + controller.attitude_states]] = \
        ATTITUDE_LIMIT
    return bound


def within_limits(x: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """Per state row of ``x`` ``(..., nx)``: every state within ``bound`` (:func:`limits`),
    so finite and no aim or attitude angle past :data:`ATTITUDE_LIMIT`."""
    return (np.abs(x) <= bound).all(axis=-1)


def design_law(controller: Controller) -> Law:
    """``controller``'s own step as a :data:`Law`: the attitude it asks of its inner loop
    (from its internal state before the step), then the step."""
    def law(t: float, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        attitude = controller.attitude_command(measured, controller.internal)
        return np.asarray(controller(t, measured), dtype=float), attitude
    return law


class Sample(NamedTuple):
    """One sample's result: what the law asked, what the plant gets, whether it was clipped
    and the attitude command [rad]."""

    command: np.ndarray
    applied: np.ndarray
    clipped: Any
    attitude: np.ndarray


class Sampler:
    """The controller's side of the sampled loop, one sample per call (module docstring).

    Parameters
    ----------
    law : Law
        The controller's sample.
    sensors : Sensing
        The sensors (:func:`recoilctl.validate.sensing.sensing`).
    noise : Draws
        Their noise, one row per sample (stacked ``(samples, worlds, nx)`` for worlds stepped
        together).
    u_min, u_max : numpy.ndarray
        The actuators' limits [control units].
    bound : numpy.ndarray
        The states' limits (:func:`limits`), ``(nx,)``.
    """

    def __init__(self, law: Law, sensors: Sensing, noise: Draws, *, u_min: np.ndarray,
                 u_max: np.ndarray, bound: np.ndarray):
        self.law, self.sensors, self.noise, self.bound = law, sensors, noise, bound
        self.u_min = np.asarray(u_min, dtype=float)
        self.u_max = np.asarray(u_max, dtype=float)
        self.k = 0
        self.previous: np.ndarray | None = None
        self.estimate: np.ndarray | None = None

    def __call__(self, t: float, reading: np.ndarray) -> Sample:
        """Sample :attr:`k` at ``t`` [s] from ``reading``, the true state at
        :func:`reading_time` ``(..., nx)``."""
        k = self.k
        measured, self.estimate = measure(self.sensors, reading, self.previous, self.estimate,
                                          self.noise.reading[k], self.noise.delta[k],
                                          self.noise.initial)
        self.k, self.previous = k + 1, reading.copy()
        command, attitude = self.law(t, measured)
        applied, clipped = clip(command, self.u_min, self.u_max)
        return Sample(command, applied, clipped, attitude)

    def resume(self, k: int, *, previous: np.ndarray, estimate: np.ndarray) -> None:
        """Continue at sample ``k`` after samples stepped elsewhere (the batch simulator's
        compiled rollout), which read ``previous`` last and estimated ``estimate``."""
        self.k, self.previous, self.estimate = k, previous, estimate

    def first_outside(self, x: np.ndarray) -> int | None:
        """The first row of ``x`` ``(N, nx)`` outside the limits (:func:`within_limits`), or
        None."""
        inside = within_limits(x, self.bound)
        return None if inside.all() else int(np.argmin(inside))
