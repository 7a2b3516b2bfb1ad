"""Campaigns: the draws, identical results on every executor, failures recorded, resume after
an interrupt, and the CLI's JSON contract."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from recoilctl import campaign
from recoilctl.cli.command_line import main
from recoilctl.study.distributions import Distribution, DistributionError, draw, parse
from recoilctl.base.executors import executor
from recoilctl.study.spreads import default_spreads
from recoilctl.study import StudyError, load_study

SHORT = ("scenario.t_end=1.0", "scenario.shots=[0.5]")


def test_distributions_draw_what_they_say():
    rng = np.random.default_rng(0)
    uniform = [parse({"uniform": [1.0, 3.0]}).draw(rng, 0.0) for _ in range(4000)]
    assert 1.0 <= min(uniform) and max(uniform) <= 3.0 and np.mean(uniform) == pytest.approx(
        2.0, abs=0.05)
    normal = [parse({"normal": [2.0, 0.5]}).draw(rng, 0.0) for _ in range(4000)]
    assert np.mean(normal) == pytest.approx(2.0, abs=0.05)
    assert np.std(normal) == pytest.approx(0.5, rel=0.05)
    trunc = [parse({"truncnormal": [0.0, 1.0, -0.5, 2.0]}).draw(rng, 0.0) for _ in range(2000)]
    assert -0.5 <= min(trunc) and max(trunc) <= 2.0
    logn = [parse({"lognormal": [0.02, 0.3]}).draw(rng, 0.0) for _ in range(4000)]
    assert np.median(logn) == pytest.approx(0.02, rel=0.05) and min(logn) > 0
    rel = [parse("±10 %").draw(rng, 2.0) for _ in range(2000)]
    assert 1.8 <= min(rel) and max(rel) <= 2.2
    absolute = [parse("±0.01").draw(rng, 0.05) for _ in range(2000)]
    assert 0.04 <= min(absolute) and max(absolute) <= 0.06
    assert set(parse([1, 2]).draw(rng, 0.0) for _ in range(50)) == {1.0, 2.0}
    assert parse(0.3).draw(rng, 9.0) == 0.3
    for bad in ({"normal": [1.0]}, {"uniform": [2, 1]}, "±x %", {"beta": [1, 2]}, True, []):
        with pytest.raises(DistributionError):
            parse(bad)


def test_the_span_a_design_plans_against_holds_what_is_drawn():
    rng = np.random.default_rng(1)
    for value, nominal in (({"uniform": [0.0, 0.002]}, 0.0), ("±10 %", 2.0), ("±0.01", 0.05),
                           ([0.001, 0.003, 0.002], 0.0), (0.004, 9.0),
                           ({"truncnormal": [0.001, 0.0005, 0.0, 0.002]}, 0.0),
                           ({"normal": [2.0, 0.5]}, 0.0), ({"lognormal": [0.02, 0.3]}, 0.0)):
        dist = parse(value)
        lo, hi = dist.span(nominal)
        values = np.array([dist.draw(rng, nominal) for _ in range(4000)])
        inside = np.mean((values >= lo) & (values <= hi))
        if dist.kind in ("normal", "lognormal"):  # the central 99 %
            assert inside == pytest.approx(0.99, abs=0.006)
            assert np.mean(values < lo) == pytest.approx(0.005, abs=0.004)
        else:  # the support, reached at both ends
            assert inside == 1.0
            assert values.min() - lo < 0.02 * (hi - lo) + 1e-12
            assert hi - values.max() < 0.02 * (hi - lo) + 1e-12
    assert parse("±10 %").span(2.0) == pytest.approx((1.8, 2.2))


def test_a_campaigns_designs_plan_the_trigger_latency_it_draws():
    study = load_study(None, SHORT)
    scenario = campaign.campaign_scenario(study, *_plant(study))
    # the default latency is uniform on 0 .. 2 ms: shots as commanded, a 2 ms planned jitter
    timing = campaign.planned_timing(scenario, campaign.distributions_of(study))
    assert timing.due == (0.5,) and timing.jitter == pytest.approx(0.002)
    fixed = load_study(None, (*SHORT, "scenario.trigger_latency=0.001",
                              "scenario.trigger_jitter=0.0005", "campaign.defaults=false"))
    timing = campaign.planned_timing(campaign.campaign_scenario(fixed, *_plant(fixed)),
                                     campaign.distributions_of(fixed))
    assert timing.due == pytest.approx((0.501,)) and timing.jitter == pytest.approx(0.0005)


def _plant(study):
    from recoilctl.study.build import build_plant
    from recoilctl.ocp.plants.trim import operating_point
    model = build_plant(study)
    return model, operating_point(model)


def test_a_samples_draw_depends_on_the_seed_and_its_index_only():
    dists = {"a": parse({"normal": [0, 1]}), "b": parse("±10 %")}
    nominal = {"a": 0.0, "b": 5.0}
    first = [draw(dists, nominal, seed=3, sample=i) for i in range(5)]
    assert draw(dists, nominal, seed=3, sample=4) == first[4]
    assert draw(dists, nominal, seed=4, sample=4) != first[4]
    assert first[0]["a"] != first[1]["a"]


def test_every_default_spread_says_where_it_comes_from():
    study = load_study()
    spreads = campaign.distributions_of(study)
    assert set(spreads) >= {"launcher.impulse", "launcher.duration", "plant.params.m",
                            "plant.params.I", "launcher.offset", "plant.params.tau_motor",
                            "scenario.trigger_latency", "scenario.sensor_noise.theta",
                            "scenario.sensor_noise.theta_dot"}
    assert spreads["launcher.impulse"].describe() == "±10 %"
    assert spreads["plant.params.m"].describe() == "±5 %"
    assert spreads["launcher.offset"].describe() == "±0.01"
    assert spreads["scenario.trigger_latency"].describe() == "uniform(0, 0.002)"
    for quad in default_spreads("quad3d", ("m", "Ixx", "Iyy", "Izz", "tau_motor"),
                                ("phi", "theta", "psi", "p", "q", "r"), launcher_offset=False,
                                armed=True).values():
        assert isinstance(quad, Distribution)
    for dist in spreads.values():
        assert len(dist.source) > 40, dist


def test_a_study_names_only_keys_that_can_be_drawn():
    with pytest.raises(StudyError, match=r"^campaign\.plant\.params\.mass: unknown key"):
        load_study(None, ('campaign."plant.params.mass"="±5 %"',))
    with pytest.raises(StudyError, match=r"^campaign\.launcher\.impulse: a spread reads"):
        load_study(None, ('campaign."launcher.impulse"="±five"',))
    study = load_study(None, ('campaign."plant.params.m"={normal=[2.18, 0.05]}',
                              "campaign.defaults=false"))
    assert set(campaign.distributions_of(study)) == {"plant.params.m"}


@pytest.fixture(scope="module")
def small():
    """A short single-shot campaign of 24 samples of the study PID and LQR."""
    study = load_study(None, SHORT + ("campaign.samples=24",))
    return study, campaign.plan(study, designs=["study-pid", "lqr"])


def test_every_executor_gives_the_same_records(small, tmp_path):
    study, plan = small
    results = {}
    for kind, workers in (("serial", 1), ("processes", 2), ("dask", 2)):
        with executor(kind, workers=workers) as (pool, _):
            records = campaign.run(plan, tmp_path / f"{kind}.jsonl", samples=24, pool=pool)
        results[kind] = records
    assert len(results["serial"]) == 48 and all("metrics" in r for r in results["serial"])
    assert results["processes"] == results["serial"]
    assert results["dask"] == results["serial"]
    # A sample flown alone: the same world (draw), and the same metrics to round-off (the
    # compiled batch of one sums in another order).
    (alone,) = campaign.run_task(plan, "lqr", [17])
    batched = next(r for r in results["serial"] if r["design"] == "lqr" and r["sample"] == 17)
    assert alone["draw"] == batched["draw"]
    for key, value in batched["metrics"].items():
        if isinstance(value, float):
            assert alone["metrics"][key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
        else:
            assert alone["metrics"][key] == value, key


def test_a_sample_that_cannot_fly_is_recorded_and_the_campaign_completes(tmp_path, capsys):
    # Half the draws carry 50 kg: no hover within the rotors' thrust.
    status = main(["campaign", "--json", "--samples", "12", "--designs", "study-pid",
                   "--executor", "serial", "--out", str(tmp_path / "c"), "--set",
                   'campaign."plant.params.m"=[2.18, 50.0]', *sum((["--set", s] for s in SHORT),
                                                                [])])
    doc = json.loads(capsys.readouterr().out)
    assert status == 0
    assert set(doc) >= {"samples", "seed", "executor", "designs", "failures", "seconds",
                        "samples_per_s"}
    design = doc["designs"]["study-pid"]
    assert set(design) >= {"summary", "p_exit_within_tol", "failed"}
    assert set(design["summary"]["exit_error_deg"]) >= {"mean", "std", "p05", "p50", "p95",
                                                       "max"}
    heavy = [f for f in doc["failures"] if f["draw"]["plant.params.m"] == 50.0]
    assert design["failed"] == len(heavy) == len(doc["failures"]) > 0
    assert all(f["error"].startswith("TrimError") for f in heavy)
    assert design["summary"]["exit_error_deg"]["n"] == 12 - design["failed"]


def test_an_interrupted_campaign_resumes_to_the_uninterrupted_summary(tmp_path):
    args = ["campaign", "--json", "--samples", "150", "--designs", "study-pid", "--workers",
            "1", "--set", "scenario.t_end=1.0", "--set", "scenario.shots=[0.5]"]
    script = Path(sys.executable).with_name("recoilctl")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    out = tmp_path / "cut"
    proc = subprocess.Popen([str(script), *args, "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    records = out / "campaign.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None and (
            not records.exists() or len(records.read_text().splitlines()) < 50):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    kept = len(records.read_text().splitlines())
    assert proc.returncode == 130 and 50 <= kept < 150
    assert err.strip().splitlines()[-1] == (
        f"recoilctl: interrupted; {kept} sample records kept in {records}, no summary "
        "(--resume completes the campaign)")
    assert "Traceback" not in err and not (out / "summary.json").exists()
    resumed = subprocess.run([str(script), *args, "--out", str(out), "--resume"],
                             capture_output=True, text=True, env=env, timeout=600, check=True)
    whole = subprocess.run([str(script), *args, "--out", str(tmp_path / "whole")],
                           capture_output=True, text=True, env=env, timeout=600, check=True)
    a, b = json.loads(resumed.stdout), json.loads(whole.stdout)
    assert a["designs"] == b["designs"] and a["failures"] == b["failures"]
    assert len(records.read_text().splitlines()) == 150
    other = subprocess.run([str(script), *args, "--out", str(out), "--resume", "--set",
                            "plant.params.m=2.5"], capture_output=True, text=True, env=env,
                           timeout=300)
    assert other.returncode == 2 and "of another study" in other.stderr


def test_keys_with_a_common_prefix_draw_independent_streams():
    dists = {k: parse("±10 %") for k in ("plant.params.m", "plant.params.I",
                                         "launcher.impulse", "launcher.duration")}
    nominal = dict.fromkeys(dists, 1.0)
    values = [draw(dists, nominal, seed=0, sample=i) for i in range(200)]
    m, inertia = (np.array([v[k] for v in values]) for k in ("plant.params.m", "plant.params.I"))
    impulse, duration = (np.array([v[k] for v in values])
                         for k in ("launcher.impulse", "launcher.duration"))
    assert len(set(values[0].values())) == 4
    assert abs(np.corrcoef(m, inertia)[0, 1]) < 0.25
    assert abs(np.corrcoef(impulse, duration)[0, 1]) < 0.25


def test_resume_after_a_record_cut_short_keeps_every_record_in_the_file(tmp_path):
    study = load_study(None, SHORT)
    plan = campaign.plan(study, designs=("lqr",))
    path = tmp_path / "campaign.jsonl"
    with executor("serial") as (pool, _):
        whole = campaign.run(plan, path, samples=3, pool=pool)
        first = path.read_text().splitlines()[0]
        path.write_text(first[:len(first) // 2])  # a hard kill inside the batch's first record
        resumed = campaign.run(plan, path, samples=3, pool=pool, resume=True)
    on_file = sorted(campaign.read_records(path), key=lambda r: r["sample"])
    assert [r["sample"] for r in on_file] == [0, 1, 2]
    assert on_file == resumed == whole


def test_a_launcher_offset_the_plant_carries_is_spread_about_the_plants_value(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text('[plant]\nmodel = "rig2d"\n[launcher]\npreset = "thesis-32acp"\n')
    study = load_study(str(path), SHORT)
    plan = campaign.plan(study, designs=("lqr",))
    assert plan.nominal["launcher.offset"] == study.plant.params.Q == 0.05
    records = campaign.run_task(plan, "lqr", [0, 1, 2, 3])
    assert all("metrics" in r for r in records), [r.get("error") for r in records]
    assert all(0.04 <= r["draw"]["launcher.offset"] <= 0.06 for r in records)


def _records(values, *, unflown=(), status=None):
    """Campaign records of design ``d``, one per sample: each metric's value (None: the sample
    has none), or an error for the samples in ``unflown``."""
    count = len(next(iter(values.values())))
    out = []
    for i in range(count):
        record = {"design": "d", "sample": i, "draw": {}}
        if i in unflown:
            record["error"] = "TrimError: no equilibrium"
        else:
            record["metrics"] = {"status": (status or {}).get(i, "ok"), "recovered": True,
                                 **{m: v[i] for m, v in values.items()}}
        out.append(record)
    return out


def _expected(drawn, percent):
    """numpy's percentile over every sample drawn, a sample without a value standing above
    every value (None where the interpolation reaches one)."""
    present = [v for v in drawn if v is not None]
    padded = [1e300 if v is None else v for v in drawn]
    q = float(np.percentile(padded, percent))
    return q if q <= max(present) else None


def test_every_statistic_of_a_summary_is_numpys_over_the_samples_drawn():
    """21 worlds: sample 20 could not be flown, samples 3 and 8 never recovered. Each figure
    against numpy on the same samples, computed here: a sample without a value counts above
    every value in the quantiles and the max, as a miss in P(exit within tol), and the mean
    and std are over the samples that have one."""
    rng = np.random.default_rng(11)
    values = {m: list(rng.lognormal(-3.0, 1.0, size=21)) for m in campaign.METRICS}
    for i in (3, 8):
        values["recovery_time_s"][i] = None
    for i in (2, 5, 13):  # within the tolerance: three hits among the flown samples
        values["exit_error_deg"][i] = 0.01
    records = _records(values, unflown=(20,))
    s = campaign.summary(records, designs=["d"])["d"]
    for metric in campaign.METRICS:
        drawn = [None if i == 20 else v for i, v in enumerate(values[metric])]
        present = np.array([v for v in drawn if v is not None])
        got = s["summary"][metric]
        assert got["n"] == len(present) == (18 if metric == "recovery_time_s" else 20)
        assert got["mean"] == pytest.approx(np.mean(present), rel=1e-13)
        assert got["std"] == pytest.approx(np.std(present), rel=1e-12)
        assert got["max"] is None  # one world was not flown
        for key, percent in (("p05", 5), ("p50", 50), ("p95", 95)):
            expected = _expected(drawn, percent)
            assert got[key] == (None if expected is None else pytest.approx(expected,
                                                                            rel=1e-13)), key
    # The positions: h = 0.95 * 20 = 19 is the largest present of 20, beyond the 18 of them.
    assert s["summary"]["peak_deviation_deg"]["p95"] == max(values["peak_deviation_deg"][:20])
    assert s["summary"]["recovery_time_s"]["p95"] is None
    hits = sum(values["exit_error_deg"][i] <= campaign.EXIT_TOL_DEG for i in range(20))
    assert hits >= 3 and s["p_exit_within_tol"] == hits / 21
    assert s["failed"] == 1 and s["unstable"] == 0
    # Every sample flown and with a value: numpy's own figures.
    whole = campaign.summary(_records(values), designs=["d"])["d"]["summary"]
    peak = values["peak_deviation_deg"]
    assert whole["peak_deviation_deg"] == {
        "mean": pytest.approx(np.mean(peak), rel=1e-13),
        "std": pytest.approx(np.std(peak), rel=1e-12),
        **{k: pytest.approx(np.percentile(peak, q), rel=1e-13)
           for k, q in (("p05", 5), ("p50", 50), ("p95", 95))},
        "max": max(peak), "n": 21}
