"""The dual active-set box QP's C (:mod:`recoilctl.design.mpc.mpc_c_dual`, the active-space
form) against the box QP the generated MPC runs (:mod:`recoilctl.design.mpc.mpc_c_linalg`)
and DAQP, on the MPC's own QPs of each study of :data:`CASES`: the tuned quad3d off-axis
station study (``benchmarks/studies/quad3d_offaxis_station.toml``: horizon 80, 320
variables, many bounds held) and the built-in default planar study with its station-keeping
``mpc`` (small QPs, few bounds held, where the existing method is expected to win).

Each study's single shot is flown in closed loop with its Python MPC and the QPs collected
where the loop solved one (:func:`recoilctl.benchmarks.codegen_qp_peers.qp_steps`: the
phase's QP, the previous sample's working set moved one sample on). On each:

* **C box QP** (float64, ``-O2``): the generated MPC's sequence, the primal-dual active-set
  method from the warm start, then from :math:`U^\\star`'s violated bounds, then the primal
  active-set method (``MAX_ITERATIONS`` as the design's, ``PRIMAL_ITERATIONS`` = 4 n);
* **C dual, warm** and **C dual, cold** (float64, ``-O2``): the Goldfarb-Idnani method with
  the factor of :math:`(H^{-1})_{AA}` from the same warm start, and from the unconstrained
  minimiser, reading the phase's packed :math:`H^{-1}` as the dense layout stores it; **C
  dual, warm, rows** the same warm solve reading :math:`H^{-1}` by rows (:math:`n^2` reals);
* **DAQP** (``daqp.Model`` per phase, set up once; the warm start as ``sense``), timed in
  Python around the call.

The C solvers are timed inside C by ``CLOCK_MONOTONIC``, each QP :data:`REPEATS` times from
the same start, its time the median. Printed per study and solver: median, p99 and max over
the QPs [us], the median over the C box QP's, iterations (median, max) and the largest
differences from the loop's minimiser and from DAQP's.
"""

from __future__ import annotations

import ctypes
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from recoilctl.benchmarks.codegen_qp_peers import (DAQP_LOWER, DAQP_UPPER, median_ns,
                                                   qp_steps, stats_us)
from recoilctl.design.codegen.cwrite import Emitter, GeneratedCode
from recoilctl.design.codegen.c_harness import compile_shared
from recoilctl.design.mpc.mpc_c_dual import CompiledDualQP, packed
from recoilctl.design.mpc.mpc_c_linalg import box_qp_function, cholesky_functions
from recoilctl.design.mpc.mpc_controller import MPCController

STUDY = Path(__file__).resolve().parent / "studies" / "quad3d_offaxis_station.toml"
"""The tuned quad3d off-axis station-keeping study."""
CASES = (("quad3d off-axis station", STUDY, ()),
         ("default planar station", None, ("controller.kind=mpc",)))
"""Each case: its name, the study file (None: the built-in default) and its overrides."""
REPEATS = 5
"""Solves per QP and solver (each QP's time is their median)."""


def closed_loop(study_path: Path | None = STUDY, overrides: tuple[str, ...] = ()
                ) -> tuple[MPCController, list[dict[str, Any]]]:
    """The study's MPC and its QPs along the study's scenario flown with it."""
    from recoilctl.study import load_study
    from recoilctl.study.build import (build_controller, build_plant, build_scenario,
                                       launcher_direction)
    from recoilctl.ocp.plants.trim import operating_point
    from recoilctl.validate.evaluate import evaluate

    study = load_study(study_path, overrides)
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    if not isinstance(ctrl, MPCController):
        raise ValueError(f"controller.kind: {study_path or 'the default study'} must design "
                         "an MPC")
    record: list[tuple[float, np.ndarray, np.ndarray]] = []
    inner = ctrl.step

    def logged(t: float, x: np.ndarray, z: np.ndarray) -> tuple:
        record.append((t, x.copy(), z.copy()))
        return inner(t, x, z)
    ctrl.step = logged
    try:
        evaluate(model, ctrl, build_scenario(study, model, op), trim_u=op.u,
                 launcher_direction=launcher_direction(study))
    finally:
        ctrl.step = inner
    ts, xs, zs = (np.array([r[k] for r in record]) for k in range(3))
    return ctrl, qp_steps(ctrl, xs, zs, ts)


