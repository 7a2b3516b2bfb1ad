"""MPC benchmark machinery: result layout, the same QP across tools, no timing assertions."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.design.mpc import mpc
from recoilctl.ocp.qp import condense
from recoilctl.validate import bench_mpc
from recoilctl.validate.bench_mpc import (QUICK_STEPS, CvxpyMPC, format_table, problems,
                                          qp_objective, reference_solution, run)

KEYS = ("problem", "method", "median_us", "p99_us", "max_us", "cost")


@pytest.fixture(scope="module")
def result():
    return run(quick=True)


@pytest.fixture(scope="module")
def planar():
    """The quick planar problem's MPC with its shot 30 ms in, and a sample before it."""
    prob = problems(quick=True)[0]
    ctrl = mpc(prob.model, prob.op, rate_hz=prob.rate_hz, horizon=prob.horizon, shots=(0.06,),
               pulse=prob.pulse, recoil_input=prob.recoil_input)
    return prob, ctrl, 0.03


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


def test_objective_matches_the_condensed_qp_and_the_cvxpy_value(planar):
    """Three statements of one objective: :func:`qp_objective` (simulated), the condensed
    QP (up to a constant of the parameters) and the CVXPY problem's value."""
    prob, ctrl, t = planar
    qp, w, f = ctrl.horizon_problem(t)
    assert len(qp.row_sample) and np.ptp(qp.state_weights.reshape(qp.horizon, -1), axis=0).any()
    rng = np.random.default_rng(1)
    x0 = 0.01 * rng.standard_normal(qp.nx)
    u_prev = 0.1 * rng.standard_normal(qp.nu)
    form = condense(qp)
    q, _, _ = form.vectors(x0, u_prev, w, f)
    upper = form.P.toarray()
    hess = upper + np.triu(upper, 1).T
    u1, u2 = (0.3 * rng.standard_normal((qp.horizon, qp.nu)) for _ in range(2))
    dense = [0.5 * u.ravel() @ hess @ u.ravel() + q @ u.ravel() for u in (u1, u2)]
    np.testing.assert_allclose(qp_objective(qp, x0, u_prev, w, f, u1)
                               - qp_objective(qp, x0, u_prev, w, f, u2),
                               dense[0] - dense[1], rtol=1e-9)
    cvx = CvxpyMPC(ctrl)
    u = cvx.solve(t, x0, u_prev)
    np.testing.assert_allclose(cvx.problem.value / cvx.cost_scale,
                               qp_objective(qp, x0, u_prev, w, f, u), rtol=1e-7)


def test_reference_solution_is_what_the_mpc_applies(planar):
    prob, ctrl, t = planar
    qp, w, f = ctrl.horizon_problem(t)
    u, _ = ctrl.step(t, prob.op.x, prob.op.u)
    assert ctrl.stats()["active_set_solves"] == 1  # the pre-spin saturates a rotor
    scale = np.asarray(ctrl.gain_table().extra["input_scale"])
    ref, _ = reference_solution(qp, np.zeros(qp.nx), np.zeros(qp.nu), w, f)
    np.testing.assert_allclose((u - prob.op.u) / scale, ref[0], rtol=0, atol=1e-9)
    cvx = CvxpyMPC(ctrl).solve(t, np.zeros(qp.nx), np.zeros(qp.nu))
    np.testing.assert_allclose(cvx, ref, rtol=0, atol=1e-4)


def test_do_mpc_is_recorded_as_skipped_when_missing(monkeypatch):
    def missing():
        raise ImportError("No module named 'do_mpc'")
    monkeypatch.setattr(bench_mpc, "_import_do_mpc", missing)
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
