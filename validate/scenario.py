"""A simulation scenario: span, initial state, shots and the recoil they deliver."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from recoilctl.ocp.recoil.pulse import Pulse


@dataclass(frozen=True)
class ShotEvent:
    """One shot: when it was commanded and when its recoil pulse actually started.

    Parameters
    ----------
    index : int
        Shot number, from 0.
    commanded : float
        Commanded trigger time [s] (what a feed-forward controller knows).
    fired : float
        Start of the recoil pulse [s], ``commanded`` plus the trigger delay.
    duration : float
        Pulse duration [s].
    impulse : float
        Pulse impulse [N*s].
    """

    index: int
    commanded: float
    fired: float
    duration: float
    impulse: float

    @property
    def end(self) -> float:
        """End of the recoil pulse [s]."""
        return self.fired + self.duration


@dataclass(frozen=True)
class Scenario:
    """What to simulate.

    Parameters
    ----------
    t_end : float
        End time [s].
    output_dt : float
        Output sample spacing [s].
    x0 : numpy.ndarray
        Initial plant state (full vector, actuator states included).
    pulse : Pulse or None
        Recoil force–time pulse of every shot [N over s]; None when nothing fires.
    recoil_input : numpy.ndarray
        Disturbance vector per newton of recoil, :math:`d(t) = b\\,R(t)`
        (:func:`recoilctl.ocp.recoil.mount.recoil_input`).
    shots : tuple of float
        Commanded shot times [s].
    trigger_jitter : float
        Each pulse starts a seeded uniform random delay in ``[0, trigger_jitter]`` after its
        commanded time [s] (a servo-pulled trigger is late by a variable amount).
    trigger_latency : float
        A fixed delay of every pulse after its commanded time [s], before the jitter (the
        dead time of the trigger's servo or solenoid).
    sensor_noise : Mapping[str, float]
        Standard deviation of additive Gaussian measurement noise by state name [state unit];
        an angle's is its raw tilt reading's, which the attitude estimator fuses with the
        gyroscope (:mod:`recoilctl.validate.sensing`).
    attitude_filter : bool
        Whether the controller sees the noisy angles through the flight controller's attitude
        estimator (default) or raw.
    sensor_delay : float
        Age of the measurement the controller sees [s].
    seed : int
        Seed of every random draw (jitter, noise).
    """

    t_end: float
    output_dt: float
    x0: np.ndarray
    pulse: Pulse | None
    recoil_input: np.ndarray
    shots: tuple[float, ...] = ()
    trigger_jitter: float = 0.0
    trigger_latency: float = 0.0
    sensor_noise: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    attitude_filter: bool = True
    sensor_delay: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("t_end", "output_dt"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 s (got {getattr(self, name)!r})")
        for name in ("trigger_jitter", "trigger_latency", "sensor_delay"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0 s (got {getattr(self, name)!r})")
        if any(not 0.0 <= t <= self.t_end for t in self.shots):
            raise ValueError(f"shot times must lie in [0, t_end = {self.t_end:g} s]")
        if self.shots and self.pulse is None:
            raise ValueError("shots need the launcher's recoil pulse")

    def shot_events(self) -> tuple[ShotEvent, ...]:
        """The shots with their trigger delays (the latency plus the seeded jitter)."""
        rng = np.random.default_rng([self.seed, 1])
        delays = rng.uniform(0.0, self.trigger_jitter, len(self.shots))
        events = tuple(ShotEvent(i, t, t + self.trigger_latency + float(dly),
                                 self.pulse.duration, self.pulse.impulse)
                       for i, (t, dly) in enumerate(zip(self.shots, delays)))
        for a, b in zip(events, events[1:]):
            if b.fired < a.end:
                raise ValueError(f"shots {a.index} and {b.index} overlap: the pulse lasts "
                                 f"{a.duration:g} s")
        return events
