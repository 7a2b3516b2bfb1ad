"""Benchmark of the preview MPC's per-step time against CVXPY and do-mpc on the same problems.

Each problem (:mod:`recoilctl.benchmarks.mpc_problems`) goes through one recoil shot in closed
loop on the nonlinear model (:func:`recoilctl.validate.evaluate.evaluate`), the shot known in
advance, with three controllers that solve *the same* horizon QP (:mod:`recoilctl.design.mpc.qp`) at
every sample:

* ``this-project``: :func:`recoilctl.design.mpc.mpc_design.mpc` (precomputed phases, unconstrained
law,
  dense active-set method; OSQP only as its fallback, unused here);
* ``cvxpy``: :class:`~recoilctl.benchmarks.mpc_cvxpy.CvxpyMPC`, one CVXPY problem built once
  with Parameters for everything that changes from sample to sample, solved by CLARABEL;
* ``do-mpc``: :class:`~recoilctl.benchmarks.mpc_do_mpc.DoMPC`, a discrete linear do-mpc model
  of the same sampled dynamics, horizon, weights and bounds, solved by IPOPT (MUMPS).

The timed span is the whole :meth:`~recoilctl.design.controller.Controller.step` of each
controller (phase look-up, parameter update, solve, command), measured by the same wrapper
(:class:`~recoilctl.benchmarks.timing.TimedController`); each controller first makes one
untimed step so that no one-off set-up (CVXPY's compilation) lands in a sample, and each step's
time is its median over :data:`REPEATS` identical closed-loop runs, which filters out the rest
of the machine's interruptions. The answers are compared by
:mod:`recoilctl.benchmarks.mpc_checks`.
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable

import numpy as np

from recoilctl.benchmarks.mpc_baseline import SOLVER_TOL, HorizonController
from recoilctl.benchmarks.mpc_checks import closed_loop_cost, qp_agreement, qp_checks
from recoilctl.benchmarks.mpc_cvxpy import CvxpyMPC
from recoilctl.benchmarks.mpc_do_mpc import DoMPC, import_do_mpc
from recoilctl.benchmarks.mpc_problems import Problem, problems
from recoilctl.benchmarks.timing import TimedController, step_time_statistics
from recoilctl.design.controller import Controller
from recoilctl.design.mpc.mpc_design import mpc
from recoilctl.design.mpc.mpc_controller import MPCController
from recoilctl.validate.evaluate import Evaluation, evaluate
from recoilctl.validate.scenario import Scenario

STEPS, QUICK_STEPS = 200, 24
"""Closed-loop samples of the full and quick runs; the shot is commanded half-way."""
REPEATS = 3
"""Closed-loop runs per method in the full run."""
METHODS = ("this-project", "cvxpy", "do-mpc")
THIS_PROJECT = (
    "recoilctl.design.mpc.mpc_design: precomputed phases, unconstrained law, dense active set")
TARGETS = ({"problem": "planar3dof-lag", "what": "median_us", "at_most": 150.0},
           {"problem": "planar3dof-lag", "what": "p99_us", "at_most": 1000.0},
           {"problem": "quad3d-lag", "what": "median_us", "at_most": 500.0})
"""Per-step time targets of this project's MPC [us]."""
RATIO_TARGETS = {"cvxpy": 10.0, "do-mpc": 30.0}
"""Median speed-up over each tool to reach on every problem."""


def _closed_loop(problem: Problem, controller: Controller, reference: MPCController,
                 scenario: Scenario, repeats: int) -> tuple[dict[str, Any], Evaluation]:
    """One controller through the scenario ``repeats`` times, after one untimed warm-up
    step; each step's time is its median over the repeats (the steps repeat the same work,
    so this filters out interruptions by the rest of the machine). Costs, metrics and
    controller statistics are the first run's; ``solver_median_us`` (the tools' own solver
    time) the median over the runs."""
    timed = TimedController(controller)
    start = time.perf_counter()
    controller.step(0.0, problem.op.x, controller.initial_internal())
    first = time.perf_counter() - start
    runs, stats = [], []
    for i in range(repeats):
        ev_i = evaluate(problem.model, timed, scenario, trim_u=problem.op.u,
                        launcher_direction=problem.launcher_direction)
        runs.append(timed.times_ns)
        stats.append(controller.stats())
        if i == 0:
            ev = ev_i
    times = np.median(np.asarray(runs, dtype=float), axis=0)
    solver = [st["solver_median_us"] for st in stats if "solver_median_us" in st]
    metrics = ev.metrics()
    cost = closed_loop_cost(ev, reference)
    shot = [reference.phase(k / reference.rate_hz) != 0 for k in range(len(times))]
    row = {"steps": len(times), "repeats": repeats,
           **step_time_statistics(times, rate_hz=reference.rate_hz, shot=np.array(shot)),
           "first_step_s": first,
           "cost": cost["cost"], "cost_exit": cost["exit"],
           "peak_deviation_deg": metrics.worst.peak_deviation_deg,
           "exit_error_deg": metrics.worst.exit_error_deg,
           "diverged_at_s": metrics.diverged_at_s, "controller_stats": stats[0]}
    if solver:
        row["solver_median_us"] = float(np.median(solver))
    return row, ev


