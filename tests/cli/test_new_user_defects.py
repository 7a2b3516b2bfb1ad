"""Regression tests for what a new user hit off the default study: a simulation without shots,
a study without a launcher or a rate, switching the design kind from the command line, a
message that ended in an empty list, and an interrupted run."""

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

from recoilctl.cli.command_line import main
from recoilctl.study import DEFAULT_RATE_HZ, StudyError, load_study


def run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_a_simulation_without_shots_judges_the_whole_run(capsys):
    """The thesis's reference case: recovery from an initial pitch rate, nothing fired."""
    status, out, err = run(capsys, "simulate", "--json", "--set", "scenario.shots=[]",
                           "--set", "scenario.initial={theta_dot=1.745}")
    assert status == 0, err
    doc = json.loads(out)
    m = doc["metrics"]
    assert m["status"] == "ok" and m["per_shot"] == [] and m["burst"] is None
    assert m["exit_error_deg"] is None and m["summary"]["n_shots"] == 0
    # The same numbers straight from the emitted trajectory (aim: level; 0.5 deg, 5 deg/s).
    t = np.array(doc["t"])
    theta = np.degrees(np.array(doc["states"]["theta"]))
    rate = np.degrees(np.array(doc["states"]["theta_dot"]))
    assert m["peak_deviation_deg"] == pytest.approx(np.max(np.abs(theta)), rel=1e-9)
    bad = np.flatnonzero((np.abs(theta) > 0.5) | (np.abs(rate) > 5.0))
    assert m["recovery_time_s"] == pytest.approx(t[bad[-1] + 1], abs=1e-12)
    x, y = np.array(doc["states"]["x"]), np.array(doc["states"]["y"])
    assert m["peak_position_excursion_m"] == pytest.approx(
        np.max(np.hypot(x - x[0], y - y[0])), rel=1e-9)
    status, out, _ = run(capsys, "simulate", "--set", "scenario.shots=[]",
                         "--set", "scenario.initial={theta_dot=1.745}")
    assert status == 0 and "no shots: peak deviation" in out


def test_a_study_without_launcher_linearises_and_has_a_default_rate(tmp_path, capsys):
    path = tmp_path / "bare.toml"
    path.write_text('[plant]\nmodel = "planar3dof"\n[controller]\nkind = "lqr"\n')
    study = load_study(path)
    assert study.launcher is None and study.scenario.shots == ()
    assert study.controller.rate_hz == DEFAULT_RATE_HZ == 250.0
    status, out, err = run(capsys, "linearize", str(path), "--json")
    assert status == 0, err
    assert json.loads(out)["closed_loop"] is True
    status, out, err = run(capsys, "simulate", str(path), "--set",
                           "scenario.initial={theta=0.1}", "--set", "scenario.t_end=1.0")
    assert status == 0, err


def test_a_shot_without_launcher_says_what_is_missing(tmp_path):
    path = tmp_path / "unarmed.toml"
    path.write_text('[plant]\nmodel = "planar3dof"\n[scenario]\nshots = [0.5]\n')
    with pytest.raises(StudyError, match=r"^launcher: missing section \[launcher\] \(the "
                                         r"scenario fires at 0.5 s"):
        load_study(path)


def test_switching_the_kind_on_the_command_line_leaves_the_old_kinds_gains(capsys):
    status, out, err = run(capsys, "simulate", "--json", "--set", "controller.kind=mpc",
                           "--set", "scenario.t_end=1.0")
    assert status == 0, err
    assert json.loads(out)["controller"]["design"] == "mpc"
    # Gains given for the new kind, which takes none, are still an error, and say so.
    status, _, err = run(capsys, "simulate", "--set", "controller.kind=mpc",
                         "--set", "controller.gains.kp_theta=3")
    assert status == 2
    assert err.strip() == ("recoilctl: error: controller.gains.kp_theta: kind 'mpc' takes no "
                           "gains (its design follows from its own settings)")
    # The file's own keys of the new kind stay (and a pid gain stays a pid gain).
    study = load_study(None, ("controller.kind=pid",))
    assert study.controller.gains["kp_theta"] == 2.1


@pytest.mark.parametrize("overrides", [
    ("controller.kind=mpc", "controller.gains.kp_theta=3"),
    ("controller.kind=lqr", "controller.weights={S={x=1}}"),
    ("controller.kind=pd", "controller.preset=thesis-pd-1"),
    ("plant.params.mass=1",),
])
def test_no_message_ends_in_an_empty_list(overrides):
    with pytest.raises(StudyError) as err:
        load_study(None, overrides)
    message = str(err.value)
    assert not message.rstrip(")").rstrip().endswith(("of", "of ,", "one of")), message
    assert "()" not in message and "of )" not in message


@pytest.mark.parametrize("after_s, quick", [(1.0, ["--quick"]), (12.0, [])])
def test_an_interrupted_run_stops_promptly_and_leaves_no_run_folder(tmp_path, after_s, quick):
    """Ctrl-C during the imports (which lose a SIGINT) or deep in the designs' simulations
    (where CVODES takes it for a failed step, or recovers from it): 12 s into the full run,
    which validates the designs from about 1 s to 30 s on two cores (a quick run can be over
    by then)."""
    out = tmp_path / "run"
    script = Path(sys.executable).with_name("recoilctl")
    proc = subprocess.Popen([str(script), "run", *quick, "--quiet", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    time.sleep(after_s)
    assert proc.poll() is None, proc.communicate()
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert time.monotonic() - sent < 15.0  # the imports finish, then it stops
    assert err.strip().splitlines()[-1] == "recoilctl: interrupted; nothing was written"
    assert "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []
