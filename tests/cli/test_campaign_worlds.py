"""Every drawn world of a campaign against an independent computation: each key's value from
its documented stream and distribution (numpy, here), the world built from it (the true
plant's parameters, the pulse's impulse and support, the shots' latency and jitter, the
sensors' noise), the world the batch simulator flies (its trim, and its velocity jump at every
output step against the drawn pulse's closed-form impulse), and every distribution kind
against its closed-form mean, variance and support."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import sys

import numpy as np
import pytest
from scipy import integrate
from scipy.special import ndtr, ndtri

from recoilctl import campaign
from recoilctl.ocp.plants.params import flatten
from recoilctl.ocp.recoil.pulse import pulse_from_samples
from recoilctl.study import load_study
from recoilctl.study.distributions import draw, parse, sample_rng
from recoilctl.validate.sensing import draws, sensing

SEED = 7
SHOTS = (0.3, 0.6)
JITTER = (0.0005, 0.0015)
STUDY = ("scenario.t_end=0.8", f"scenario.shots={list(SHOTS)}", f"campaign.seed={SEED}",
         "scenario.output_dt=0.0002",
         f'campaign."scenario.trigger_jitter"={{uniform={list(JITTER)}}}')
SAMPLES = range(12)
# The default study's values (recoilctl/study: the iris-class planar vehicle, the thesis's
# .32 ACP round 5 cm off the centre of mass) and the BMI088's noise at a 250 Hz loop.
NOMINAL = {"plant.params.m": 2.18, "plant.params.I": 0.0331, "plant.params.tau_motor": 0.02,
           "launcher.offset": 0.05}
GYRO_RMS = math.radians(0.014) * math.sqrt(125.0)  # [rad/s]
TILT_RMS = 175e-6 * math.sqrt(125.0)  # [rad]


def stream(sample: int, key: str) -> np.random.Generator:
    """The key's stream as the distributions module documents it, built here."""
    words = np.frombuffer(hashlib.sha256(key.encode()).digest(), dtype="<u4")
    return np.random.default_rng(np.random.SeedSequence(
        SEED, spawn_key=(sample, *(int(w) for w in words))))


def uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return low + (high - low) * rng.random()


def expected_draw(sample: int, impulse: float, duration: float) -> dict[str, float]:
    """Sample ``sample``'s world by hand: the default spreads (README) and the jitter above."""
    def spread(key: str, nominal: float, half: float) -> float:
        return uniform(stream(sample, key), nominal - half, nominal + half)
    return {
        "launcher.impulse": spread("launcher.impulse", impulse, 0.10 * impulse),
        "launcher.duration": spread("launcher.duration", duration, 0.20 * duration),
        "launcher.offset": spread("launcher.offset", 0.05, 0.01),
        "plant.params.m": spread("plant.params.m", 2.18, 0.05 * 2.18),
        "plant.params.I": spread("plant.params.I", 0.0331, 0.10 * 0.0331),
        "plant.params.tau_motor": spread("plant.params.tau_motor", 0.02, 0.30 * 0.02),
        "scenario.trigger_latency": uniform(stream(sample, "scenario.trigger_latency"),
                                            0.0, 0.002),
        "scenario.trigger_jitter": uniform(stream(sample, "scenario.trigger_jitter"), *JITTER),
        "scenario.sensor_noise.theta": TILT_RMS,
        "scenario.sensor_noise.theta_dot": GYRO_RMS,
    }


def fired_times(sample: int, drawn: dict[str, float]) -> np.ndarray:
    """When each pulse starts: commanded + drawn latency + the scenario's seeded jitter
    (uniform on [0, drawn jitter] from ``default_rng([scenario seed, 1])``)."""
    seed = int(stream(sample, "scenario.seed").integers(2 ** 31))
    delays = np.random.default_rng([seed, 1]).uniform(0.0, drawn["scenario.trigger_jitter"],
                                                      len(SHOTS))
    return np.asarray(SHOTS) + drawn["scenario.trigger_latency"] + delays


@pytest.fixture(scope="module")
def plan():
    study = load_study(None, STUDY)
    return campaign.plan_of(study, {})


def test_the_study_is_the_default_vehicle(plan):
    """The nominal values the hand draws spread about are the study's."""
    assert {k: plan.nominal[k] for k in NOMINAL} == pytest.approx(NOMINAL, rel=1e-15)
    assert plan.scenario.pulse.shape == "parabola" and plan.seed == SEED