def box_qp_module(nv: int, lb: np.ndarray, ub: np.ndarray, *, cap: int) -> GeneratedCode:
    """The generated MPC's box QP (dense layout) for the box ``lb``, ``ub``, exporting
    ``cbq_solve_timed(hinv, ustar, upper, lower, warm, repeats, ns, u, iterations)``: the
    step's sequence of methods (module docstring), ``repeats`` times, each timed [ns]."""
    em = Emitter("cbq", "float64")
    r = em.real
    primal = 4 * nv
    header = (f"typedef double {r};\nint cbq_solve_timed(const {r} *hinv, const {r} *ustar, "
              "const unsigned char *upper, const unsigned char *lower, int warm, long repeats,"
              f" double *ns, {r} *u, unsigned long *iterations);\n")
    workspace = (f"static struct {{\n    {r} u[{nv}];\n    {r} lam[{nv}];\n    {r} rhs[{nv}];\n"
                 f"    {r} chol[{nv * (nv + 1) // 2}];\n    int idx[{nv}];\n    {r} x[{nv}];\n"
                 f"    unsigned char up[{nv}];\n    unsigned char lo[{nv}];\n}} ws;\n")
    timed = f"""int cbq_solve_timed(const {r} *hinv, const {r} *ustar, const unsigned char *upper,
                    const unsigned char *lower, int warm, long repeats, double *ns, {r} *u,
                    unsigned long *iterations)
{{
    unsigned char up[{nv}], lo[{nv}];
    long k;
    int i, solved = 0;
    for (k = 0; k < repeats; ++k) {{
        struct timespec a, b;
        unsigned long more = 0;
        for (i = 0; i < {nv}; ++i) {{
            up[i] = upper[i];
            lo[i] = lower[i];
        }}
        *iterations = 0;
        clock_gettime(CLOCK_MONOTONIC, &a);
        solved = warm && cbq_box_qp(hinv, ustar, up, lo, {cap}, iterations);
        if (!solved) {{
            for (i = 0; i < {nv}; ++i) {{
                up[i] = ustar[i] > UB[i];
                lo[i] = ustar[i] < LB[i];
            }}
            solved = cbq_box_qp(hinv, ustar, up, lo, {cap}, &more);
            *iterations += more;
        }}
        if (!solved) {{
            solved = cbq_primal_qp(hinv, ustar, up, lo, {primal}, &more);
            *iterations += more;
        }}
        clock_gettime(CLOCK_MONOTONIC, &b);
        ns[k] = (double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec);
    }}
    for (i = 0; i < {nv}; ++i) u[i] = ws.u[i];
    return solved;
}}
"""
    source = "\n".join(["#define _POSIX_C_SOURCE 199309L", "#include <math.h>",
                        "#include <time.h>", '#include "box_qp.h"', "#define CBQ_SQRT sqrt",
                        em.table("LB", lb), em.table("UB", ub), workspace,
                        cholesky_functions(em), box_qp_function(em, nv, rank=False), timed])
    return GeneratedCode(name="box_qp", prefix="cbq", kind="box-qp", precision="float64",
                         header=header, source=source, stats=())


