"""What the controller measures (:mod:`recoilctl.validate.sensing`): the attitude estimator's
gain against the scalar Kalman recursion, its error against its stationary statistics, and the
raw readings where it is off."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.sensing import draws, measure, sensing

RATE_HZ = 250.0
TILT, GYRO = 2.0e-3, 2.7e-3
"""The campaign's BMI088 figures [rad], [rad/s] (recoilctl.study.spreads)."""


@pytest.fixture(scope="module")
def plant():
    model = planar3dof.build()
    op = operating_point(model)
    sc = Scenario(t_end=1.0, output_dt=0.004, x0=op.x, pulse=None,
                  recoil_input=np.zeros(model.nd),
                  sensor_noise={"theta": TILT, "theta_dot": GYRO, "x": 0.01}, seed=7)
    return model, sc


def test_the_gain_is_the_steady_state_of_the_kalman_recursion(plant):
    model, sc = plant
    sensors = sensing(model, sc, RATE_HZ)
    assert sensors.angles.tolist() == [model.state_index("theta")]
    q = (GYRO * math.sqrt(2 / RATE_HZ) / math.sqrt(RATE_HZ)) ** 2
    r = TILT ** 2
    p = r  # any start: the scalar Riccati recursion converges to the same gain
    for _ in range(20000):
        prior = p + q
        k = prior / (prior + r)
        p = (1 - k) * prior
    assert sensors.gain[0] == pytest.approx(k, rel=1e-9)
    assert sensors.initial_sigma[model.state_index("theta")] == pytest.approx(math.sqrt(p),
                                                                              rel=1e-9)
    assert 0 < k < 0.05  # the tilt corrects the gyro's integral slowly


def test_the_estimate_errs_as_its_stationary_posterior_from_the_first_sample(plant):
    model, sc = plant
    sensors = sensing(model, sc, RATE_HZ)
    i = model.state_index("theta")
    sd = sensors.initial_sigma[i]
    worlds, samples = 400, 250
    errors = np.empty((worlds, samples))
    t = np.arange(samples) / RATE_HZ
    truth = np.zeros((samples, model.nx))
    truth[:, i] = 0.3 * np.sin(2 * np.pi * 1.5 * t)  # the vehicle pitching: the gyro follows
    for w in range(worlds):
        d = draws(sensors, w, samples)
        previous = estimate = None
        for k in range(samples):
            measured, estimate = measure(sensors, truth[k], previous, estimate, d.reading[k],
                                         d.delta[k], d.initial)
            previous = truth[k]
            errors[w, k] = measured[i] - truth[k, i]
    # stationary: the first sample's spread is the last one's, and both are the posterior's
    for k in (0, samples // 2, samples - 1):
        assert np.std(errors[:, k]) == pytest.approx(sd, rel=0.12)
    assert sd < TILT / 5  # the raw tilt reading is far noisier
    # the other states are read with their own noise only
    x = model.state_index("x")
    d = draws(sensors, 0, 3)
    measured, _ = measure(sensors, truth[0], None, None, d.reading[0], d.delta[0], d.initial)
    assert measured[x] == truth[0, x] + d.reading[0, x] and d.reading[0, x] != 0


def test_without_the_filter_or_the_tilt_noise_the_reading_is_raw(plant):
    model, sc = plant
    i = model.state_index("theta")
    raw = sensing(model, dataclasses.replace(sc, attitude_filter=False), RATE_HZ)
    assert len(raw.angles) == 0
    assert not raw.delta_sigma.any() and not raw.initial_sigma.any()
    # the estimated angles of a batch may include a noiseless one: read as it is (K = 1)
    quiet = dataclasses.replace(sc, sensor_noise={"theta_dot": GYRO})
    forced = sensing(model, quiet, RATE_HZ, angles=[i])
    assert forced.gain.tolist() == [1.0]
    d = draws(forced, 1, 2)
    reading = np.full(model.nx, 0.1)
    first, est = measure(forced, reading, None, None, d.reading[0], d.delta[0], d.initial)
    second, _ = measure(forced, reading + 0.01, reading, est, d.reading[1], d.delta[1],
                        d.initial)
    assert first[i] == reading[i] and second[i] == reading[i] + 0.01
    # without gyroscope noise the integration is exact: K = 0, no error
    exact = sensing(model, dataclasses.replace(sc, sensor_noise={"theta": TILT}), RATE_HZ)
    assert exact.gain.tolist() == [0.0] and exact.initial_sigma[i] == 0.0
