"""Sweeps: the Pareto front, the points' flights against each study flown alone, the Latin
hypercube's strata, the points that cannot fly, bad flags, and the folder's JSON contract."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re

import numpy as np
import pytest

from recoilctl import campaign
from recoilctl.study.build import build_plant
from recoilctl.cli.command_line import main
from recoilctl.design.rebuild import rebuild
from recoilctl.sweep.pareto import pareto_front
from recoilctl.study import StudyError, load_study
from recoilctl.sweep.points import fly_point
from recoilctl.sweep.space import Point, latin_hypercube, parse_range, parse_values
from recoilctl.job.verbs import simulate_report

SHORT = ("scenario.t_end=1.0", "scenario.shots=[0.5]")


def _sets(*assignments: str) -> list[str]:
    return [a for s in SHORT + assignments for a in ("--set", s)]


def _front_by_definition(rows):
    worst = [[math.inf if v is None else v for v in row] for row in rows]
    return [i for i, a in enumerate(worst)
            if not any(all(y <= x for x, y in zip(a, b)) and any(y < x for x, y in zip(a, b))
                       for b in worst)]


def test_the_pareto_front_is_the_non_dominated_rows():
    rows = [[1.0, 5.0, 2.0],   # 0: front (best first objective)
            [2.0, 2.0, 2.0],   # 1: front
            [2.0, 3.0, 2.0],   # 2: dominated by 1
            [3.0, 1.0, None],  # 3: front (best second objective; unrecovered is the worst)
            [3.0, 1.0, 9.0],   # 4: front, and it dominates 3
            [2.0, 2.0, 2.0],   # 5: equal to 1: neither dominates, both on the front
            [1.0, 5.0, None]]  # 6: dominated by 0
    assert pareto_front(rows) == [0, 1, 4, 5]
    assert _front_by_definition(rows) == [0, 1, 4, 5]
    rng = np.random.default_rng(7)
    for _ in range(30):
        table = rng.integers(0, 4, size=(int(rng.integers(1, 25)), 3)).astype(float).tolist()
        assert pareto_front(table) == _front_by_definition(table)
    assert pareto_front([]) == []
    with pytest.raises(ValueError, match="NaN"):
        pareto_front([[1.0, float("nan")]])


def test_a_ragged_table_is_refused_and_rows_without_objectives_are_all_on_the_front():
    with pytest.raises(ValueError, match="one value per objective"):
        pareto_front([[1.0, 2.0], [1.0]])
    # With nothing to compare, no row is better than another in some objective.
    assert pareto_front([[], [], []]) == _front_by_definition([[], [], []]) == [0, 1, 2]


def test_a_campaign_point_reports_the_campaigns_own_quantiles(monkeypatch):
    """The same 30 worlds, one never recovered, one without an exit and one not flown: the
    sweep's p50 and p95 of every metric are the campaign summary's. The peak deviation's 95 %
    quantile is numpy's interpolation between the 28th and 29th of the 30 sorted (0.95 * 29 =
    27.55), the unflown world ranked above every value; the recovery time's reaches a world
    without one, and is missing."""
    rng = np.random.default_rng(5)
    values = {m: rng.lognormal(-2.0, 0.5, size=30).tolist() for m in campaign.METRICS}
    values["recovery_time_s"][4] = None
    values["exit_error_deg"][9] = None
    records = []
    for i in range(30):
        record = {"design": "study-pid", "sample": i, "draw": {}}
        if i == 17:
            record["error"] = "TrimError: no equilibrium"
        else:
            record["metrics"] = {"status": "ok", "recovered": True,
                                 "peak_station_excursion_m": 0.1, "max_tilt_deg": 5.0,
                                 **{m: v[i] for m, v in values.items()}}
        records.append(record)
    monkeypatch.setattr(campaign, "plan", lambda study, designs: None)
    monkeypatch.setattr(campaign, "run_task", lambda plan, name, samples: records[
        samples[0]:samples[-1] + 1])
    point = fly_point(None, SHORT, Point(index=0, values={}), samples=30)
    expected = campaign.summary(records, designs=["study-pid"])["study-pid"]["summary"]
    for metric in campaign.METRICS:
        for key in ("p50", "p95"):
            assert point.metrics[f"{metric}_{key}"] == expected[metric][key], (metric, key)
    peak = sorted(v for i, v in enumerate(values["peak_deviation_deg"]) if i != 17)
    assert point.metrics["peak_deviation_deg_p95"] == pytest.approx(
        peak[27] + 0.55 * (peak[28] - peak[27]), rel=1e-12)
    assert point.metrics["peak_deviation_deg_p95"] == pytest.approx(
        np.percentile(peak + [1e300], 95), rel=1e-12)
    assert point.metrics["recovery_time_s_p95"] is None
    assert point.metrics["recovery_time_s_p50"] == pytest.approx(np.percentile(
        [v for i, v in enumerate(values["recovery_time_s"]) if i not in (4, 17)]
        + [1e300, 1e300], 50), rel=1e-12)


def test_a_grid_flies_each_study_as_it_flies_alone(tmp_path, capsys):
    out = tmp_path / "sw"
    status = main(["sweep", "--json", "--param", "controller.gains.kp_theta=1.5:3:3",
                   "--executor", "serial", "--out", str(out), *_sets()])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    assert [p["values"] for p in report["points"]] == [
        {"controller.gains.kp_theta": v} for v in (1.5, 2.25, 3.0)]
    for point in report["points"]:
        kp = point["values"]["controller.gains.kp_theta"]
        study = load_study(None, SHORT + (f"controller.gains.kp_theta={kp}",))
        plan = dataclasses.replace(campaign.plan(study, designs=["study-pid"]),
                                   distributions={}, nominal={})
        (alone,) = campaign.run_task(plan, "study-pid", [0])
        assert point["status"] == "ok" and point["design"] == "study-pid"
        assert point["metrics"] == {m: alone["metrics"][m] for m in campaign.METRICS}
        # The scalar simulator of `recoilctl simulate`, another integration of the same loop.
        sim = simulate_report(study)["metrics"]
        for metric in ("exit_error_deg", "peak_deviation_deg", "peak_position_excursion_m"):
            assert point["metrics"][metric] == pytest.approx(sim[metric], rel=1e-6), metric
    # The folder: the object printed, the table and the front as CSV, the study.
    assert json.loads((out / "sweep.json").read_text()) == report
    with open(out / "sweep.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert [float(r["controller.gains.kp_theta"]) for r in table] == [1.5, 2.25, 3.0]
    for row, point in zip(table, report["points"]):
        assert row["status"] == point["status"]
        for metric, value in point["metrics"].items():
            assert (row[metric] == "") if value is None else (float(row[metric]) == value)
    with open(out / "pareto.csv", newline="") as handle:
        assert [int(r["index"]) for r in csv.DictReader(handle)] == report["pareto"]
    objectives = [[p["metrics"][c] for c in report["objectives"]] for p in report["points"]]
    assert report["pareto"] == _front_by_definition(objectives)
    assert json.loads((out / "study.json").read_text())["scenario"]["t_end"] == 1.0


def test_a_latin_hypercube_puts_one_point_in_each_stratum_of_each_axis():
    axes = [parse_range("controller.gains.kp_theta=1:4", lhs=True),
            parse_range("controller.weights.Q.theta=10:1e5:log", lhs=True),
            parse_range("controller.horizon=20:80:int", lhs=True),
            parse_values("controller.preview=true,false")]
    n = 12
    points = latin_hypercube(axes, n, seed=3)
    kp = np.array([p.values["controller.gains.kp_theta"] for p in points])
    q = np.log(np.array([p.values["controller.weights.Q.theta"] for p in points]))
    horizon = [p.values["controller.horizon"] for p in points]
    assert np.all((1 <= kp) & (kp < 4)) and np.all((math.log(10) <= q) & (q < math.log(1e5)))
    assert sorted(np.floor((kp - 1) / 3 * n).astype(int)) == list(range(n))
    assert sorted(np.floor((q - math.log(10)) / (math.log(1e5) - math.log(10)) * n)
                  .astype(int)) == list(range(n))
    assert all(isinstance(h, int) and 20 <= h <= 80 for h in horizon)
    preview = [p.values["controller.preview"] for p in points]
    assert preview.count(True) == preview.count(False) == n // 2
    assert points[0].overrides()[2] == f"controller.horizon={horizon[0]}"
    assert [p.values for p in latin_hypercube(axes, n, seed=3)] == [p.values for p in points]
    assert [p.values for p in latin_hypercube(axes, n, seed=4)] != [p.values for p in points]


def test_ranges_and_lists_read_as_documented():
    assert parse_range("k=1:4:4").grid() == (1.0, 2.0, 3.0, 4.0)
    np.testing.assert_allclose(parse_range("k=0.01:100:5:log").grid(),
                               [0.01, 0.1, 1.0, 10.0, 100.0], rtol=1e-12)
    assert parse_range("k=20:80:int:4").grid() == (20, 40, 60, 80)
    assert parse_range("k=1:2:3:int").grid() == (1, 2)  # 1.5 rounds to 2: once
    assert len(parse_range("k=1:2").grid()) == 5
    assert parse_values("controller.kind=lqr,pid").values == ("lqr", "pid")
    assert parse_values("k=1,2.5,true").values == (1, 2.5, True)


@pytest.mark.parametrize("argv, message", [
    (["--param", "controller.gains.kp_thta=1:2:2"],
     r"--param controller\.gains\.kp_thta=1:2:2: controller\.gains\.kp_thta: unknown key"),
    (["--param", "controller.gains.kp_theta=2:1"],
     r"--param .*: the range must be finite with LO < HI"),
    (["--param", "controller.gains.kp_theta=1:x"], r"--param .*: LO and HI must be numbers"),
    (["--param", "controller.gains.kp_theta=0:1:log"], r"--param .*: a log range must stay"),
    (["--param", "controller.gains.kp_theta=1:2:1"],
     r"--param .*: a range needs at least 2 points"),
    (["--param", "controller.gains.kp_theta=1:2:3:cubic"], r"--param .*: 'cubic' is neither"),
    (["--param", "controller.gains.kp_theta"], r"--param .*: expected KEY=LO:HI"),
    (["--param", "controller.gains.kp_theta=1:2:3", "--lhs", "3"],
     r"--param .*: a point count is for a grid"),
    (["--param", "controller.gains.kp_theta=1:2", "--lhs", "0"], r"--lhs: must be at least 1"),
    (["--param", "controller.gains.kp_theta=1:2", "--values", "controller.gains.kp_theta=3"],
     r"--values .*: controller\.gains\.kp_theta is already swept by --param"),
    (["--values", "controller.gains.kp_theta=1,,2"], r"--values .*: an empty value"),
    ([], r"--param: give at least one"),
    (["--param", "controller.gains.kp_theta=1:2", "--samples", "-1"], r"--samples: must be"),
    (["--param", "controller.gains.kp_theta=1:2", "--set", "plant.params.m=-1"],
     r"plant\.params\.m"),
])
def test_bad_flags_are_one_line_with_nothing_written(tmp_path, capsys, argv, message):
    out = tmp_path / "sw"
    status = main(["sweep", "--executor", "serial", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("recoilctl: error: ")
    assert re.search(message, err), err
    assert not out.exists()


def test_points_that_cannot_fly_are_recorded_and_a_campaign_judges_the_rest(tmp_path, capsys):
    # LQR with Bryson's R given in full: R on F1 of 0 is no design; a negative mass no study.
    out = tmp_path / "sw"
    status = main(["sweep", "--json", "--values", "controller.weights.R.F1=0.25,0",
                   "--values", "plant.params.m=2.18,-1", "--samples", "3",
                   "--executor", "serial", "--out", str(out),
                   *_sets("controller.kind=lqr", "controller.weights={R={F1=0.25,F2=0.25}}")])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    assert [p["status"] for p in report["points"]] == ["ok", "invalid", "failed", "invalid"]
    assert report["counts"] == {"ok": 1, "unstable": 0, "failed": 1, "invalid": 2}
    assert report["points"][1]["error"].startswith("plant.params.m")
    assert "R" in report["points"][2]["error"] and report["points"][2]["design"] == "study-lqr"
    assert report["pareto"] == [0]
    # The flown point against its study's campaign flown directly: with three samples the
    # median is the middle one, the 95 % quantile 90 % of the way from it to the largest
    # (h = 0.95 * 2 = 1.9).
    study = load_study(None, SHORT + ("controller.kind=lqr",
                                      "controller.weights={R={F1=0.25,F2=0.25}}"))
    records = campaign.run_task(campaign.plan(study, designs=["study-lqr"]), "study-lqr",
                                [0, 1, 2])
    peaks = sorted(r["metrics"]["peak_deviation_deg"] for r in records)
    metrics = report["points"][0]["metrics"]
    assert metrics["peak_deviation_deg_p50"] == peaks[1]
    assert metrics["peak_deviation_deg_p95"] == pytest.approx(
        peaks[1] + 0.9 * (peaks[2] - peaks[1]), rel=1e-12)
    assert metrics["p_exit_within_tol"] == np.mean(
        [r["metrics"]["exit_error_deg"] <= campaign.EXIT_TOL_DEG for r in records])
    assert report["objectives"] == [f"{m}_p95" for m in ("exit_error_deg", "peak_deviation_deg",
                                                         "peak_position_excursion_m",
                                                         "recovery_time_s")]


def test_a_sweeps_mpc_weights_survive_export_and_rebuild():
    study = load_study(None, SHORT + ("controller.kind=mpc", "controller.horizon=20",
                                      "controller.weights={Q={theta=1e4}, aim=5.0}"))
    plan = campaign.plan(study, designs=["study-mpc"])
    table = plan.designs["study-mpc"]
    q = np.diag(table.extra["weights"]["Q"])
    assert q[2] == 1e4 and q[0] == pytest.approx(1 / 0.07 ** 2)  # x keeps its station default
    assert table.extra["weights"]["aim"] == 5.0
    rebuilt = rebuild(table, build_plant(study), plan.op, study_params=plan.study_params)
    assert rebuilt.gain_table() == table
    with pytest.raises(StudyError, match=r"^controller\.weights\.rate: must be a table"):
        load_study(None, SHORT + ("controller.kind=mpc", "controller.weights.rate=1"))
