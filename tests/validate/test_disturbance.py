"""The recoil disturbance (:mod:`recoilctl.validate.disturbance`): each pulse's closed form on
its closed support, its last instant included, and both simulators recording the same."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recoilctl.study.build import build_controller, build_plant, build_scenario
from recoilctl.ocp.recoil.pulse import pulse, pulse_from_samples
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study
from recoilctl.validate.batch import World, simulate_batch
from recoilctl.validate.disturbance import recoil
from recoilctl.validate.scenario import ShotEvent
from recoilctl.validate.simulate import simulate

B = np.array([0.5, -2.0, 0.1])


def event(fired: float, p) -> ShotEvent:
    return ShotEvent(0, fired, fired, p.duration, p.impulse)


@pytest.mark.parametrize("shape", ["parabola", "rectangle", "half-sine"])
def test_an_analytic_pulse_is_its_closed_form_on_its_closed_support(shape):
    """0.3 + 0.0005 - 0.3 rounds to more than 0.0005: the last instant is decided against
    t_f + T, not by the rounded age of the pulse."""
    p = pulse(shape, impulse=0.6, duration=0.0005)
    fired = 0.3
    assert (fired + p.duration) - fired > p.duration
    t = np.array([0.2999, fired, fired + 0.0001, fired + 0.00025, fired + p.duration, 0.3006])
    tau = np.array([0.0, 0.0, 0.2, 0.5, 1.0, 0.0])
    peak = {"parabola": 1.5, "rectangle": 1.0, "half-sine": np.pi / 2}[shape] * 0.6 / 0.0005
    unit = {"parabola": 4 * tau * (1 - tau), "rectangle": np.ones_like(tau),
            "half-sine": np.sin(np.pi * tau)}[shape]
    on = np.array([0, 1, 1, 1, 1, 0], dtype=bool)
    expected = np.where(on, peak * unit, 0.0)[:, None] * B
    np.testing.assert_allclose(recoil(p, (event(fired, p),), B, t), expected, rtol=1e-12,
                               atol=1e-9)


def test_a_table_pulse_ends_on_its_last_force_and_shots_add():
    p = pulse_from_samples([0.0, 0.0002, 0.0005], [0.0, 2000.0, 1000.0])
    first, second = event(0.3, p), event(0.3005, p)  # the second starts where the first ends
    t = np.array([0.3, 0.3001, 0.3004, 0.3005, 0.3007, 0.301, 0.3011])
    # by hand: linear between the knots; 0.3005 is the first's end (1000 N) and the
    # second's start (0 N); 0.3007 is the second's first knot; 0.301 its end
    force = np.array([0.0, 1000.0, 2000.0 - 1000.0 * 2 / 3, 1000.0, 2000.0, 1000.0, 0.0])
    np.testing.assert_allclose(recoil(p, (first, second), B, t), force[:, None] * B,
                               rtol=1e-9, atol=1e-9)


def test_no_pulse_is_no_disturbance():
    np.testing.assert_array_equal(recoil(None, (), B, np.linspace(0, 1, 5)), np.zeros((5, 3)))


def test_both_simulators_record_the_pulse_at_its_last_instant():
    """A rectangle pulse from 0.5 s to 0.501 s, output every ms: its last instant is an output
    of both simulators (0.501 - 0.5 rounds above 0.001) and carries I/T in both."""
    study = load_study(None, ("scenario.t_end=0.6", "scenario.shots=[0.5]"))
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    p = pulse("rectangle", impulse=0.8, duration=0.001)
    sc = dataclasses.replace(build_scenario(study, model, op), pulse=p, trigger_jitter=0.0,
                             trigger_latency=0.0, output_dt=0.001, sensor_noise={})
    b = np.asarray(sc.recoil_input, dtype=float)
    ref = simulate(model, ctrl, sc)
    (fast,) = simulate_batch(model, ctrl, [World(p=model.p, scenario=sc)])
    np.testing.assert_array_equal(fast.t, ref.t)
    on = (ref.t >= 0.5 - 1e-9) & (ref.t <= 0.501 + 1e-9)
    assert ref.t[on].tolist() == [0.5, 0.501]
    expected = np.where(on, 0.8 / 0.001, 0.0)[:, None] * b
    np.testing.assert_allclose(ref.d, expected, rtol=1e-12, atol=0)
    np.testing.assert_allclose(fast.d, expected, rtol=1e-12, atol=0)