def test_every_key_draws_its_documented_stream_and_distribution(plan):
    pulse = plan.scenario.pulse
    for i in SAMPLES:
        got = draw(plan.distributions, plan.nominal, seed=SEED, sample=i)
        want = expected_draw(i, pulse.impulse, pulse.duration)
        assert set(got) == set(want)
        for key in want:
            assert got[key] == pytest.approx(want[key], rel=1e-15, abs=0.0), (i, key)


def test_a_world_holds_its_draw(plan):
    """The true plant's parameters, the pulse (integral of force = impulse, support =
    duration, parabola peak 3I/2T), the recoil input [0, 1, offset] (Eq. (4.5)-(4.6)), each
    shot's start and the sensors' noise of every sample are its draw."""
    model = campaign.model_of(plan)
    nominal = flatten(plan.params)[1]
    names = [s.name for s in flatten(plan.params)[0]]
    for i in SAMPLES:
        drawn = expected_draw(i, plan.scenario.pulse.impulse, plan.scenario.pulse.duration)
        params, scenario = campaign.world(plan, model, drawn, i)
        values = dict(zip(names, flatten(params)[1]))
        for name, value in zip(names, nominal):
            assert values[name] == drawn.get(f"plant.params.{name}", value), (i, name)
        impulse, duration = drawn["launcher.impulse"], drawn["launcher.duration"]
        p = scenario.pulse
        area, _ = integrate.quad(p.force, 0.0, duration, epsabs=0.0, epsrel=1e-12)
        assert area == pytest.approx(impulse, rel=1e-10)
        assert p.force(duration / 2) == pytest.approx(1.5 * impulse / duration, rel=1e-12)
        outside = np.array([-1e-9, duration * (1 + 1e-9), 2 * duration])
        np.testing.assert_array_equal(p.force(outside), 0.0)
        assert np.all(p.force(np.linspace(0, duration, 101)[1:-1]) > 0)
        np.testing.assert_array_equal(scenario.recoil_input, [0.0, 1.0, drawn["launcher.offset"]])
        events = scenario.shot_events()
        np.testing.assert_allclose([e.fired for e in events], fired_times(i, drawn),
                                   rtol=0, atol=1e-15)
        assert [e.commanded for e in events] == list(SHOTS)
        assert all(e.duration == duration and e.impulse == impulse for e in events)
        assert dict(scenario.sensor_noise) == {"theta": TILT_RMS, "theta_dot": GYRO_RMS}


def test_the_sensors_of_a_world_read_with_the_drawn_noise(plan):
    """sigma per state, and the readings' noise it draws: its standard deviation over
    20 000 samples within 4 standard errors of the drawn one."""
    model = campaign.model_of(plan)
    drawn = expected_draw(3, plan.scenario.pulse.impulse, plan.scenario.pulse.duration)
    _, scenario = campaign.world(plan, model, drawn, 3)
    sensors = sensing(model, scenario, 250.0)
    sigma = {s.name: v for s, v in zip(model.states, sensors.sigma)}
    assert sigma == {s.name: {"theta": TILT_RMS, "theta_dot": GYRO_RMS}.get(s.name, 0.0)
                     for s in model.states}
    reading = draws(sensors, scenario.seed, 20000).reading
    for name, want in (("theta", TILT_RMS), ("theta_dot", GYRO_RMS)):
        col = reading[:, model.state_index(name)]
        assert np.std(col) == pytest.approx(want, rel=4 * math.sqrt(0.5 / 20000))


def test_a_table_pulse_is_drawn_to_its_impulse_and_duration(plan):
    """A measured force table stretched to the drawn duration and scaled to the drawn
    impulse: trapezoid integral = impulse, knots from 0 to the duration, the same shape."""
    table = pulse_from_samples([0.0, 1e-4, 3e-4, 6e-4], [0.0, 3000.0, 2000.0, 0.0])
    tabled = dataclasses.replace(plan, scenario=dataclasses.replace(plan.scenario,
                                                                    pulse=table))
    model = campaign.model_of(plan)
    for i in SAMPLES:
        drawn = expected_draw(i, table.impulse, table.duration)
        _, scenario = campaign.world(tabled, model, drawn, i)
        p = scenario.pulse
        t, f = np.asarray(p.times), np.asarray(p.forces)
        assert np.sum(np.diff(t) * (f[1:] + f[:-1]) / 2) == pytest.approx(
            drawn["launcher.impulse"], rel=1e-12)
        stretch = drawn["launcher.duration"] / table.duration
        np.testing.assert_allclose(t, np.asarray(table.times) * stretch, rtol=1e-14, atol=0)
        assert t[-1] == drawn["launcher.duration"]
        gain = drawn["launcher.impulse"] / table.impulse / stretch
        np.testing.assert_allclose(f, np.asarray(table.forces) * gain, rtol=1e-14)