def run(*, steps: int | None = None, quick: bool = False, repeats: int | None = None
        ) -> dict[str, Any]:
    """Time the three MPCs on both problems (module docstring).

    Parameters
    ----------
    steps : int, optional
        Closed-loop samples per run (default :data:`STEPS`, quick :data:`QUICK_STEPS`); the
        shot is commanded at the sample half-way.
    quick : bool
        Short horizons (:data:`~recoilctl.benchmarks.mpc_problems.QUICK_HORIZON`) and one
        repeat: checks the machinery, times nothing of interest.
    repeats : int, optional
        Closed-loop runs per method (default :data:`REPEATS`, quick 1); each step's time is
        its median over them.

    Returns
    -------
    dict
        ``cases``: one row per problem and method with ``problem``, ``method``, ``backend``,
        ``steps``, ``repeats``, per-step times [us] ``median_us``, ``p99_us``, ``max_us``,
        ``mean_us`` and ``shot_median_us`` (the samples with the shot in view), ``max_at_s``
        (when the slowest step ran [s]), ``cost``
        (:func:`~recoilctl.benchmarks.mpc_checks.closed_loop_cost`) and its ``cost_exit``
        part, ``peak_deviation_deg``, ``exit_error_deg``, ``setup_s`` (build time [s]),
        ``first_step_s`` (the untimed warm-up step [s]), ``controller_stats``,
        ``ratio_vs_this_project``, ``shot_ratio_vs_this_project`` and
        ``p99_ratio_vs_this_project`` (time over this project's) and, for the other tools,
        ``solver_median_us`` (their solver's own time) and ``qp_cost_rel_err`` over
        ``qp_checks`` samples (:func:`~recoilctl.benchmarks.mpc_checks.qp_agreement`); a tool
        that is not installed has only ``problem``, ``method`` and ``skipped``. ``problems``:
        sizes, horizon, rate, shot time. ``targets``: each target with its value and whether
        it is met. ``timing`` and ``environment`` say what was measured where.
    """
    n_steps = steps if steps is not None else (QUICK_STEPS if quick else STEPS)
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 2:
        raise ValueError(f"steps must be an integer >= 2 (got {steps!r})")
    n_repeats = repeats if repeats is not None else (1 if quick else REPEATS)
    if isinstance(n_repeats, bool) or not isinstance(n_repeats, int) or n_repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1 (got {repeats!r})")
    try:
        import_do_mpc()
        have_do_mpc = True
    except ImportError:
        have_do_mpc = False
    cases: list[dict[str, Any]] = []
    described: dict[str, Any] = {}
    for problem in problems(quick=quick):
        scenario = problem.shot_scenario(n_steps)
        shot = scenario.shots[0]
        described[problem.name] = {"plant": problem.model.name, "nx": problem.model.nx,
                                   "nu": problem.model.nu, "horizon": problem.horizon,
                                   "rate_hz": problem.rate_hz, "shot_s": shot,
                                   "t_end_s": scenario.t_end}
        start = time.perf_counter()
        reference = mpc(problem.model, problem.op, rate_hz=problem.rate_hz,
                        horizon=problem.horizon, shots=(shot,), pulse=problem.pulse,
                        recoil_input=problem.recoil_input, weights=problem.weights())
        builders: dict[str, Callable[[], HorizonController]] = {
            "cvxpy": lambda: CvxpyMPC(reference)}
        if have_do_mpc:
            builders["do-mpc"] = lambda: DoMPC(reference)
        setups = {"this-project": time.perf_counter() - start}
        row, ref_ev = _closed_loop(problem, reference, reference, scenario, n_repeats)
        rows = {"this-project": dict(row, backend=THIS_PROJECT)}
        checks = qp_checks(reference, ref_ev, problem.op)
        for method, build in builders.items():
            start = time.perf_counter()
            tool = build()
            setups[method] = time.perf_counter() - start
            rows[method], _ = _closed_loop(problem, tool, reference, scenario, n_repeats)
            rows[method].update(qp_agreement(tool, checks), backend=tool.backend)
        base = rows["this-project"]
        for method in METHODS:
            if method not in rows:
                cases.append({"problem": problem.name, "method": method,
                              "skipped": "not installed"})
                continue
            r = rows[method]
            cases.append({"problem": problem.name, "method": method, **r,
                          "setup_s": setups[method],
                          "ratio_vs_this_project": r["median_us"] / base["median_us"],
                          "shot_ratio_vs_this_project":
                              r["shot_median_us"] / base["shot_median_us"],
                          "p99_ratio_vs_this_project": r["p99_us"] / base["p99_us"]})
    return {"cases": cases, "problems": described, "targets": _targets(cases),
            "quick": quick,
            "repeats": n_repeats,
            "timing": "whole Controller.step per sample (phase look-up, parameter update, "
                      "solve, command), wall clock (perf_counter_ns), each step's median over "
                      f"{n_repeats} closed-loop run(s); one untimed warm-up step",
            "environment": {"cpu_count": os.cpu_count(),
                            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
                            "solver_tol": SOLVER_TOL}}


