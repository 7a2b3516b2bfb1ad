"""The main job: one reduced run of the default study (``--quick``, to stay within CI time; the
one the suite shares, ``tests/conftest.py``) and the records, exports and report it leaves
behind. The job is called through its own module (:mod:`recoilctl.job.pipeline`,
:mod:`recoilctl.job.run_folder`), no CLI internals."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from recoilctl.cli import command_line as cli
from recoilctl.job import pipeline
from recoilctl.study.build import build_judging, build_plant, design_candidates
from recoilctl.design.export import read_csv, read_json, read_toml, rebuild
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.report import comparison_rows
from recoilctl.study import load_study, study_as_dict
from recoilctl.validate.run import validate_designs

FILES = ("results.json", "metrics.json", "study.json", "versions.json", "report.html",
         "report.md")


@pytest.fixture(scope="module")
def default_run(quick_run):
    """The shared quick run (``tests/conftest.py``): its folder, results and exit status."""
    result = quick_run.result
    return quick_run.folder, result.results(), 1 if result.failed else 0


@pytest.fixture
def own_run(default_run, tmp_path):
    """A copy of the shared run's folder, for a test that changes it."""
    out, results, status = default_run
    return shutil.copytree(out, tmp_path / "run"), results, status


def test_the_default_run_writes_every_record(default_run):
    out, results, status = default_run
    assert status == 0  # unstable thesis configurations are results, not failures
    for name in FILES:
        assert (out / name).is_file()
    assert json.loads((out / "study.json").read_text()) == json.loads(
        json.dumps(study_as_dict(load_study())))
    versions = json.loads((out / "versions.json").read_text())
    assert set(versions) >= {"recoilctl", "casadi", "control", "osqp", "cvxpy"}
    assert set(results["designs"]) >= {"study-pid", "pid-tuned", "lqr", "place", "mpc",
                                       "mpc-no-preview", "thesis-pd-1", "thesis-pid-pdx-6"}
    assert not list(out.rglob("*.tmp"))


def test_report_table_matches_metrics_json_exactly(default_run):
    out, results, _ = default_run
    metrics = json.loads((out / "metrics.json").read_text())["designs"]
    rows = comparison_rows(json.loads((out / "results.json").read_text()))
    assert [r["design"] for r in rows] == list(metrics)
    for row in rows:
        m = metrics[row["design"]]
        for key in ("exit_error_deg", "peak_deviation_deg", "recovery_time_s",
                    "peak_position_excursion_m", "saturation_time_s", "ocp_gap"):
            assert row[key] == m.get(key), (row["design"], key)


def test_every_figure_is_embedded_with_a_caption(default_run):
    out, _, _ = default_run
    html = (out / "report.html").read_text()
    images = re.findall(r'<img[^>]+src="([^"]+)"', html)
    assert len(images) >= 5 and all(src.startswith("data:image/png;base64,") for src in images)
    assert html.count("<figcaption>") == html.count("<figure")
    assert "http" not in re.sub(r'src="data:[^"]+"', "", html)


@pytest.mark.parametrize("design", ["study-pid", "lqr", "place", "mpc"])
def test_exported_gain_tables_round_trip(default_run, design):
    out, _, _ = default_run
    model = build_plant(load_study())
    op = operating_point(model)
    rng = np.random.default_rng(1)
    states = op.x + 0.05 * rng.standard_normal((5, model.nx))
    files = [read(out / "gains" / f"{design}.{ext}")
             for read, ext in ((read_json, "json"), (read_csv, "csv"), (read_toml, "toml"))]
    built = [rebuild(f.table, model, op, study_params=f.study_params) for f in files]
    reference = built[0]
    for ctrl in built[1:]:
        assert ctrl.gain_table().values() == reference.gain_table().values()
        for x in states:
            np.testing.assert_array_equal(ctrl.step(0.0, x, ctrl.initial_internal())[0],
                                          reference.step(0.0, x, reference.initial_internal())[0])
    header = (out / "gains" / f"{design}.h").read_text()
    assert "static const" in header


def test_report_is_rebuilt_from_saved_results_without_simulating(own_run, monkeypatch, capsys):
    out, _, _ = own_run
    before = (out / "report.md").read_text()
    (out / "report.md").unlink()

    def no_simulation(*args, **kwargs):
        raise AssertionError("report must not simulate")

    monkeypatch.setattr("recoilctl.validate.simulate.simulate", no_simulation)
    assert cli.main(["report", str(out)]) == 0
    assert (out / "report.md").read_text() == before


def test_compare_shows_what_changed(default_run, tmp_path, capsys):
    out, _, _ = default_run
    other = tmp_path / "other"
    other.mkdir()
    metrics = json.loads((out / "metrics.json").read_text())
    metrics["designs"]["lqr"]["peak_deviation_deg"] += 1.0
    metrics["designs"]["lqr"]["burst"]["max_tilt_deg"] += 2.0
    metrics["designs"]["lqr"]["requirements"]["meets"] = True
    metrics["designs"]["lqr"]["controller"] = {"solve_time_median_us": 1.0}  # timing: not a change
    metrics["designs"].pop("place")
    (other / "metrics.json").write_text(json.dumps(metrics))
    assert cli.main(["compare", str(out), str(other), "--json"]) == 0
    diff = json.loads(capsys.readouterr().out)
    assert diff["removed"] == ["place"] and diff["added"] == []
    lqr = diff["changed"]["lqr"]
    assert lqr["peak_deviation_deg"]["change"] == pytest.approx(1.0)
    assert lqr["burst.max_tilt_deg"]["change"] == pytest.approx(2.0)
    assert lqr["requirements.meets"] == {"a": False, "b": True}
    assert set(lqr) == {"peak_deviation_deg", "burst.max_tilt_deg", "requirements.meets"}
    assert list(diff["changed"]) == ["lqr"]


def test_bad_run_input_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    assert cli.main(["run", "--out", str(out), "--set", "plant.params.m=-1"]) == 2
    assert not out.exists()
    assert "plant.params.m" in capsys.readouterr().err


def test_reruns_give_the_same_numbers():
    study = load_study(None, ("scenario.trigger_jitter=0.003",))
    model = build_plant(study)
    op = operating_point(model)
    designs = {k: v for k, v in design_candidates(study, model, op, tuned=None).items()
               if k == "study-pid"}
    scenarios = pipeline.run_scenarios(study, model, op, quick=True)
    runs = [validate_designs(model, op, designs, scenarios, build_judging(study))
            for _ in range(2)]
    for name in designs:
        a, b = (json.loads(json.dumps(r[name].as_dict())) for r in runs)
        assert a == b, name


def test_the_studys_own_preview_design_plans_the_shots_it_is_flown_with():
    """The firing-rate search respaces the burst: the study's MPC must plan those shots, not
    the study's own (as every candidate does)."""
    study = load_study(None, ("controller.kind=mpc", "controller.horizon=20",
                              "scenario.trigger_latency=0.001"))
    model = build_plant(study)
    op = operating_point(model)
    factory = design_candidates(study, model, op, tuned=None)["study-mpc"]
    assert study.scenario.shots == (0.5,)
    table = factory((0.8, 1.1), 0.002).gain_table()
    assert table.extra["shots_s"] == [0.8, 1.1] and table.extra["jitter_s"] == 0.002