def _row(runs: list[tuple[float, int, np.ndarray | None]], loop: list[np.ndarray],
         daqp_u: list[np.ndarray | None] | None) -> dict[str, Any]:
    """One solver's statistics: times, iterations, the largest difference from the loop's
    minimiser and from DAQP's relative to DAQP's largest entry (inf where one failed)."""
    ns, its, us = zip(*runs)
    it = np.asarray(its, dtype=float)

    def worst(refs: list[np.ndarray | None], relative: bool) -> float:
        out = 0.0
        for u, ref in zip(us, refs):
            if u is None or ref is None:
                return float("inf")
            scale = max(1.0, float(np.abs(ref).max())) if relative else 1.0
            out = max(out, float(np.abs(u - ref).max()) / scale)
        return out
    return {**stats_us(list(ns)), "iterations_median": float(np.median(it)),
            "iterations_max": int(it.max()), "max_abs_diff_loop": worst(loop, False),
            "max_rel_diff_daqp": None if daqp_u is None else worst(daqp_u, True)}


def _case(study_path: Path | None, overrides: tuple[str, ...], tmp: Path, *, repeats: int
          ) -> dict[str, Any]:
    """Every solver's times, iterations and agreement on one study's QPs (module
    docstring)."""
    ctrl, steps = closed_loop(study_path, overrides)
    if not steps:
        return {"qps": 0, "variables": 0, "phases": 0, "solvers": {}}
    data = ctrl.solver_data()
    nv = len(steps[0]["q"])
    lb, ub = steps[0]["lb"], steps[0]["ub"]
    if not all(np.array_equal(s["lb"], lb) and np.array_equal(s["ub"], ub) for s in steps):
        raise ValueError("the phases' boxes differ: the C box QP holds one box")
    phases = {s["phase"] for s in steps}
    hess = {p: data.phases[p].hess for p in phases}
    hinv = {p: data.phases[p].hess_inv for p in phases}
    hinv_packed = {p: np.ascontiguousarray(packed(hinv[p])) for p in phases}
    runs: dict[str, list[tuple[float, int, np.ndarray | None]]] = {}

    def record(name: str, ns: float, iterations: int, u: np.ndarray | None) -> None:
        runs.setdefault(name, []).append((ns, iterations, u))

    duals = {layout: CompiledDualQP(nv, tmp / f"dual-{layout}", layout=layout)
             for layout in ("packed", "dense")}
    box = ctypes.CDLL(str(compile_shared(
        box_qp_module(nv, lb, ub, cap=data.active_set_iterations), tmp / "box")))
    dbl, flags = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_ubyte)
    box.cbq_solve_timed.argtypes = [dbl, dbl, flags, flags, ctypes.c_int, ctypes.c_long,
                                    dbl, dbl, ctypes.POINTER(ctypes.c_ulong)]
    for st in steps:
        p = st["phase"]
        ustar = np.ascontiguousarray(-hinv[p] @ st["q"])
        warm = not (np.array_equal(st["upper"], ustar > ub)
                    and np.array_equal(st["lower"], ustar < lb))
        up = np.ascontiguousarray(st["upper"], dtype=np.uint8)
        lo = np.ascontiguousarray(st["lower"], dtype=np.uint8)
        u, ns, its = np.zeros(nv), np.zeros(repeats), ctypes.c_ulong(0)
        ok = box.cbq_solve_timed(hinv_packed[p].ctypes.data_as(dbl), ustar.ctypes.data_as(dbl),
                                 up.ctypes.data_as(flags), lo.ctypes.data_as(flags),
                                 int(warm), repeats, ns.ctypes.data_as(dbl),
                                 u.ctypes.data_as(dbl), ctypes.byref(its))
        record("c_box_qp", float(np.median(ns)), int(its.value), u if ok else None)
        held = {"upper": st["upper"], "lower": st["lower"]}
        for name, layout, start in (("c_dual_warm", "packed", held),
                                    ("c_dual_cold", "packed", {}),
                                    ("c_dual_warm_rows", "dense", held)):
            res, ns = duals[layout].solve(hinv[p], ustar, lb, ub, max_iter=10 * nv,
                                          repeats=repeats, **start)
            record(name, float(np.median(ns)), res.iterations, res.u)
    try:
        import daqp
        from recoilctl.design.mpc.mpc_controller import DAQP_SETTINGS
    except ImportError:
        daqp = None
    if daqp is not None:
        models: dict[int, Any] = {}
        for st in steps:
            p = st["phase"]
            if p not in models:
                models[p] = daqp.Model()
                models[p].setup(hess[p], st["q"], np.zeros((0, nv)), ub, lb,
                                np.zeros(nv, dtype=np.int32))
                models[p].settings = dict(models[p].settings, **DAQP_SETTINGS)
            sense = np.where(st["upper"], DAQP_UPPER, np.where(st["lower"], DAQP_LOWER, 0)
                             ).astype(np.int32)

            def solve_daqp(model: Any = models[p], st: dict = st, sense: np.ndarray = sense
                           ) -> tuple:
                model.update(f=st["q"], sense=sense)
                return model.solve()
            ns, (x, _, flag, info) = median_ns(solve_daqp, repeats)
            record("daqp", ns, int(info["iterations"]), np.asarray(x) if flag > 0 else None)
    loop = [st["u"] for st in steps]
    daqp_u = [u for _, _, u in runs["daqp"]] if "daqp" in runs else None
    rows = {name: _row(r, loop, daqp_u) for name, r in runs.items()}
    for row in rows.values():
        row["median_over_box"] = row["median_us"] / rows["c_box_qp"]["median_us"]
    return {"variables": nv, "qps": len(steps), "phases": len(phases), "solvers": rows}