@pytest.fixture(scope="module")
def flown():
    """Samples 0..3 of the study's LQR through run_task, with the worlds it hands the batch
    simulator and their trajectories."""
    study = load_study(None, STUDY)
    lqr = campaign.plan(study, designs=["lqr"])
    module = sys.modules[campaign.run_task.__module__]
    real, seen = module.simulate_batch, []

    def spy(model, controller, worlds):
        out = real(model, controller, worlds)
        seen.append((worlds, out))
        return out

    patch = pytest.MonkeyPatch()
    patch.setattr(module, "simulate_batch", spy)
    try:
        records = campaign.run_task(lqr, "lqr", [0, 1, 2, 3])
    finally:
        patch.undo()
    (worlds, trajectories), = seen
    return lqr, records, worlds, trajectories


def test_the_flown_world_is_the_drawn_one(flown):
    """The parameter vector the simulator gets is the drawn plant's, and it starts from that
    plant's hover: each rotor carries half the drawn weight (L1 = L2)."""
    lqr, records, worlds, _ = flown
    names = [s.name for s in flatten(lqr.params)[0]]
    for record, world in zip(records, worlds):
        drawn = record["draw"]
        i = record["sample"]
        assert drawn == pytest.approx(expected_draw(i, lqr.scenario.pulse.impulse,
                                                    lqr.scenario.pulse.duration), rel=1e-15)
        p = dict(zip(names, world.p))
        for key in ("m", "I", "tau_motor"):
            assert p[key] == drawn[f"plant.params.{key}"]
        model = campaign.model_of(lqr)
        hover = drawn["plant.params.m"] * 9.81 / 2
        for rotor in ("F1_act", "F2_act"):
            assert world.scenario.x0[model.state_index(rotor)] == pytest.approx(hover,
                                                                               rel=1e-10)
        np.testing.assert_allclose([e.fired for e in world.scenario.shot_events()],
                                   fired_times(i, drawn), rtol=0, atol=1e-15)


