"""``recoilctl bench campaign``: the machinery with tiny counts, the paths' agreement, the
executors' identical records, ratios made of the measured numbers, and its JSON."""

from __future__ import annotations

import json

import pytest

from recoilctl.benchmarks import bench_campaign
from recoilctl.study import load_study


@pytest.fixture(scope="module")
def result():
    return bench_campaign.run(load_study(), samples=4, mpc_samples=2, cvodes=1,
                              agreement_samples=2)


def test_the_paths_agree_within_the_stated_tolerances(result):
    assert set(result["agreement"]) == {"study-pid", "mpc"}
    for check in result["agreement"].values():
        assert check["not_flown"] == check["flown_by_one_path"] == 0
        assert len(check["rows"]) == check["samples"] == 2
        for row in check["rows"]:
            fast, ref = row["batch"], row["cvodes"]
            assert fast["status"] == ref["status"] == "ok"
            assert abs(fast["exit_error_deg"] - ref["exit_error_deg"]) <= 1e-3
            for name in ("peak_deviation_deg", "recovery_time_s", "peak_position_excursion_m"):
                assert fast[name] == pytest.approx(ref[name], rel=1e-2), name
        assert check["all_passed"] == 2 and check["status_mismatches"] == 0
        for name, m in check["metrics"].items():
            assert (m["passed"], m["failed"]) == (2, 0), name
            diffs = [abs(r["batch"][name] - r["cvodes"][name]) for r in check["rows"]]
            assert m["max_abs_diff"] == max(diffs)


def test_every_executor_flies_the_same_records(result):
    batch = [r for r in result["rows"] if r["path"] == "batch" and r["design"] == "study-pid"]
    assert [(r["executor"], r["workers"]) for r in batch] == [
        ("processes", 1), ("processes", 2), ("dask", 2), ("serial", 1)]
    assert all(r["failed"] == 0 and r["samples"] == 4 for r in batch)
    assert all(r["identical_to_serial"] and r["workers_ready"] == r["workers"]
               for r in batch[:3])
    plan = bench_campaign.campaign.plan(load_study(), designs=["study-pid"])
    rows = {kind: bench_campaign.timed_campaign(plan, "study-pid", samples=3, kind=kind,
                                                workers=1) for kind in ("serial", "processes")}
    assert rows["serial"][1] == rows["processes"][1]
    assert [r["sample"] for r in rows["serial"][1]] == [0, 1, 2]
    assert all("metrics" in r for r in rows["serial"][1])


def test_ratios_and_targets_come_from_the_measured_rows(result):
    rows = {(r["path"], r["design"], r.get("executor"), r.get("workers")): r
            for r in result["rows"]}
    for row in rows.values():
        assert row["samples_per_s"] == pytest.approx(row["samples"] / row["seconds"])
    cvodes = rows["cvodes", "study-pid", None, None]
    serial = rows["batch", "study-pid", "serial", 1]
    one, two = rows["batch", "study-pid", "processes", 1], rows["batch", "study-pid",
                                                                 "processes", 2]
    dask, mpc = rows["batch", "study-pid", "dask", 2], rows["batch", "mpc", "processes", 2]
    r = result["ratios"]
    for design in ("study-pid", "mpc"):
        assert r["batch_over_cvodes"][design] == rows["batch", design, "serial", 1][
            "samples_per_s"] / rows["cvodes", design, None, None]["samples_per_s"]
    assert r["batch_over_cvodes"]["study-pid"] == serial["samples_per_s"] / cvodes[
        "samples_per_s"]
    assert r["scaling_2_over_1"] == one["seconds"] / two["seconds"]
    assert r["dask_over_processes"] == dask["seconds"] / two["seconds"]
    assert r["dask_overhead_ms_per_sample"] == pytest.approx(
        (dask["seconds"] - two["seconds"]) / 4 * 1e3)
    assert r["dask_startup_s"] == dask["startup_s"] > 0
    targets = {t["what"]: t for t in result["targets"]}
    assert targets["pid_campaign_wall_s"]["value"] == pytest.approx(two["seconds"] * 250)
    assert targets["mpc_campaign_wall_s"]["value"] == pytest.approx(mpc["seconds"] * 500)
    assert targets["pid_campaign_wall_s"]["extrapolated"]
    for t in targets.values():
        bound = float(t["target"].split()[1])
        assert t["measured_over_target"] == pytest.approx(t["value"] / bound)
        assert t["met"] == (t["value"] <= bound if t["target"].startswith("<=")
                            else t["value"] >= bound)
    assert [bound for bound in (float(t["target"].split()[1]) for t in result["targets"])] == [
        15.0, 40.0, 90.0, 1.7, 1.15]


def test_json_round_trips_and_the_table_shows_every_row(result):
    assert json.loads(json.dumps(result, allow_nan=False)) == result
    table = bench_campaign.format_table(result)
    assert table.count("batch, ") == 6 and table.count("CVODES reference") == 2
    assert table.count("measured/target") == 5 and "(extrapolated)" in table
    assert "2 of 2 samples agree in every metric" in table


def test_counts_must_be_positive_integers():
    with pytest.raises(ValueError, match="samples must be a positive integer"):
        bench_campaign.run(load_study(), samples=0)
