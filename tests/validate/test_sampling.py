"""The controller's sample both simulators share (:mod:`recoilctl.validate.sampling`): the
reading's noise and delay, the attitude estimator, the law, the clip and the divergence check,
each against a hand computation sample by sample."""

from __future__ import annotations

import math

import numpy as np

from recoilctl.design.laws.pid import planar_pid
from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.validate.sampling import (ATTITUDE_LIMIT, Sampler, clip, limits, reading_time,
                                         within_limits)
from recoilctl.validate.sensing import Draws, Sensing

LO, HI = np.array([-1.0, 0.0]), np.array([1.0, 2.0])
GAIN = np.array([[0.5, 0.0, -2.0], [0.0, 3.0, 1.0]])


def test_the_reading_is_delayed_and_never_before_the_start():
    np.testing.assert_allclose(reading_time(np.array([0.0, 0.004, 0.008, 0.012]), 0.006),
                               [0.0, 0.0, 0.002, 0.006], rtol=0, atol=1e-15)


def test_clip_holds_each_command_to_its_limits_and_flags_each_row():
    command = np.array([[0.3, 1.0], [-4.0, 1.5], [0.2, 7.0]])
    applied, clipped = clip(command, LO, HI)
    np.testing.assert_array_equal(applied, [[0.3, 1.0], [-1.0, 1.5], [0.2, 2.0]])
    np.testing.assert_array_equal(clipped, [False, True, True])


def test_the_sample_is_the_estimator_the_law_and_the_clip_by_hand():
    """Three states, the third an estimated angle with K = 0.3; the law records what it was
    given. Each sample's measurement, estimate, command and clip recomputed by hand."""
    k_gain = 0.3
    sensors = Sensing(sigma=np.array([0.1, 0.1, 0.1]), angles=np.array([2]),
                      gain=np.array([k_gain]), delta_sigma=np.array([0.0, 0.0, 0.01]),
                      initial_sigma=np.array([0.0, 0.0, 0.02]))
    rng = np.random.default_rng(3)
    noise = Draws(rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), rng.normal(size=3))
    seen = []

    def law(t, measured):
        seen.append((t, measured.copy()))
        return GAIN @ measured, np.array([t])

    sampler = Sampler(law, sensors, noise, u_min=LO, u_max=HI, bound=np.full(3, 10.0))
    readings = [np.array([0.2, -0.1, 0.05]), np.array([0.3, 0.4, 0.08]),
                np.array([-0.5, 0.9, 0.02])]
    estimate = None
    for k, (t, r) in enumerate(zip([0.0, 0.004, 0.008], readings)):
        sample = sampler(t, r)
        if k == 0:
            estimate = r[2] + noise.initial[2]
        else:
            prior = estimate + (r[2] - readings[k - 1][2]) + noise.delta[k, 2]
            estimate = prior + k_gain * (r[2] + noise.reading[k, 2] - prior)
        measured = np.array([r[0] + noise.reading[k, 0], r[1] + noise.reading[k, 1],
                             estimate])
        command = GAIN @ measured
        applied = np.array([min(max(command[0], -1.0), 1.0), min(max(command[1], 0.0), 2.0)])
        assert seen[k][0] == t
        np.testing.assert_allclose(seen[k][1], measured, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(sample.command, command, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(sample.applied, applied, rtol=1e-14, atol=1e-15)
        assert bool(sample.clipped) == bool(np.any(applied != command))
        np.testing.assert_array_equal(sample.attitude, [t])
    assert sampler.k == 3


def test_the_limits_bound_the_aim_and_attitude_and_catch_what_is_not_finite():
    model = planar3dof.build()
    op = operating_point(model)
    ctrl = planar_pid(model, op, gains=dict(kp_theta=2.1, kd_theta=0.42, kp_x=0.48,
                                            kd_x=0.51, kp_y=19.6, kd_y=10.5), rate_hz=250.0)
    bound = limits(model, ctrl)
    theta = model.state_index("theta")
    assert bound[theta] == ATTITUDE_LIMIT == math.pi / 2
    assert np.all(np.delete(bound, theta) == np.finfo(float).max)
    rows = np.tile(op.x, (6, 1))
    rows[1, theta] = math.pi / 2  # on the limit: inside
    rows[2, 0] = 1e300  # large but finite, not an angle: inside
    rows[3, theta] = -math.nextafter(math.pi / 2, 2.0)
    rows[4, 0] = np.inf
    rows[5, 1] = np.nan
    np.testing.assert_array_equal(within_limits(rows, bound),
                                  [True, True, True, False, False, False])
    sampler = Sampler(lambda t, m: (m[:0], m[:0]), None, None, u_min=LO, u_max=HI,
                      bound=bound)
    assert sampler.first_outside(rows) == 3
    assert sampler.first_outside(rows[:3]) is None