def steps(t: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """The change ``rate`` makes over each output step (trapezoid rule)."""
    return (rate[1:] + rate[:-1]) / 2 * np.diff(t)


def test_every_output_steps_velocity_change_is_the_drawn_recoil_and_thrust(flown):
    """Sample by sample on the 0.2 ms output grid: the change of x_dot and theta_dot over each
    step is the rotors' push and torque on the drawn mass and inertia (trapezoid over the
    recorded thrusts and tilt, Eq. (3.7), (3.9)) plus the drawn pulse's impulse inside the
    step, I [G(tau_b) - G(tau_a)] with the parabola's G(tau) = tau^2 (3 - 2 tau), over the
    drawn mass (x_dot) and times the drawn offset over the drawn inertia (theta_dot), each
    pulse starting at its commanded time plus the drawn latency and jitter."""
    _, records, _, trajectories = flown
    for record, traj in zip(records, trajectories):
        drawn = record["draw"]
        m, inertia = drawn["plant.params.m"], drawn["plant.params.I"]
        impulse, duration = drawn["launcher.impulse"], drawn["launcher.duration"]
        names = [s.name for s in traj.states]
        x = {n: traj.x[:, names.index(n)] for n in names}
        t = traj.t
        thrust, theta = x["F1_act"] + x["F2_act"], x["theta"]
        moment = 0.13 * (x["F2_act"] - x["F1_act"])
        delivered = np.zeros(len(t) - 1)
        for start in fired_times(record["sample"], drawn):
            tau = np.clip((t - start) / duration, 0.0, 1.0)
            delivered += impulse * np.diff(tau ** 2 * (3 - 2 * tau))
        along = delivered * np.cos((theta[1:] + theta[:-1]) / 2)  # the barrel's pitch
        kick_v, kick_w = impulse / m, impulse * drawn["launcher.offset"] / inertia
        dv = np.diff(x["x_dot"]) - steps(t, -thrust * np.sin(theta) / m)
        dw = np.diff(x["theta_dot"]) - steps(t, moment / inertia)
        np.testing.assert_allclose(dv, along / m, rtol=0, atol=2e-5 * kick_v)
        np.testing.assert_allclose(dw, delivered * drawn["launcher.offset"] / inertia, rtol=0,
                                   atol=2e-5 * kick_w)
        assert np.count_nonzero(delivered) >= 2 * math.floor(duration / 2e-4)


KINDS = [  # (written, nominal, mean, variance, support, the i-th value from its stream)
    ("±5 %", 2.18, 2.18, (0.05 * 2.18) ** 2 / 3, (0.95 * 2.18, 1.05 * 2.18),
     lambda r: uniform(r, 0.95 * 2.18, 1.05 * 2.18)),
    ("+/-10%", -0.4, -0.4, 0.04 ** 2 / 3, (-0.44, -0.36),
     lambda r: uniform(r, -0.44, -0.36)),
    ("±0.01", 0.05, 0.05, 0.01 ** 2 / 3, (0.04, 0.06), lambda r: uniform(r, 0.04, 0.06)),
    ({"uniform": [1.1, 1.5]}, 0.0, 1.3, 0.4 ** 2 / 12, (1.1, 1.5),
     lambda r: uniform(r, 1.1, 1.5)),
    ({"normal": [2.0, 0.5]}, 0.0, 2.0, 0.25, (-math.inf, math.inf),
     lambda r: 2.0 + 0.5 * r.standard_normal()),
    ({"lognormal": [0.02, 0.3]}, 0.0, 0.02 * math.exp(0.045),
     0.02 ** 2 * (math.exp(0.09) - 1) * math.exp(0.09), (0.0, math.inf),
     lambda r: 0.02 * math.exp(0.3 * r.standard_normal())),
    ([0.001, 0.003, 0.002, 0.003], 0.0, 0.00225, np.var([0.001, 0.003, 0.002, 0.003]),
     (0.001, 0.003), lambda r: [0.001, 0.003, 0.002, 0.003][int(r.integers(4))]),
    (0.004, 9.0, 0.004, 0.0, (0.004, 0.004), lambda r: 0.004),
]


def truncnormal_moments(mean, std, low, high):
    """Mean and variance of N(mean, std^2) truncated to [low, high] (closed form)."""
    a, b = (low - mean) / std, (high - mean) / std
    pa, pb = (math.exp(-v * v / 2) / math.sqrt(2 * math.pi) for v in (a, b))
    z = ndtr(b) - ndtr(a)
    shift = (pa - pb) / z
    return mean + std * shift, std ** 2 * (1 + (a * pa - b * pb) / z - shift ** 2)


TRUNC = (0.001, 0.0005, 0.0, 0.0015)
KINDS.append(({"truncnormal": list(TRUNC)}, 0.0, *truncnormal_moments(*TRUNC),
              TRUNC[2:], lambda r: TRUNC[0] + TRUNC[1] * float(ndtri(
                  ndtr(-2.0) + r.uniform() * (ndtr(1.0) - ndtr(-2.0))))))


@pytest.mark.parametrize("written, nominal, mean, variance, support, by_hand", KINDS,
                         ids=[str(k[0]) for k in KINDS])
def test_each_distribution_kind_draws_its_closed_form(written, nominal, mean, variance,
                                                      support, by_hand):
    """Over 5 000 samples' streams of one key: the mean and variance within 5 standard
    errors of the closed form, every value in the support and both ends approached (a list:
    each value with its frequency), and each value the one computed here from its stream
    (a truncated normal by its inverse CDF)."""
    dist = parse(written)
    key = "launcher.impulse"
    n = 5000
    values = np.array([dist.draw(sample_rng(SEED, i, key), nominal) for i in range(n)])
    for i in range(50):
        assert values[i] == pytest.approx(by_hand(stream(i, key)), rel=1e-12, abs=1e-18), i
    assert np.all((values >= support[0]) & (values <= support[1]))
    if variance == 0.0:
        np.testing.assert_array_equal(values, mean)
        return
    centred = values - values.mean()
    assert values.mean() == pytest.approx(mean, abs=5 * math.sqrt(variance / n))
    fourth = np.mean(centred ** 4)
    assert np.var(values) == pytest.approx(variance, abs=5 * math.sqrt(
        (fourth - variance ** 2) / n))
    if isinstance(written, list):
        for v in set(written):
            share = written.count(v) / len(written)
            assert np.mean(values == v) == pytest.approx(share, abs=5 * math.sqrt(
                share * (1 - share) / n))
        assert set(values) == set(written)
    elif all(map(math.isfinite, support)):
        width = support[1] - support[0]
        assert values.min() - support[0] < 1e-2 * width
        assert support[1] - values.max() < 1e-2 * width
