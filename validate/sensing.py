"""What the controller measures: the state at :math:`t_k - \\delta` (the sensor delay) plus the
world's seeded noise, the attitude angles through the flight controller's attitude estimator.

A flight controller does not fly on the accelerometer's tilt: its estimator propagates the
attitude with the gyroscope's delta angles (integrated at the IMU's own kilohertz rate, so
exact up to their noise) and corrects it towards the noisy tilt reading. Per noisy angle
state :math:`\\theta` the estimate is the complementary filter

.. math::
    \\hat\\theta_k^- = \\hat\\theta_{k-1} + (\\theta_k - \\theta_{k-1}) + n^\\Delta_k,\\qquad
    \\hat\\theta_k = \\hat\\theta_k^- + K\\,(\\theta_k + n_k - \\hat\\theta_k^-)

with the tilt noise :math:`n_k \\sim N(0, r)`, :math:`r = \\sigma_\\theta^2` (the angle's
``sensor_noise``) and the delta-angle noise :math:`n^\\Delta_k \\sim N(0, q)`: the gyroscope's
rate noise :math:`\\sigma_\\omega` (the largest ``sensor_noise`` of the rate states, an RMS
over the loop's Nyquist band :math:`f_s / 2`) integrated over a sample,
:math:`\\sqrt q = \\sigma_\\omega \\sqrt{2 / f_s}\\,\\sqrt{1 / f_s}`. :math:`K` is the
steady-state Kalman gain of that random walk,

.. math::
    P^- = \\tfrac12\\left(q + \\sqrt{q^2 + 4 q r}\\right),\\qquad K = \\frac{P^-}{P^- + r},

and the estimator has been running long before the scenario starts: its first error is drawn
from the stationary posterior :math:`N(0, (1 - K) P^-)`. Without tilt noise :math:`K = 1`
(the reading itself); without gyroscope noise :math:`K = 0` (exact integration). Every other
state is read with its own noise. ``Scenario.attitude_filter = False`` feeds the raw noisy
angles instead.

Draws: the readings' noise ``standard_normal((samples, nx))`` from ``default_rng([seed, 2])``,
then the estimator's delta-angle noise per sample and its first error from
``default_rng([seed, 3])``; both simulators take them from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from recoilctl.ocp.plants.model import PlantModel
from recoilctl.validate.scenario import Scenario


@dataclass(frozen=True)
class Sensing:
    """A world's sensors (module docstring).

    Parameters
    ----------
    sigma : numpy.ndarray
        Noise standard deviation of each state's reading [state unit], ``(nx,)``.
    angles : numpy.ndarray
        Indices of the estimated angle states.
    gain : numpy.ndarray
        :math:`K` per estimated angle (1: the reading itself), ``(..., n_angles)``.
    delta_sigma, initial_sigma : numpy.ndarray
        Per state, :math:`\\sqrt q` and the stationary error's standard deviation [rad] (0
        but at the estimated angles), ``(nx,)``.
    """

    sigma: np.ndarray
    angles: np.ndarray
    gain: np.ndarray
    delta_sigma: np.ndarray
    initial_sigma: np.ndarray

    @cached_property
    def raw(self) -> bool:
        """Whether an estimated angle is read as it is (:math:`K = 1`)."""
        return bool(np.any(self.gain == 1.0))


def noisy_angles(model: PlantModel, scenario: Scenario) -> list[int]:
    """The angle states (unit ``rad``) with reading noise, when the estimator is on."""
    if not scenario.attitude_filter:
        return []
    return [i for i, s in enumerate(model.states)
            if s.unit == "rad" and scenario.sensor_noise.get(s.name, 0.0) > 0]


def sensing(model: PlantModel, scenario: Scenario, rate_hz: float,
            angles: list[int] | None = None) -> Sensing:
    """The sensors of ``scenario`` for a loop at ``rate_hz`` [Hz] (module docstring).

    ``angles`` (default :func:`noisy_angles`) may name more angles: one without noise, or
    with the estimator off, gets :math:`K = 1` and so is read as it is.
    """
    sigma = np.array([float(scenario.sensor_noise.get(s.name, 0.0)) for s in model.states])
    own = noisy_angles(model, scenario)
    angles = own if angles is None else angles
    gyro = max((sigma[i] for i, s in enumerate(model.states) if s.unit == "rad/s"),
               default=0.0)
    q = (gyro * math.sqrt(2.0 / rate_hz) * math.sqrt(1.0 / rate_hz)) ** 2
    gain, delta, initial = np.ones(len(angles)), np.zeros(model.nx), np.zeros(model.nx)
    for j, i in enumerate(angles):
        if i in own:
            r = sigma[i] ** 2
            prior = (q + math.sqrt(q * q + 4.0 * q * r)) / 2.0
            gain[j] = prior / (prior + r)
            delta[i], initial[i] = math.sqrt(q), math.sqrt((1.0 - gain[j]) * prior)
    return Sensing(sigma=sigma, angles=np.array(angles, dtype=int), gain=gain,
                   delta_sigma=delta, initial_sigma=initial)


@dataclass(frozen=True)
class Draws:
    """A world's noise for ``samples`` controller samples (module docstring).

    Parameters
    ----------
    reading : numpy.ndarray
        ``(samples, nx)``, added to every reading.
    delta : numpy.ndarray
        ``(samples, nx)``, the delta angles' noise (0 but at the estimated angles).
    initial : numpy.ndarray
        ``(nx,)``, the estimate's error before the first sample.
    """

    reading: np.ndarray
    delta: np.ndarray
    initial: np.ndarray


def draws(sensors: Sensing, seed: int, samples: int) -> Draws:
    """The seeded noise of a world; nothing is drawn for what has no noise, and what is drawn
    does not depend on which angles are estimated."""
    nx = len(sensors.sigma)
    reading = (sensors.sigma * np.random.default_rng([seed, 2]).standard_normal((samples, nx))
               if sensors.sigma.any() else np.zeros((samples, nx)))
    if not sensors.delta_sigma.any() and not sensors.initial_sigma.any():
        return Draws(reading, np.zeros((samples, nx)), np.zeros(nx))
    rng = np.random.default_rng([seed, 3])
    delta = sensors.delta_sigma * rng.standard_normal((samples, nx))
    return Draws(reading, delta, sensors.initial_sigma * rng.standard_normal(nx))


def corrected(estimate: Any, turned: Any, delta: Any, tilt: Any, gain: Any) -> Any:
    """The estimator's update :math:`\\hat\\theta_k` (module docstring) from the last
    estimate, the true turn :math:`\\theta_k - \\theta_{k-1}`, the delta-angle noise and the
    noisy tilt reading [rad]: numeric, or symbolic in CasADi (the batch simulator's compiled
    rollout), with the same operations in the same order."""
    prior = estimate + turned + delta
    return prior + gain * (tilt - prior)


def measure(sensors: Sensing, reading: np.ndarray, previous: np.ndarray | None,
            estimate: np.ndarray | None, noise: np.ndarray, delta: np.ndarray,
            initial: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One sample's measurement and the estimator's new angles.

    Parameters
    ----------
    reading, previous : numpy.ndarray
        The true state read now and at the last sample (``None`` at the first), ``(..., nx)``.
    estimate : numpy.ndarray or None
        The last estimate of the angles, ``(..., n_angles)`` (``None`` at the first sample).
    noise, delta, initial : numpy.ndarray
        This sample's rows of :class:`Draws`, ``(..., nx)`` (``initial`` is used at the first
        sample).

    Returns
    -------
    measured, estimate
        What the controller sees, ``(..., nx)``, and the angles' estimate.
    """
    measured = reading + noise  # a new array: the angles are written into it
    a = sensors.angles
    if not len(a):
        return measured, measured[..., :0]
    at = a if reading.ndim == 1 else (Ellipsis, a)  # plain indexing is the fast one
    if previous is None:
        estimate = reading[at] + initial[at]
    else:
        estimate = corrected(estimate, reading[at] - previous[at], delta[at], measured[at],
                             sensors.gain)
    if sensors.raw:  # read as it is, exactly
        estimate = np.where(sensors.gain == 1.0, measured[at], estimate)
    measured[at] = estimate
    return measured, estimate
