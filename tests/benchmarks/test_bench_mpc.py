"""MPC benchmark run: result layout, the tools' agreement, the table; no timing assertions."""

from __future__ import annotations

import pytest

from recoilctl.benchmarks import bench_mpc
from recoilctl.benchmarks.bench_mpc import QUICK_STEPS, format_table, run
from recoilctl.benchmarks.mpc_problems import problems

KEYS = ("problem", "method", "median_us", "p99_us", "max_us", "cost")


@pytest.fixture(scope="module")
def result():
    return run(quick=True)


def test_every_problem_and_method_has_a_case_with_the_keys(result):
    cases = result["cases"]
    assert {(c["problem"], c["method"]) for c in cases} == {
        (p, m) for p in ("planar3dof-lag", "quad3d-lag") for m in bench_mpc.METHODS}
    for case in cases:
        if case.get("skipped"):
            assert case["method"] == "do-mpc" and case["skipped"] == "not installed"
            continue
        assert set(KEYS) <= set(case)
        assert 0 < case["median_us"] <= case["p99_us"] <= case["max_us"]
        assert case["steps"] == QUICK_STEPS + 1
        assert case["cost"] > 0 and case["controller_stats"].get("fallbacks", 0) == 0
        assert case["controller_stats"].get("failures", 0) == 0
        if case["method"] != "this-project":
            assert 0 < case["solver_median_us"] < case["max_us"]
    this = {c["problem"]: c for c in cases if c["method"] == "this-project"}
    for case in cases:
        if not case.get("skipped"):
            assert case["ratio_vs_this_project"] == pytest.approx(
                case["median_us"] / this[case["problem"]]["median_us"], rel=1e-12)
    assert result["problems"]["quad3d-lag"]["nx"] == 16
    assert result["problems"]["planar3dof-lag"]["nu"] == 2


def test_cvxpy_reaches_this_projects_qp_cost(result):
    """Same QP data along this project's trajectory: the objectives agree to the solvers'
    tolerance, and so the closed loops and their costs agree."""
    cvx = {c["problem"]: c for c in result["cases"] if c["method"] == "cvxpy"}
    this = {c["problem"]: c for c in result["cases"] if c["method"] == "this-project"}
    for name, case in cvx.items():
        assert case["qp_checks"] >= 5
        assert case["qp_cost_rel_err"] <= 1e-4
        assert case["cost"] == pytest.approx(this[name]["cost"], rel=1e-4)


def test_do_mpc_is_recorded_as_skipped_when_missing(monkeypatch):
    def missing():
        raise ImportError("No module named 'do_mpc'")
    monkeypatch.setattr(bench_mpc, "import_do_mpc", missing)
    planar_only = problems(quick=True)[:1]
    monkeypatch.setattr(bench_mpc, "problems", lambda quick: planar_only)
    out = run(quick=True, steps=4, repeats=2)
    skipped = [c for c in out["cases"] if c["method"] == "do-mpc"]
    assert skipped == [{"problem": "planar3dof-lag", "method": "do-mpc",
                        "skipped": "not installed"}]
    assert all(c["steps"] == 5 and c["repeats"] == 2 for c in out["cases"] if "skipped" not in c)
    assert "skipped: not installed" in format_table(out)


def test_table_shows_every_case_and_target(result):
    table = format_table(result)
    for case in result["cases"]:
        if not case.get("skipped"):
            assert f"{case['ratio_vs_this_project']:.1f}" in table
    assert table.count("\n  ") == len(result["targets"]) and "median speed-up over cvxpy" in table
    assert {t["met"] for t in result["targets"]} <= {True, False}


@pytest.mark.parametrize("kw, message", [(dict(steps=1), "steps"), (dict(steps=2.5), "steps"),
                                        (dict(steps=True), "steps"),
                                        (dict(repeats=0), "repeats")])
def test_bad_options_raise(kw, message):
    with pytest.raises(ValueError, match=message):
        run(quick=True, **kw)
