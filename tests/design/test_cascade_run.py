"""cascade-ff through the main job (the suite's shared ``run --quick`` of the default study,
``tests/conftest.py``): it keeps the recoil feed-forward's benefit over the plain cascade it
plays on, the run folder holds both designs as PX4 and ArduPilot files that validate, the
profile as CSV and C, and the report says how much of the benefit is kept."""

from __future__ import annotations

import json

import numpy as np
import pytest

from recoilctl.study.build import build_plant
from recoilctl.design.autopilot.ranges import check_ranges
from recoilctl.design.export import read_json, rebuild
from recoilctl.design.autopilot.ardupilot_params import from_ardupilot
from recoilctl.design.autopilot.px4_params import from_qgc
from recoilctl.study import load_study


@pytest.fixture(scope="module")
def run(quick_run):
    """The shared quick run's exit status (as ``recoilctl run`` gives it) and folder."""
    return 1 if quick_run.result.failed else 0, quick_run.folder


def test_cascade_ff_keeps_the_feed_forward_benefit(run):
    status, out = run
    assert status == 0
    metrics = json.loads((out / "metrics.json").read_text())["designs"]
    plain, ff = metrics["cascade"], metrics["cascade-ff"]
    assert plain["status"] == ff["status"] == "ok"
    assert ff["peak_deviation_deg"] <= plain["peak_deviation_deg"] / 3
    assert ff["exit_error_deg"] <= 0.05
    assert "Recoil feed-forward on the autopilot's cascade" in (out / "report.md").read_text()


def test_run_folder_has_loadable_autopilot_files(run):
    _, out = run
    folder = out / "autopilot"
    index = json.loads((folder / "index.json").read_text())
    assert set(index) == set(json.loads((out / "metrics.json").read_text())["designs"])
    for name in ("cascade", "cascade-ff"):
        px4 = from_qgc((folder / f"{name}.px4.params").read_text())
        ardu = (folder / f"{name}.ardupilot.param").read_text()
        check_ranges(px4.values, "px4")
        check_ranges(from_ardupilot(ardu).values, "ardupilot")
        assert px4.values["MC_PITCH_P"] > 0 and "MC_PITCHRATE_P" in px4.values
        assert index[name]["px4"]["files"][0] == f"{name}.px4.params"
    mavparm = pytest.importorskip("pymavlink.mavparm")
    loaded = mavparm.MAVParmDict()
    assert loaded.load(str(folder / "cascade-ff.ardupilot.param"), use_excludes=False)
    assert "ATC_RAT_PIT_P" in loaded
    rows = (folder / "cascade-ff.px4.ff.csv").read_text().splitlines()
    assert rows[1] == "t_s,thrust,torque_pitch"
    times = np.array([float(r.split(",")[0]) for r in rows[2:]])
    np.testing.assert_allclose(np.diff(times), 1 / 250.0, rtol=1e-6)
    assert times[0] == pytest.approx(-60 / 250.0)
    header = (folder / "cascade-ff.px4.ff.h").read_text()
    assert "static const float cascade_ff_px4_ff[CASCADE_FF_PX4_FF_SAMPLES]" in header
    assert f"#define CASCADE_FF_PX4_FF_SAMPLES {len(times)}" in header


def test_cascade_ff_gain_table_rebuilds_with_its_profile(run):
    _, out = run
    doc = read_json(out / "gains" / "cascade-ff.json")
    model = build_plant(load_study())
    ctrl = rebuild(doc.table, model, study_params=doc.study_params)
    assert ctrl.kind == "cascade-ff" and ctrl.feedforward is not None
    assert ctrl.gain_table().values() == doc.table.values()
    np.testing.assert_array_equal(ctrl.feedforward.values,
                                  np.asarray(doc.table.extra["feedforward"]["values"]))
