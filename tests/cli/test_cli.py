"""The command line: JSON contracts of ``linearize`` and ``simulate``, and exit statuses."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from recoilctl.cli.command_line import main


def run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_entry_point_prints_json_for_the_default_study():
    proc = subprocess.run([sys.executable, "-m", "recoilctl.cli", "linearize", "--json"],
                          capture_output=True, text=True, timeout=300, check=True)
    doc = json.loads(proc.stdout)
    assert doc["plant"] == "planar3dof"
    assert proc.stderr == ""


def test_linearize_json_contract(capsys):
    status, out, _ = run(capsys, "linearize", "--json")
    assert status == 0
    doc = json.loads(out)
    for key in ("plant", "states", "inputs", "disturbances", "outputs", "A", "B", "E", "C",
                "D", "transfer_functions"):
        assert key in doc
    n = len(doc["states"])
    assert doc["states"][:6] == ["x", "y", "theta", "x_dot", "y_dot", "theta_dot"]
    assert doc["inputs"] == doc["disturbances"] == ["F3", "F4", "tau"]
    assert np.shape(doc["A"]) == (n, n) and np.shape(doc["B"]) == (n, 3)
    assert np.shape(doc["C"]) == (3, n) and np.shape(doc["D"]) == (3, 3)
    assert len(doc["transfer_functions"]) == 9
    char = np.poly(np.array(doc["A"]))
    for tf in doc["transfer_functions"]:
        assert set(tf) >= {"input", "output", "full", "minimal", "second_order"}
        if tf["full"]["num"] != [0.0]:
            np.testing.assert_allclose(tf["full"]["den"], char, rtol=1e-8, atol=1e-8)
    fits = {(tf["input"], tf["output"]): tf["second_order"] for tf in doc["transfer_functions"]}
    assert set(fits[("F3", "y")]) == {"gain", "wn", "zeta", "wd", "fit_error"}


def test_set_override_reaches_the_linear_model(capsys):
    _, out, _ = run(capsys, "linearize", "--json", "--set", "plant.params.m=2.5")
    doc = json.loads(out)
    row = doc["states"].index("x_dot")
    assert doc["E"][row][doc["disturbances"].index("F4")] == pytest.approx(1 / 2.5, rel=1e-12)


def test_open_loop_quad_study_linearizes(tmp_path, capsys):
    path = tmp_path / "quad.toml"
    path.write_text('[plant]\nmodel = "quad3d"\n[launcher]\npreset = "thesis-32acp"\n'
                    'position = [0.0, 0.0, -0.05]\ndirection = [1.0, 0.0, 0.0]\n')
    status, out, _ = run(capsys, "linearize", str(path), "--json")
    assert status == 0
    doc = json.loads(out)
    assert doc["states"][:12] == ["x", "y", "z", "phi", "theta", "psi", "x_dot", "y_dot",
                                  "z_dot", "p", "q", "r"]
    assert doc["inputs"] == ["gamma1", "gamma2", "gamma3", "gamma4"]
    assert doc["disturbances"] == ["R"]
    a = np.array(doc["A"])
    g = 9.81
    s = doc["states"]
    # hover: x_ddot = g*theta, y_ddot = -g*phi (Z-Y-X angles, z up)
    assert a[s.index("x_dot"), s.index("theta")] == pytest.approx(g, rel=1e-12)
    assert a[s.index("y_dot"), s.index("phi")] == pytest.approx(-g, rel=1e-12)
    assert all(tf["second_order"] is None for tf in doc["transfer_functions"])


def test_simulate_json_contract(capsys):
    status, out, _ = run(capsys, "simulate", "--json", "--set", "scenario.t_end=1.5")
    assert status == 0
    doc = json.loads(out)
    assert set(doc) >= {"t", "states", "controls", "shots", "metrics"}
    m = doc["metrics"]
    for key in ("exit_error_deg", "peak_deviation_deg", "recovery_time_s",
                "recovery_time_inner_s", "peak_position_excursion_m", "saturation_time_s"):
        assert key in m
    assert len(doc["t"]) == len(doc["states"]["theta"]) == 1501
    theta = np.array(doc["states"]["theta"])
    assert m["peak_deviation_deg"] == pytest.approx(np.degrees(np.max(np.abs(theta))),
                                                    rel=1e-9)


def test_burst_of_n_shots_gives_n_metric_rows(capsys):
    status, out, _ = run(capsys, "simulate", "--json", "--set", "scenario.shots=[]",
                         "--set", "scenario.burst={start=0.2, count=4, interval=0.3}",
                         "--set", "scenario.t_end=1.5", "--set", "scenario.output_dt=0.002")
    assert status == 0
    m = json.loads(out)["metrics"]
    assert len(m["per_shot"]) == 4
    assert m["burst"]["n_shots"] == 4


def test_unstable_gains_exit_2_with_one_line(capsys):
    status, out, err = run(capsys, "simulate", "--set", "controller.gains.kp_theta=-1")
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and "unstable" in err


@pytest.mark.parametrize("argv", [["frobnicate"], ["linearize", "--bogus"], [],
                                  ["linearize", "--set", "nonsense"]])
def test_usage_errors_exit_2_with_one_line(capsys, argv):
    status, out, err = run(capsys, *argv)
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("recoilctl: ")


STUDIES = __import__("pathlib").Path(__file__).parent / "studies"


def test_fig314_study_prints_the_thesis_transfer_function(capsys):
    _, out, _ = run(capsys, "linearize", str(STUDIES / "thesis_fig314.toml"), "--json")
    tf = {(t["input"], t["output"]): t for t in json.loads(out)["transfer_functions"]}
    entry = tf[("tau", "theta")]
    # thesis Fig. 3.14, printed to 4 significant digits
    np.testing.assert_allclose(entry["full"]["den"],
                               [1, 9.905, 84.34, 343.4, 976.3, 1684, 2406], rtol=6e-4)
    np.testing.assert_allclose(entry["full"]["num"], [0.1, 0.4905, 0.981, 0, 0], atol=1e-9)
    assert len(entry["minimal"]["den"]) == 5


def test_quad_pd_study_simulates(capsys):
    status, out, _ = run(capsys, "simulate", str(STUDIES / "quad3d_pd.toml"), "--json",
                         "--set", "scenario.t_end=1.0")
    assert status == 0
    doc = json.loads(out)
    assert doc["controller"]["design"] == "pd"
    assert set(doc["controls"]) == {"gamma1", "gamma2", "gamma3", "gamma4"}
    theta = np.array(doc["states"]["theta"])
    # the kick pitches the nose down (positive theta about body y) before the PD recovers
    assert theta.max() > np.radians(5) and doc["metrics"]["status"] == "ok"


def test_tune_prints_tables_and_gains_that_the_confirmation_checks(capsys):
    status, out, _ = run(capsys, "tune", "--json", "--set", "tuning.grid=12")
    assert status == 0
    doc = json.loads(out)
    assert len(doc["grid"]["kp_theta"]) == len(doc["grid"]["kd_theta"]) == 12
    zeta = doc["tables"]["zeta"]["exact"]
    assert len(zeta) == 13 and len(zeta[0]) == 13  # header row/column + 12 x 12
    gains = doc["gains"]
    assert gains["kp_theta"] > 0 and gains["kd_theta"] > 0
    assert gains["kp_x"] == 0.48  # the x loop is restored after the attitude-only sweep
    assert doc["confirmation"]["nonlinear_least_squares"]["zeta"] > 0


def test_tune_rejects_a_study_without_pid(capsys, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[plant]\nmodel = "planar3dof"\n[launcher]\npreset = "thesis-32acp"\n')
    status, out, err = run(capsys, "tune", str(path))
    assert status == 2 and "controller.kind" in err


@pytest.mark.parametrize("setting, message", [
    ("tuning.grid=1", "tuning.grid: must be an integer from 3 to 400"),
    ("tuning.kp_theta=[2, 1]", "tuning.kp_theta: low must be below high"),
    ("tuning.method='guess'", "tuning.method"),
])
def test_bad_tuning_settings(capsys, setting, message):
    status, _, err = run(capsys, "tune", "--set", setting)
    assert status == 2 and message in err


def test_bench_tune_reports_timings_and_the_ratio(capsys):
    status, out, _ = run(capsys, "bench", "tune", "--json", "--grid", "10")
    assert status == 0
    doc = json.loads(out)
    assert doc["points"] == 100 and doc["seconds"] > 0
    assert doc["speedup"] == pytest.approx(doc["baseline_seconds_estimate"] / doc["seconds"])


@pytest.mark.parametrize("method, n_gains", [(None, 9), ("lqr", 16)])
def test_design_prints_the_gain_table(capsys, method, n_gains):
    argv = ["design", "--json"] + (["--method", method] if method else [])
    status, out, _ = run(capsys, *argv)
    assert status == 0
    doc = json.loads(out)
    assert len(doc["gains"]) == n_gains
    assert all({"name", "value", "unit", "multiplies"} <= set(g) for g in doc["gains"])
    assert doc["operating_point"]["u"]["F1"] == pytest.approx(2.18 * 9.81 / 2)


def test_design_place_takes_the_methods_own_keys(capsys):
    poles = "[-50,-50,-12,-12,[-4,3],[-4,-3],-2,-2.5]"
    status, out, _ = run(capsys, "design", "--json", "--method", "place",
                         "--set", f"controller.poles={poles}")
    assert status == 0
    assert json.loads(out)["design"] == "place"
    status, _, err = run(capsys, "design", "--method", "place")
    assert status == 2 and "controller.poles: missing" in err