def run(cases: tuple = CASES, *, repeats: int = REPEATS) -> dict[str, Any]:
    """Every solver's times, iterations and agreement on each case's QPs (module
    docstring): per case its ``name``, ``study``, ``variables``, ``qps``, ``phases`` and
    ``solvers``, per solver ``median_us``, ``p99_us``, ``max_us``, ``median_over_box``,
    ``iterations_median``, ``iterations_max``, ``max_abs_diff_loop``,
    ``max_rel_diff_daqp``."""
    out = []
    with tempfile.TemporaryDirectory(prefix="recoilctl-dual-qp-") as tmp:
        for k, (name, study_path, overrides) in enumerate(cases):
            case = _case(study_path, overrides, Path(tmp) / f"case{k}", repeats=repeats)
            out.append({"name": name, "study": str(study_path or "default"), **case})
    return {"repeats": repeats, "cases": out}


def format_table(result: dict[str, Any]) -> str:
    """The result as one table per case, one row per solver."""
    lines = [f"the MPC's constrained QPs in closed loop, each solve the median of "
             f"{result['repeats']}"]
    for case in result["cases"]:
        lines += ["", f"{case['name']} ({case['study']}): {case['qps']} constrained QPs of "
                  f"{case['variables']} variables ({case['phases']} phases)"]
        if not case["qps"]:
            continue
        lines.append(f"{'solver':<18}{'median us':>11}{'p99 us':>11}{'max us':>11}"
                     f"{'/ box':>8}{'iter med':>10}{'iter max':>10}{'|du| loop':>11}"
                     f"{'rel. DAQP':>11}")
        for name, row in case["solvers"].items():
            rel = row["max_rel_diff_daqp"]
            lines.append(f"{name:<18}{row['median_us']:>11.1f}{row['p99_us']:>11.1f}"
                         f"{row['max_us']:>11.1f}{row['median_over_box']:>8.2f}"
                         f"{row['iterations_median']:>10.0f}{row['iterations_max']:>10d}"
                         f"{row['max_abs_diff_loop']:>11.1e}"
                         f"{'-' if rel is None else format(rel, '.1e'):>11}")
    lines.append("/ box: median over the C box QP's; |du| loop: the largest difference from "
                 "the loop's minimiser (the Python box QP, recoilctl.design.mpc.box_qp); rel. "
                 "DAQP: from DAQP's, relative to its largest entry; c_dual_warm_rows: H^-1 "
                 "read by rows instead of packed")
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_table(run()))
