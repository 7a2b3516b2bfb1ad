"""The batch simulator against the CVODES reference: the same worlds (drawn plants, pulses,
trigger jitter and sensor noise), the same metrics; and what it refuses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recoilctl.study.build import build_controller, build_plant, build_scenario
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study
from recoilctl.validate.batch import BatchError, World, simulate_batch, world_model
from recoilctl.validate.evaluate import judge
from recoilctl.validate.simulate import simulate

SHORT = ("scenario.t_end=1.0", "scenario.shots=[0.5]")


def worlds_of(study, model, op, n, *, noise=False):
    base = build_scenario(study, model, op)
    rng = np.random.default_rng(4)
    out = []
    for i in range(n):
        p = model.p.copy()
        p[:2] *= 1 + 0.05 * rng.uniform(-1, 1, 2)  # mass and inertia of the planar plant
        pulse = base.pulse.scaled(impulse=base.pulse.impulse * rng.uniform(0.9, 1.1),
                                  duration=base.pulse.duration * rng.uniform(0.8, 1.2))
        sc = dataclasses.replace(base, pulse=pulse, seed=i, trigger_jitter=0.002,
                                 trigger_latency=0.001 * (i % 3) / 2,
                                 sensor_noise={"theta": 2e-3, "theta_dot": 2.7e-3} if noise
                                 else {})
        out.append(World(p=p, scenario=sc))
    return out


@pytest.mark.parametrize("kind, noise", [("pid", True), ("lqr", False), ("mpc", False)])
def test_batch_agrees_with_cvodes_world_by_world(kind, noise):
    study = load_study(None, SHORT + (f"controller.kind={kind}",))
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    worlds = worlds_of(study, model, op, 6 if kind != "mpc" else 3, noise=noise)
    batch = simulate_batch(model, ctrl, worlds)
    for world, fast in zip(worlds, batch):
        ref = simulate(world_model(model, world), ctrl, world.scenario)
        np.testing.assert_array_equal(fast.t, ref.t)
        np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=2e-6)
        a = judge(ref, trim_u=op.u).shots[0]
        b = judge(fast, trim_u=op.u).shots[0]
        assert abs(a.exit_error_deg - b.exit_error_deg) <= 1e-3
        for name in ("peak_deviation_deg", "recovery_time_s", "peak_position_excursion_m"):
            va, vb = getattr(a, name), getattr(b, name)
            assert (va is None) == (vb is None), name
            if va is not None:
                assert vb == pytest.approx(va, rel=1e-2), name


def test_a_diverging_world_ends_where_the_reference_ends():
    study = load_study(None, SHORT + ("controller.gains.kd_theta=-0.3",))
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    (world,) = worlds_of(study, model, op, 1)
    (fast,) = simulate_batch(model, ctrl, [world])
    ref = simulate(world_model(model, world), ctrl, world.scenario)
    assert ref.info["diverged"] is not None and fast.info["diverged"] is not None
    assert fast.info["diverged"] == pytest.approx(ref.info["diverged"], abs=2e-3)
    assert judge(fast, trim_u=op.u).shots[0].status == "unstable"


def test_worlds_that_cannot_share_a_batch_are_refused():
    study = load_study(None, SHORT)
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    a, b = worlds_of(study, model, op, 2)
    with pytest.raises(BatchError, match="same t_end"):
        simulate_batch(model, ctrl, [a, dataclasses.replace(
            b, scenario=dataclasses.replace(b.scenario, t_end=0.8))])
    with pytest.raises(BatchError, match="multiple of output_dt"):
        simulate_batch(model, ctrl, [dataclasses.replace(
            a, scenario=dataclasses.replace(a.scenario, sensor_delay=0.0015))])


def test_a_world_is_the_same_in_compiled_chunks_sample_by_sample_and_beside_others(
        monkeypatch):
    """The rollout's chunks do the per-sample loop's arithmetic: a world's trajectory is the
    same to the last bit flown alone, beside worlds whose pulses (other trigger latencies)
    cut the chunks elsewhere, and sample by sample; the estimator runs (angle noise)."""
    from recoilctl.validate import batch
    study = load_study(None, ("scenario.t_end=2.0", "scenario.shots=[0.5, 1.2]"))
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    worlds = worlds_of(study, model, op, 3, noise=True)
    assert len({w.scenario.trigger_latency for w in worlds}) == 3
    together = simulate_batch(model, ctrl, worlds)
    alone = [simulate_batch(model, ctrl, [w])[0] for w in worlds]
    monkeypatch.setattr(batch, "CHUNK", 10**9)
    stepped = simulate_batch(model, ctrl, worlds)
    for a, b, c in zip(together, alone, stepped):
        for name in ("x", "u", "attitude_command", "saturated"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
            np.testing.assert_array_equal(getattr(a, name), getattr(c, name), err_msg=name)
