"""``run --campaign N``: the run's designs flown in sampled worlds, the report's robustness
section, and the robust verdict."""

from __future__ import annotations

import json

import numpy as np
import pytest

from recoilctl import campaign
from recoilctl.campaign import robustness
from recoilctl.cli.command_line import main
from recoilctl.report.blocks import Figure, Table
from recoilctl.report.robustness_section import robustness_blocks
from recoilctl.report.robustness_figures import robustness_figure
from recoilctl.study import load_study
from recoilctl.validate.requirements import sample_check

SHORT = ("scenario.t_end=1.5", "scenario.shots=[0.5]")


@pytest.fixture(scope="module")
def assessed():
    study = load_study(None, SHORT)
    tables = dict(campaign.plan(study, designs=("study-pid", "lqr")).designs)
    return study, tables, robustness.assess(study, {**tables, "unbuilt": None}, samples=6)


def test_the_campaign_summary_is_what_the_samples_flown_one_by_one_give(assessed):
    study, tables, robust = assessed
    assert robust.skipped == {"unbuilt": "no gain table (the design failed to build)"}
    plan = campaign.plan_of(study, tables)
    for name in tables:
        records = campaign.run_task(plan, name, list(range(6)))
        flown = [r["metrics"] for r in records]
        assert robust.designs[name]["p_meets_tolerances"] == pytest.approx(
            np.mean([sample_check(study.requirements, m).meets for m in flown]))
        assert robust.values[name]["peak_deviation_deg"] == [m["peak_deviation_deg"]
                                                             for m in flown]
        worst = [w["metrics"]["peak_deviation_deg"] for w in robust.worst[name]]
        assert worst == sorted((m["peak_deviation_deg"] for m in flown), reverse=True)
        assert robust.worst[name][0]["draw"] == records[robust.worst[name][0]["sample"]]["draw"]
    best = robust.best
    assert all(robust.designs[best]["p_meets_tolerances"] >= s["p_meets_tolerances"]
               for s in robust.designs.values())
    assert json.loads(json.dumps(robust.as_dict(), allow_nan=False))["samples"] == 6


def test_meeting_the_tolerances_needs_a_held_design_a_recovery_an_exit_on_aim_and_station():
    study = load_study(None, SHORT)

    def meets(metrics):
        return sample_check(study.requirements, metrics).meets

    good = {"status": "ok", "settled": True, "exit_error_deg": 0.04,
            "peak_station_excursion_m": 0.29, "max_tilt_deg": 19.0}
    assert meets(good)
    assert not meets({**good, "exit_error_deg": 0.06})
    assert not meets({**good, "settled": False})
    assert not meets({k: v for k, v in good.items() if k != "settled"})
    assert not meets({**good, "status": "diverged"})
    assert not meets({**good, "exit_error_deg": None})
    assert not meets({**good, "peak_station_excursion_m": 0.31})
    assert not meets({**good, "max_tilt_deg": 20.5})


def test_the_robustness_section_shows_the_verdict_the_distributions_and_the_worst(assessed):
    _, tables, robust = assessed
    results = {"designs": {n: {} for n in tables}, "verdict": {"best": "lqr"},
               "robustness": robust.as_dict()}
    blocks = robustness_blocks(results)
    assert robust.text in blocks[1].text and "Nominal verdict: lqr" in blocks[1].text
    assert any(isinstance(b, Figure) and b.name == "robustness" for b in blocks)
    worst = [b for b in blocks if isinstance(b, Table) and b.csv is not None]
    assert [b.csv.path for b in worst] == ["tables/worst_study-pid.csv", "tables/worst_lqr.csv"]
    assert len(worst[0].rows) == 6
    fig = robustness_figure(results)
    axes = fig.axes[:4]
    assert [a.get_xlabel() for a in axes] == ["exit error [deg]", "peak deviation [deg]",
                                              "position excursion [m]", "recovery [s]"]
    peak = {line.get_label(): line for line in axes[1].get_lines()}
    assert set(peak) == set(tables)
    # Each curve is the empirical CDF of that design's flown values: it steps at the sorted
    # peaks and reaches 1 (every sample has a peak).
    xs, ys = peak["lqr"].get_data()
    assert list(xs) == sorted(robust.values["lqr"]["peak_deviation_deg"]) and ys[-1] == 1.0
    assert robustness_blocks({"designs": {}}) == []


def test_run_refuses_a_campaign_without_samples(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--campaign", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["recoilctl: error: --campaign: give at least 1 sample (got 0)"]
    assert not out.exists()


def test_run_with_a_campaign_writes_the_section_and_report_rebuilds_it(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(["run", "--quick", "--quiet", "--json", "--designs", "lqr", "--campaign", "3",
                   "--executor", "serial", "--out", str(out)])
    printed = json.loads(capsys.readouterr().out)
    assert status == 0
    results = json.loads((out / "results.json").read_text())
    assert results["robustness"]["samples"] == 3
    assert printed["robust_verdict"] == results["robustness"]["verdict"]
    assert (out / "figures" / "robustness.png").is_file()
    page = (out / "report.md").read_text()
    assert "## Robustness: 3 sampled worlds per design" in page
    (out / "report.md").unlink()
    assert main(["report", str(out)]) == 0
    assert (out / "report.md").read_text() == page