def _targets(cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each target with the measured value and whether it is met."""
    by = {(c["problem"], c["method"]): c for c in cases if "skipped" not in c}
    out = []
    for target in TARGETS:
        case = by.get((target["problem"], "this-project"))
        if case is not None:
            value = case[target["what"]]
            out.append({"problem": target["problem"], "what": f"this-project {target['what']}",
                        "target": f"<= {target['at_most']:g}", "value": value,
                        "met": value <= target["at_most"]})
    for (name, method), case in sorted(by.items()):
        if method in RATIO_TARGETS:
            need = RATIO_TARGETS[method]
            out.append({"problem": name, "what": f"median speed-up over {method}",
                        "target": f">= {need:g}x", "value": case["ratio_vs_this_project"],
                        "met": case["ratio_vs_this_project"] >= need})
    return out


def format_table(result: dict[str, Any]) -> str:
    """The cases and targets of :func:`run` as a plain-text table: per-step times [us]
    (``shot med``: median over the samples with the shot in view; ``solver``: median of the
    time the tool's solver reported itself), the ``x`` columns time over this project's on
    the same problem, the closed-loop cost, exit error and peak deviation, and the QP
    objective's relative excess over this project's along its trajectory."""
    head = (f"{'problem':<16}{'method':<14}{'median':>9}{'shot med':>10}{'p99':>9}{'max':>9}"
            f"{'solver':>9}{'x median':>10}{'x shot':>8}{'x p99':>7}{'cost':>10}"
            f"{'exit deg':>10}{'peak deg':>10}{'QP rel err':>12}")
    lines = [head, "-" * len(head)]
    for c in result["cases"]:
        if "skipped" in c:
            lines.append(f"{c['problem']:<16}{c['method']:<14}  skipped: {c['skipped']}")
            continue
        err = f"{c['qp_cost_rel_err']:.1e}" if "qp_cost_rel_err" in c else "-"
        solver = f"{c['solver_median_us']:.1f}" if "solver_median_us" in c else "-"
        lines.append(
            f"{c['problem']:<16}{c['method']:<14}{c['median_us']:>9.1f}"
            f"{c['shot_median_us']:>10.1f}{c['p99_us']:>9.1f}{c['max_us']:>9.1f}{solver:>9}"
            f"{c['ratio_vs_this_project']:>10.1f}{c['shot_ratio_vs_this_project']:>8.1f}"
            f"{c['p99_ratio_vs_this_project']:>7.1f}{c['cost']:>10.5g}"
            f"{c['exit_error_deg']:>10.4f}{c['peak_deviation_deg']:>10.3f}{err:>12}")
    backends = {c["method"]: c["backend"] for c in result["cases"] if "backend" in c}
    lines += [""] + [f"{m}: {b}" for m, b in backends.items()]
    lines += [f"timing: {result['timing']}", "", "targets:"]
    for t in result["targets"]:
        mark = "met" if t["met"] else "NOT met"
        lines.append(f"  {t['problem']:<16}{t['what']:<34}{t['target']:>10}"
                     f"{t['value']:>12.4g}  {mark}")
    return "\n".join(lines)
