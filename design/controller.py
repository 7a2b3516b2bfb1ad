"""The one controller interface every design answers.

A controller is sampled: at :math:`t_k = k / f_s` it is called with the measured state and
returns the command, which the plant holds until :math:`t_{k+1}`. Internal states (integrators,
previous commands) are explicit (:attr:`Controller.internal`) and :meth:`Controller.reset`
returns them to their initial values.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import casadi as ca
import numpy as np

from recoilctl.design.gains import GainTable
from recoilctl.ocp.plants.signals import Signal


ALLCLOSE_RTOL, ALLCLOSE_ATOL = 1e-5, 1e-8
"""When a command counts as clipped for anti-windup: ``numpy.allclose``'s default band."""


class ControllerError(ValueError):
    """A controller cannot be built for this plant with these settings."""


def sampled_law(law: ca.Function, attitude: ca.Function, *, rate_hz: float, u_min: np.ndarray,
                u_max: np.ndarray, saturate: bool, anti_windup: bool = False) -> ca.Function:
    r"""One sample of a closed-form design, ``(x, z) -> (u, z_next, attitude)``.

    .. math::
        (u_{raw}, \dot z) = k(x, z),\quad
        u = \operatorname{clip}(u_{raw}, u_\min, u_\max)\ \text{(if saturating)},\quad
        z^+ = \begin{cases} z & \text{anti-windup and } u \ne u_{raw} \\
                             z + \dot z / f_s & \text{otherwise} \end{cases}

    (:math:`u \ne u_{raw}` beyond ``numpy.allclose``'s band), and the attitude the design asks
    of its inner loop. Every closed-form design steps through this one function, in Python
    (:meth:`Controller.step`) and in the batch simulator alike.

    Parameters
    ----------
    law : casadi.Function
        ``(x, z) -> (u, z_dot)``.
    attitude : casadi.Function
        ``(x, z) -> attitude command`` [rad].
    rate_hz : float
        Sample rate [Hz].
    u_min, u_max : numpy.ndarray
        Command bounds [control units].
    saturate, anti_windup : bool
        Clip the command; hold the integrators while it is clipped.
    """
    x = ca.SX.sym("x", law.size1_in(0))
    z = ca.SX.sym("z", law.size1_in(1))
    u_raw, z_dot = law(x, z)
    u = ca.fmin(ca.fmax(u_raw, ca.DM(u_min)), ca.DM(u_max)) if saturate else u_raw
    z_next = z + z_dot / rate_hz
    if anti_windup and saturate:
        off = ca.fabs(u - u_raw) > ALLCLOSE_ATOL + ALLCLOSE_RTOL * ca.fabs(u_raw)
        z_next = ca.if_else(ca.sum1(off) > 0, z, z_next)
    return ca.Function("sampled", [x, z], [u, z_next, attitude(x, z)], ["x", "z"],
                       ["u", "z_next", "attitude"])


class Controller(ABC):
    """Base of every design: sample rate, signals, explicit resettable internal state.

    Parameters
    ----------
    kind : str
        Design name (``"pid"``, ``"pd"``, ``"lqr"``, ...).
    rate_hz : float
        Sample rate [Hz], > 0.
    states : tuple of Signal
        Plant states the controller measures, in the order of ``x`` in :meth:`__call__`.
    controls : tuple of Signal
        Commands it returns.
    internal_states : tuple of Signal
        Its own states.
    law : casadi.Function, optional
        The design's closed-form continuous law ``(x, z) -> (u, z_dot)``, when it has one
        (:attr:`law`).
    attitude_states : tuple of str, optional
        The attitude states the design aims (:attr:`attitude_states`); default the Euler
        angles among ``states``.
    """

    def __init__(self, *, kind: str, rate_hz: float, states: tuple[Signal, ...],
                 controls: tuple[Signal, ...], internal_states: tuple[Signal, ...] = (),
                 law: ca.Function | None = None,
                 attitude_states: tuple[str, ...] | None = None):
        if not (isinstance(rate_hz, (int, float)) and np.isfinite(rate_hz) and rate_hz > 0):
            raise ControllerError(f"rate_hz must be a positive number (got {rate_hz!r})")
        self._kind = kind
        self._rate_hz = float(rate_hz)
        self._states = states
        self._controls = controls
        self._internal_states = internal_states
        self._law = law
        self._attitude_states = attitude_states if attitude_states is not None else tuple(
            n for n in ("phi", "theta", "psi") if n in [s.name for s in states])
        self._z = self.initial_internal()

    @property
    def kind(self) -> str:
        """Design name."""
        return self._kind

    @property
    def rate_hz(self) -> float:
        """Sample rate [Hz]."""
        return self._rate_hz

    @property
    def states(self) -> tuple[Signal, ...]:
        """Measured plant states, in call order."""
        return self._states

    @property
    def controls(self) -> tuple[Signal, ...]:
        """Returned commands."""
        return self._controls

    @property
    def internal_states(self) -> tuple[Signal, ...]:
        """Names and units of the internal state."""
        return self._internal_states

    @property
    def law(self) -> ca.Function | None:
        """The closed-form law ``(x, z) -> (u, z_dot)`` (CasADi), or None.

        Designs with a law (PID, PD, state feedback) are linearised in closed loop through it
        (:func:`recoilctl.linearize.linearize`) and checked for stability before they are
        simulated; a design whose command comes from an online optimisation (the MPC) has
        none and is judged by simulation alone.
        """
        return self._law

    @property
    def internal(self) -> np.ndarray:
        """Current internal state (a copy)."""
        return self._z.copy()

    @property
    def attitude_states(self) -> tuple[str, ...]:
        """Names of the attitude states the design aims (``theta``; ``phi, theta, psi``)."""
        return self._attitude_states

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Attitude the design asks of its inner loop at state ``(x, z)`` [rad].

        By default the measured attitude's setpoint, i.e. the aim; cascaded designs override
        it with the attitude their outer (position) loop commands.
        """
        return np.zeros(len(self.attitude_states))

    def initial_internal(self) -> np.ndarray:
        """Internal state after :meth:`reset`."""
        return np.zeros(len(self._internal_states))

    def reset(self) -> None:
        """Return the internal state to :meth:`initial_internal`."""
        self._z = self.initial_internal()

    def sampled(self) -> ca.Function | None:
        """One sample as a CasADi function ``(x, z) -> (u, z_next, attitude)``
        (:func:`sampled_law`) for designs whose step is closed-form, which lets the batch
        simulator step many of them at once; None for a design that solves online (MPC).
        """
        return None

    def stats(self) -> dict[str, float | int]:
        """Run statistics since the last reset (an MPC's solve times and fallbacks); none here."""
        return {}

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Command for the sample at time ``t`` [s] from the measured state ``x``."""
        u, self._z = self.step(t, np.asarray(x, dtype=float), self._z)
        return u

    @abstractmethod
    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pure sample update: command and next internal state from ``(t, x, z)``."""

    @abstractmethod
    def gain_table(self) -> GainTable:
        """Gains as plain named data with units."""
