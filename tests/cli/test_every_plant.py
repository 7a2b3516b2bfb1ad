"""Every plant through every verb that applies to it (the default planar3dof study is covered
by the other tests): minimal studies, as a new user writes them, with no controller or with
the kind switched on the command line. Nothing reaches stderr: no traceback, no raw library
warning."""

from __future__ import annotations

import json

import pytest

from recoilctl.job import pipeline
from recoilctl.study.build import build_plant
from recoilctl.cli.command_line import main
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study

PLANTS = ("planar6dof", "quad3d", "rig2d")
PID_GAINS = {plant: "controller.gains={kp_theta=2.1, kd_theta=0.42, kp_x=0.48, kd_x=0.51"
             + (", kp_y=19.6, kd_y=10.5}" if plant == "planar6dof" else "}")
             for plant in ("planar6dof", "rig2d")}
"""The default study's gains (the rig has no height loop)."""
OWN_KIND = {"planar6dof": "pid", "quad3d": "pd", "rig2d": "pid"}


@pytest.fixture(params=PLANTS)
def study(request, tmp_path):
    path = tmp_path / f"{request.param}.toml"
    path.write_text(f'[plant]\nmodel = "{request.param}"\n[launcher]\npreset = "thesis-32acp"\n')
    return request.param, str(path)


def run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_linearize_simulate_and_design(study, capsys):
    plant, path = study
    status, out, err = run(capsys, "linearize", path, "--json")
    assert (status, err) == (0, "")
    doc = json.loads(out)
    n = len(doc["states"])
    assert doc["plant"] == plant and not doc["closed_loop"]
    assert all(len(tf["full"]["den"]) == n + 1 for tf in doc["transfer_functions"]
               if tf["full"]["num"] != [0.0])
    status, out, err = run(capsys, "simulate", path, "--json", "--set", "controller.kind=lqr",
                           "--set", "scenario.t_end=1.0")
    assert (status, err) == (0, "")
    metrics = json.loads(out)["metrics"]
    assert metrics["status"] == "ok" and len(metrics["per_shot"]) == 1
    assert metrics["exit_error_deg"] is not None and metrics["peak_deviation_deg"] > 0
    kinds = [OWN_KIND[plant], "lqr", "mpc"]
    gains = ("--set", PID_GAINS.get(plant, "controller.gains={kp=3, kd=4}"))
    for kind in kinds:
        extra = gains if kind == OWN_KIND[plant] else ()
        status, out, err = run(capsys, "design", path, "--json", "--method", kind, *extra)
        assert (status, err) == (0, ""), (kind, err)
        assert json.loads(out)["design"] == kind
    status, _, err = run(capsys, "design", path, "--method",
                         "pd" if plant != "quad3d" else "pid")
    assert status == 2 and err.startswith("recoilctl: error: controller.kind: ")
    assert "does not apply to" in err and len(err.strip().splitlines()) == 1


def test_tune_on_the_pid_plants(study, capsys):
    plant, path = study
    if plant == "quad3d":
        status, _, err = run(capsys, "tune", path, "--set", "controller.kind=pid")
        assert status == 2
        assert err.strip() == ("recoilctl: error: controller.kind: pid does not apply to "
                               "quad3d (it designs for planar3dof, planar6dof, rig2d)")
        return
    status, out, err = run(capsys, "tune", path, "--json", "--set", "controller.kind=pid",
                           "--set", PID_GAINS[plant], "--set", "tuning.grid=8")
    if plant == "rig2d":
        # The printed rig model flutters (thrust tilting with theta): no stable grid point,
        # so no relationship to fit -- said in one line (benchmarks/REPRODUCTION.md discusses it).
        assert status == 2 and len(err.strip().splitlines()) == 1
        assert "fit exists at 0 grid point(s)" in err
        return
    assert (status, err) == (0, "")
    doc = json.loads(out)
    assert doc["plant"] == plant and set(doc["gains"]) >= {"kp_theta", "kd_theta"}


def test_run(study, capsys, tmp_path):
    plant, path = study
    out = tmp_path / "run"
    status, text, err = run(capsys, "run", path, "--quick", "--quiet", "--json", "--out",
                            str(out), "--designs", "lqr,place")
    assert err == ""
    doc = json.loads(text)
    designs = doc["metrics"]["designs"]
    assert designs["lqr"]["status"] == "ok" and designs["lqr"]["peak_deviation_deg"] > 0
    if plant == "rig2d":
        # The damped LQR poles cannot be placed on the rig (error ~80): refused, not faked.
        assert status == 1 and designs["place"]["status"] == "failed"
        assert "misses the requested poles" in designs["place"]["error"]
    else:
        # Placed; on planar6dof (14 states, 2 inputs, kappa_2(V) ~ 1e12) the huge gains
        # diverge on the nonlinear model: a result ("unstable"), not a failure.
        assert status == 0
        assert designs["place"]["status"] == ("unstable" if plant == "planar6dof" else "ok")
    if plant == "quad3d":
        # The launcher sits on the roll axis, 5 cm below: the kick is pitch alone, and the
        # iris's '+' arms give the planar3dof vehicle's pitch authority, so the 3-D limit is
        # the planar one (same study on planar3dof, the same OCP settings of --quick).
        planar = tmp_path / "planar3dof.toml"
        planar.write_text('[plant]\nmodel = "planar3dof"\n[launcher]\npreset = "thesis-32acp"\n'
                          'offset = 0.05\n')
        study = load_study(str(planar))
        model = build_plant(study)
        op = operating_point(model)
        flat = pipeline.physical_limit_of(
            study, model, op, pipeline.run_scenarios(study, model, op, quick=True).single,
            quick=True)
        ocp = doc["metrics"]["ocp"]
        assert ocp["success"] and flat.success
        assert ocp["peak_deviation_deg"] == pytest.approx(flat.peak_deviation_deg, rel=2e-3)
        assert ocp["exit_error_deg"] <= 0.05 + 1e-6
        # The robustness iteration's warning is said once, in the gain table's notes.
        notes = json.loads((out / "gains" / "place.json").read_text())["extra"]["notes"]
        assert any("robustness iteration" in n for n in notes)
    assert (out / "report.html").is_file() and (out / "results.json").is_file()
