"""The QP solvers of ``bench codegen`` on the MPC's own per-phase QPs, exactly where the
closed loop solved one: the project's box QP warm-started as in the loop, DAQP, PIQP and
Clarabel (:mod:`recoilctl.benchmarks.bench_codegen`, whose docstring says how each is timed).
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp

from recoilctl.design.mpc.box_qp import solve_box_qp
from recoilctl.design.mpc.mpc_controller import _FEASIBILITY_TOL, MPCController


SOLVE_REPEATS = 5
"""Calls per QP and solver (each solve's time is their median)."""


DAQP_UPPER, DAQP_LOWER = 1, 3
"""DAQP ``sense`` of a bound active at its upper / lower value (ACTIVE, ACTIVE | LOWER)."""



def median_ns(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    out, times = None, []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        out = fn()
        times.append(time.perf_counter_ns() - start)
    return float(np.median(times)), out



def stats_us(ns: list[float]) -> dict[str, float]:
    us = np.asarray(ns, dtype=float) / 1e3
    if not len(us):
        return {"solves": 0}
    return {"solves": len(us), "median_us": float(np.median(us)),
            "p99_us": float(np.percentile(us, 99)), "max_us": float(us.max())}



def qp_steps(ctrl: MPCController, xs: np.ndarray, zs: np.ndarray, ts: np.ndarray
              ) -> list[dict[str, Any]]:
    """The loop's constrained samples: phase, linear term, bounds, the warm start the loop
    used and the loop's own minimiser (the controller's logic, replayed)."""
    data = ctrl.solver_data()
    out, active = [], None
    for x, z, t in zip(xs, zs, ts):
        ph = data.phases[ctrl.phase(t)]
        n = ph.n_inputs
        s = np.concatenate([x - data.x_trim, (z - data.u_trim) / data.scale_u])
        cand = ph.law[0] @ s + ph.law[1]
        lb, ub = ph.l_c[:n], ph.u_c[:n]
        if np.all(cand >= lb - _FEASIBILITY_TOL) and np.all(cand <= ub + _FEASIBILITY_TOL):
            active = None
            continue
        upper, lower = ((cand > ub, cand < lb) if active is None
                        else (active[0][data.shift], active[1][data.shift]))
        q = ph.q_s @ s + ph.q_c
        res = solve_box_qp(ph.hess, ph.hess_inv, q, lb, ub, upper=upper, lower=lower,
                           max_iter=data.active_set_iterations)
        active = (res.upper, res.lower) if res.u is not None else None
        out.append({"phase": ctrl.phase(t), "q": q, "lb": lb, "ub": ub, "upper": upper,
                    "lower": lower, "u": res.u, "iterations": res.iterations})
    return out



def solvers(ctrl: MPCController, steps: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each solver's times, iterations and agreement with the loop on ``steps``."""
    data = ctrl.solver_data()
    cap = data.active_set_iterations
    results: dict[str, dict[str, Any]] = {}

    def record(name: str, ns: float, u: np.ndarray | None, iterations: int | None,
               ref: np.ndarray) -> None:
        row = results.setdefault(name, {"ns": [], "iterations": [], "err": 0.0})
        row["ns"].append(ns)
        if iterations is not None:
            row["iterations"].append(iterations)
        err = np.inf if u is None else float(np.max(np.abs(u - ref)))
        row["err"] = max(row["err"], err)

    for st in steps:
        ph = data.phases[st["phase"]]
        ns, res = median_ns(lambda: solve_box_qp(
            ph.hess, ph.hess_inv, st["q"], st["lb"], st["ub"], upper=st["upper"],
            lower=st["lower"], max_iter=cap), SOLVE_REPEATS)
        record("box_qp", ns, res.u, res.iterations, st["u"])
    try:
        import daqp
    except ImportError:
        daqp = None
    if daqp is not None:
        models: dict[int, Any] = {}
        for st in steps:
            n = len(st["q"])
            if st["phase"] not in models:
                model = daqp.Model()
                model.setup(data.phases[st["phase"]].hess, st["q"], np.zeros((0, n)), st["ub"],
                            st["lb"], np.zeros(n, dtype=np.int32))
                models[st["phase"]] = model
            model = models[st["phase"]]
            sense = np.where(st["upper"], DAQP_UPPER, np.where(st["lower"], DAQP_LOWER, 0)
                             ).astype(np.int32)

            def solve_daqp() -> tuple:
                model.update(f=st["q"], sense=sense)
                return model.solve()
            ns, (x, _, flag, info) = median_ns(solve_daqp, SOLVE_REPEATS)
            record("daqp", ns, x if flag > 0 else None, int(info["iterations"]), st["u"])
    try:
        import piqp
    except ImportError:
        piqp = None
    if piqp is not None:
        solvers: dict[int, Any] = {}
        for st in steps:
            if st["phase"] not in solvers:
                solver = piqp.DenseSolver()
                solver.settings.eps_abs = solver.settings.eps_rel = 1e-9
                solver.setup(data.phases[st["phase"]].hess, st["q"], x_l=st["lb"],
                             x_u=st["ub"])
                solvers[st["phase"]] = solver
            solver = solvers[st["phase"]]

            def solve_piqp() -> Any:
                solver.update(c=st["q"])
                return solver.solve()
            ns, status = median_ns(solve_piqp, SOLVE_REPEATS)
            ok = status == piqp.PIQP_SOLVED
            record("piqp", ns, solver.result.x.copy() if ok else None,
                   int(solver.result.info.iter), st["u"])
    try:
        import clarabel
    except ImportError:
        clarabel = None
    if clarabel is not None:
        for st in steps:
            n = len(st["q"])
            a = sp.vstack([sp.eye(n), -sp.eye(n)]).tocsc()
            b = np.concatenate([st["ub"], -st["lb"]])
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-9
            p_mat = sp.csc_matrix(np.triu(data.phases[st["phase"]].hess))

            def solve_clarabel() -> Any:
                solver = clarabel.DefaultSolver(p_mat, st["q"], a, b,
                                                [clarabel.NonnegativeConeT(2 * n)], settings)
                return solver.solve()
            ns, sol = median_ns(solve_clarabel, SOLVE_REPEATS)
            ok = str(sol.status) == "Solved"
            record("clarabel", ns, np.asarray(sol.x) if ok else None, int(sol.iterations),
                   st["u"])
    out = {}
    for name, row in results.items():
        it = np.asarray(row["iterations"], dtype=float)
        out[name] = {**stats_us(row["ns"]),
                     "iterations_median": float(np.median(it)) if len(it) else None,
                     "iterations_max": int(it.max()) if len(it) else None,
                     "max_abs_diff": row["err"]}
    return out
