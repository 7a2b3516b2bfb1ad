"""Benchmark of the generated C MPC against the Python MPC and the embedded QP solvers.

Each problem (:mod:`recoilctl.benchmarks.mpc_problems`: planar N = 60, quad3d N = 40, 200 Hz)
and tuning (:data:`TUNINGS`: aim-hold and the default station-keeping) goes through one shot
in closed loop on the nonlinear model with the Python MPC
(:func:`recoilctl.design.mpc.mpc_design.mpc`), its step timed as in ``bench mpc``. Then:

* **generated C** (float64, ``-O2``) in both layouts of :mod:`recoilctl.design.mpc.mpc_c`
  (per-phase ``dense`` data, or ``rank`` updates of the no-shot QP): the module is replayed
  in C over the loop's recorded states (the same commands, checked), :data:`C_REPEATS` times
  from ``init``, every step timed with ``CLOCK_MONOTONIC``; each step's time is its median
  over the repetitions (the OS's interruptions filtered out), and ``raw_max_us`` is the
  slowest single call of all;
* **the QP solvers**, on the MPC's own per-phase QPs exactly where the loop solved one (the
  samples whose unconstrained minimiser left the input box), warm-started as in the loop:
  :mod:`recoilctl.design.mpc.box_qp` from the previous sample's active set moved one sample on;
  DAQP (``daqp.Model`` per phase, set up once, the same shifted active set as ``sense``); PIQP
  (dense, per phase) and Clarabel (per phase), interior-point methods without a warm start.
  Each solve's time is its median over :data:`SOLVE_REPEATS` calls;
* the **static memory** of each module (``size`` of its object file) in float64 and float32.

The targets of issue 11 are printed with the measured values and their ratios, for both
tunings in the layout the generator picks.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from recoilctl.benchmarks import codegen_dual_qp
from recoilctl.benchmarks.codegen_qp_peers import SOLVE_REPEATS, qp_steps, solvers, stats_us
from recoilctl.benchmarks.mpc_problems import Problem, problems
from recoilctl.benchmarks.timing import TimedController, step_time_statistics
from recoilctl.design.codegen import (STRICT_FLAGS, Library, compile_object, replay_source,
                                      static_memory, trigger_time)
from recoilctl.design.codegen.c_harness import _run, compiler
from recoilctl.design.mpc.mpc_c import LAYOUTS, generate, layout_of
from recoilctl.design.mpc.mpc_design import mpc
from recoilctl.design.mpc.mpc_controller import _FEASIBILITY_TOL, MPCController
from recoilctl.validate.evaluate import evaluate

TUNINGS = ("aim", "station")
"""The MPC tunings timed: aim-hold (its pre-spin saturates a rotor through the shot: the hard,
constrained case) and station-keeping (the default ``mpc``)."""
STEPS, QUICK_STEPS = 200, 24
"""Closed-loop samples of the full and quick runs; the shot is commanded half-way."""
PYTHON_REPEATS = 3
"""Closed-loop runs of the Python MPC (each step's time is its median over them)."""
C_REPEATS, QUICK_C_REPEATS = 300, 5
"""Replays of the generated C over the loop."""
TARGETS = ({"problem": "planar3dof-lag", "what": "c_median_us", "at_most": 10.0},
           {"problem": "planar3dof-lag", "what": "c_max_us", "at_most": 60.0},
           {"problem": "quad3d-lag", "what": "c_median_us", "at_most": 20.0},
           {"problem": "quad3d-lag", "what": "c_max_us", "at_most": 120.0},
           {"problem": "planar3dof-lag", "what": "static_kb_float32", "at_most": 256.0,
            "tuning": "station"})
"""Issue 11's targets (this machine): the generated step in float64 [us] for both tunings,
and the static memory in float32 [KB] of the planar module ``recoilctl run`` writes (the
default station-keeping ``mpc``; the aim-hold variant's is reported), in the layout the
generator picks."""
YARDSTICKS = ("lmpc/DAQP (published): ~11 us median, ~120 us worst at N = 50, 4-state "
              "pendulum",
              "TinyMPC (published): ~60-80 us per ADMM iteration, 12 states, Teensy 4.1 "
              "(600 MHz Cortex-M7)")


def _c_module(problem: Problem, ctrl: MPCController, workdir: Path, layout: str
              ) -> tuple[Library, dict[str, dict[str, int]], Any]:
    """The float64 module in ``layout`` linked with the replay harness, and both precisions'
    sizes."""
    sizes = {}
    code64 = None
    for precision in ("float32", "float64"):
        code = generate(ctrl, problem.model, name=f"mpc_{precision}", prefix="mpc",
                        precision=precision, study_params={"plant": problem.model.name},
                        layout=layout)
        obj = compile_object(code, workdir / precision, flags=(*STRICT_FLAGS, "-fPIC"))
        sizes[precision] = static_memory(obj)
        if precision == "float64":
            code64 = code
            harness = workdir / precision / "replay.c"
            harness.write_text(replay_source(code), encoding="utf-8")
            lib = workdir / precision / "libmpc.so"
            _run([compiler(), *STRICT_FLAGS, "-fPIC", "-shared", "-o", str(lib), str(obj),
                  str(harness), "-lm"])
    return Library(code64, lib), sizes, code64


def _c_layout(problem: Problem, ctrl: MPCController, workdir: Path, layout: str, *,
              shot: float, log: dict[str, np.ndarray], shot_mask: np.ndarray,
              constrained: list[int], c_repeats: int) -> dict[str, Any]:
    """The generated module in ``layout`` replayed over the loop's states: its step times,
    the constrained steps', its static memory and its agreement with the Python loop."""
    lib, sizes, code = _c_module(problem, ctrl, workdir / layout, layout)
    ts = log["t"]
    trel = np.array([trigger_time(code, (shot,), t, rate_hz=problem.rate_hz) for t in ts])
    xs_c = np.ascontiguousarray(log["x"], dtype=np.float64)
    ts_c = np.ascontiguousarray(trel, dtype=np.float64)
    us_c = np.zeros((len(ts), problem.model.nu))
    ns = np.zeros((c_repeats, len(ts)))
    lib.replay(len(ts), lib.pointer(xs_c), lib.pointer(ts_c), c_repeats,
               lib.pointer(us_c), ns.ctypes.data_as(lib.replay.argtypes[-1]))
    us_py = log["u"]
    c_ns = np.median(ns, axis=0)
    c_stats = step_time_statistics(c_ns, rate_hz=problem.rate_hz, shot=shot_mask)
    c_stats["raw_max_us"] = float(ns.max() / 1e3)
    return {"c_step": c_stats, "c_constrained_steps": stats_us(list(c_ns[constrained])),
            "static_memory": sizes, "rank": code.meta["rank"], "terms": code.meta["terms"],
            "agreement": {"max_rel_diff": float(np.max(np.abs(us_c - us_py))
                                                / np.max(np.abs(us_py))), "steps": len(ts)}}


def _case(problem: Problem, hold: str, workdir: Path, *, n_steps: int, c_repeats: int,
          py_repeats: int) -> dict[str, Any]:
    """One problem and tuning: the Python loop, the QP solvers and both C layouts."""
    scenario = problem.shot_scenario(n_steps)
    shot = scenario.shots[0]
    ctrl = mpc(problem.model, problem.op, rate_hz=problem.rate_hz, horizon=problem.horizon,
               shots=(shot,), pulse=problem.pulse, recoil_input=problem.recoil_input,
               weights=problem.weights(hold))
    timed = TimedController(ctrl)
    record: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
    inner_step = ctrl.step

    def logged(t: float, x: np.ndarray, z: np.ndarray) -> tuple:
        u, z2 = inner_step(t, x, z)
        record.append((t, x.copy(), z.copy(), u.copy()))
        return u, z2
    runs = []
    for i in range(py_repeats):
        record.clear()
        ctrl.step = logged if i == 0 else inner_step
        evaluate(problem.model, timed, scenario, trim_u=problem.op.u,
                 launcher_direction=problem.launcher_direction)
        runs.append(timed.times_ns)
        if i == 0:
            log = {k: np.array([r[j] for r in record]) for j, k in enumerate("txzu")}
    ctrl.step = inner_step
    py_ns = np.median(np.asarray(runs, dtype=float), axis=0)
    ts, xs, zs = log["t"], log["x"], log["z"]
    shot_mask = np.array([ctrl.phase(t) != 0 for t in ts])
    constrained = [k for k, (x, z, t) in enumerate(zip(xs, zs, ts))
                   if _constrained(ctrl, x, z, t)]
    default = layout_of(ctrl.solver_data())
    layouts = {layout: _c_layout(problem, ctrl, workdir, layout, shot=shot, log=log,
                                 shot_mask=shot_mask, constrained=constrained,
                                 c_repeats=c_repeats) for layout in LAYOUTS}
    chosen = layouts[default]
    c_stats, c_solve = chosen["c_step"], chosen["c_constrained_steps"]
    py_stats = step_time_statistics(py_ns, rate_hz=problem.rate_hz, shot=shot_mask)
    peers = solvers(ctrl, qp_steps(ctrl, xs, zs, ts))
    ratios = {"python_over_c_median": py_stats["median_us"] / c_stats["median_us"],
              "python_over_c_p99": py_stats["p99_us"] / c_stats["p99_us"],
              "python_over_c_max": py_stats["max_us"] / c_stats["max_us"]}
    if "daqp" in peers and c_solve["solves"]:
        ratios["daqp_solve_over_c_step_median"] = (peers["daqp"]["median_us"]
                                                   / c_solve["median_us"])
    return {"problem": problem.name, "tuning": hold, "nx": problem.model.nx,
            "nu": problem.model.nu, "horizon": problem.horizon, "rate_hz": problem.rate_hz,
            "steps": len(ts), "phases": len(ctrl.solver_data().phases),
            "inputs": ctrl.solver_data().phases[0].n_inputs, "layout": default,
            "c_step": c_stats, "c_constrained_steps": c_solve, "python_step": py_stats,
            "solvers": peers, "ratios": ratios, "static_memory": chosen["static_memory"],
            "agreement": chosen["agreement"], "layouts": layouts,
            "c_repeats": c_repeats, "python_repeats": py_repeats}


def run(*, quick: bool = False, steps: int | None = None) -> dict[str, Any]:
    """Time the generated C MPC, the Python MPC and the QP solvers (module docstring).

    Parameters
    ----------
    quick : bool
        Short horizons and few repetitions: checks the machinery, times nothing of interest.
    steps : int, optional
        Closed-loop samples (default :data:`STEPS`, quick :data:`QUICK_STEPS`).

    Returns
    -------
    dict
        ``cases``: per problem and tuning ``problem``, ``tuning`` (:data:`TUNINGS`), ``nx``,
        ``nu``, ``horizon``, ``phases``, ``layout`` (the generator's pick), ``c_step`` and
        ``python_step`` (``median_us``, ``p99_us``, ``max_us``, ``mean_us``,
        ``shot_median_us``, ``max_at_s``; the C one also ``raw_max_us``), ``solvers``
        (``box_qp``, ``daqp``, ``piqp``, ``clarabel`` where installed: ``solves``,
        ``median_us``, ``p99_us``, ``max_us``, ``iterations_median``, ``iterations_max``,
        ``max_abs_diff`` from the loop's minimiser), ``ratios`` (Python and DAQP over the
        generated C), ``static_memory`` (``float64``, ``float32``: ``text``, ``data``,
        ``bss``, ``total`` [bytes]), ``agreement`` (largest difference of the C commands from
        the Python loop's, relative to the largest command) — these of the picked layout —
        and ``layouts``: per layout its ``c_step``, ``c_constrained_steps``,
        ``static_memory``, ``agreement``, ``rank`` and ``terms``. ``targets``: each target
        per tuning with its value, ratio, whether met and, if not, why. ``solver_choice``:
        which QP solver the
        Python MPC keeps and why. ``dual_qp`` (not in a quick run): the dual active-set box
        QP's C against the generated module's box QP and DAQP on the MPC's own QPs
        (:func:`recoilctl.benchmarks.codegen_dual_qp.run`). ``yardsticks``, ``timing``,
        ``environment``.
    """
    n_steps = steps if steps is not None else (QUICK_STEPS if quick else STEPS)
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 2:
        raise ValueError(f"steps must be an integer >= 2 (got {steps!r})")
    c_repeats = QUICK_C_REPEATS if quick else C_REPEATS
    py_repeats = 1 if quick else PYTHON_REPEATS
    with tempfile.TemporaryDirectory(prefix="recoilctl-bench-codegen-") as tmp:
        cases = [_case(problem, hold, Path(tmp) / f"{problem.name}-{hold}", n_steps=n_steps,
                       c_repeats=c_repeats, py_repeats=py_repeats)
                 for problem in problems(quick=quick) for hold in TUNINGS]
    return {"cases": cases, "targets": _targets(cases), "solver_choice": _choice(cases),
            "dual_qp": None if quick else codegen_dual_qp.run(),
            "yardsticks": list(YARDSTICKS), "quick": quick,
            "timing": (f"generated C: each step's median over {c_repeats} replays of the "
                       "closed loop's states, CLOCK_MONOTONIC around the step call; Python: "
                       f"whole Controller.step, median over {py_repeats} closed-loop runs; "
                       f"solvers: each QP's median over {SOLVE_REPEATS} calls, warm-started "
                       "as in the loop"),
            "environment": {"cpu_count": os.cpu_count(), "compiler": compiler(),
                            "flags": " ".join(STRICT_FLAGS),
                            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")}}


def _constrained(ctrl: MPCController, x: np.ndarray, z: np.ndarray, t: float) -> bool:
    data = ctrl.solver_data()
    ph = data.phases[ctrl.phase(t)]
    n = ph.n_inputs
    cand = ph.law[0] @ np.concatenate([x - data.x_trim, (z - data.u_trim) / data.scale_u]) \
        + ph.law[1]
    return not (np.all(cand >= ph.l_c[:n] - _FEASIBILITY_TOL)
                and np.all(cand <= ph.u_c[:n] + _FEASIBILITY_TOL))


def _why(target: dict[str, Any], case: dict[str, Any]) -> str:
    if target["what"] == "static_kb_float32":
        nv, ns, nph = case["inputs"], case["nx"] + case["nu"], case["phases"]
        per = nv * ns + nv + nv * (nv + 1) // 2
        rank = case["layouts"]["rank"]
        return (f"the {case['layout']} layout: {nph} precomputed phases x ({nv}x{ns} law + {nv} "
                f"offset + {nv * (nv + 1) // 2} packed H^-1) = {nph * per} reals; the rank layout "
                f"takes {rank['static_memory']['float32']['total'] / 1024:.0f} KB but its "
                f"{rank['rank']}-term updates make its step {rank['c_step']['max_us']:.1f} us at "
                "most")
    return ("the slowest step is the shot window's active-set solve (Cholesky of the active "
            "block of H^-1, warm-started); see c_step.shot_median_us and the OS noise in "
            "raw_max_us")


def _targets(cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each target with the measured value, its ratio to the target and whether it is met,
    per tuning; then every module's static memory in both layouts (reported)."""
    out = []
    for target in TARGETS:
        for case in cases:
            if case["problem"] != target["problem"] or target.get("tuning", case["tuning"]) \
                    != case["tuning"]:
                continue
            value = {"c_median_us": case["c_step"]["median_us"],
                     "c_max_us": case["c_step"]["max_us"],
                     "static_kb_float32": case["static_memory"]["float32"]["total"] / 1024.0,
                     }[target["what"]]
            row = {"problem": target["problem"], "tuning": case["tuning"],
                   "layout": case["layout"], "what": target["what"],
                   "target": f"<= {target['at_most']:g}", "value": value,
                   "ratio": value / target["at_most"], "met": value <= target["at_most"]}
            if not row["met"]:
                row["why"] = _why(target, case)
            out.append(row)
    for case in cases:
        for layout, result in case["layouts"].items():
            out.append({"problem": case["problem"], "tuning": case["tuning"], "layout": layout,
                        "what": "static_kb_float32 (reported)", "target": "-",
                        "value": result["static_memory"]["float32"]["total"] / 1024.0,
                        "ratio": None, "met": None})
    return out


def _choice(cases: list[dict[str, Any]]) -> dict[str, Any]:
    """Whether DAQP is as fast as the project's box QP on every problem and tuning (issue 11,
    item 3)."""
    rows = {}
    for case in cases:
        s = case["solvers"]
        if "daqp" in s and s["box_qp"]["solves"]:
            rows[f"{case['problem']} {case['tuning']}"] = {
                "box_qp_median_us": s["box_qp"]["median_us"],
                "daqp_median_us": s["daqp"]["median_us"],
                "box_qp_max_us": s["box_qp"]["max_us"], "daqp_max_us": s["daqp"]["max_us"]}
    faster = bool(rows) and all(r["daqp_median_us"] <= r["box_qp_median_us"]
                                and r["daqp_max_us"] <= r["box_qp_max_us"]
                                for r in rows.values())
    return {"per_problem": rows, "daqp_as_fast": faster,
            "python_mpc_solver": "daqp" if faster else "box_qp",
            "reason": ("DAQP measured as fast or faster on every problem" if faster else
                       "DAQP is not as fast as box_qp on every problem (median and max); the "
                       "Python MPC keeps design/mpc/box_qp.py" if rows else
                       "DAQP not installed or no constrained step: box_qp kept")}


def format_table(result: dict[str, Any]) -> str:
    """:func:`run`'s result as plain text: step times [us], solver times [us], memory,
    targets."""
    head = f"{'problem':<16}{'tuning':<9}{'step':<22}"
    lines = [f"{head}{'median':>9}{'shot med':>10}{'p99':>9}{'max':>9}{'raw max':>9}"]
    lines.append("-" * len(lines[0]))
    for c in result["cases"]:
        rows = [(f"C float64 {layout}" + (" *" if layout == c["layout"] else ""), r["c_step"])
                for layout, r in c["layouts"].items()]
        for label, st in (*rows, ("Python MPC", c["python_step"])):
            raw = f"{st['raw_max_us']:>9.1f}" if "raw_max_us" in st else f"{'-':>9}"
            lines.append(f"{c['problem']:<16}{c['tuning']:<9}{label:<22}{st['median_us']:>9.2f}"
                         f"{st['shot_median_us']:>10.2f}{st['p99_us']:>9.2f}{st['max_us']:>9.2f}"
                         f"{raw}")
    lines += ["(* the layout the generator picks; C: generated C)", "",
              f"{'problem':<16}{'tuning':<9}{'QP solver (constrained)':<26}{'solves':>7}"
              f"{'median':>9}{'p99':>9}{'max':>9}{'iter med':>9}{'iter max':>9}{'max |dU|':>10}"]
    for c in result["cases"]:
        rows = [("generated C step", {**c["c_constrained_steps"], "iterations_median": None,
                                      "iterations_max": None,
                                      "max_abs_diff": None})]
        rows += [(k, v) for k, v in c["solvers"].items()]
        for label, st in rows:
            if not st.get("solves"):
                continue
            im = "-" if st.get("iterations_median") is None else f"{st['iterations_median']:g}"
            ix = "-" if st.get("iterations_max") is None else f"{st['iterations_max']}"
            dd = "-" if st.get("max_abs_diff") is None else f"{st['max_abs_diff']:.1e}"
            lines.append(f"{c['problem']:<16}{c['tuning']:<9}{label:<26}{st['solves']:>7}"
                         f"{st['median_us']:>9.2f}{st['p99_us']:>9.2f}{st['max_us']:>9.2f}"
                         f"{im:>9}{ix:>9}{dd:>10}")
    lines += ["", "ratios and memory:"]
    for c in result["cases"]:
        ratios = ", ".join(f"{k} {v:.1f}x" for k, v in c["ratios"].items())
        lines.append(f"  {c['problem']} {c['tuning']}: N = {c['horizon']}, {c['phases']} "
                     f"phases; {ratios}")
        for layout, r in c["layouts"].items():
            mem = ", ".join(f"{k} {v['total'] / 1024:.0f} KB (text {v['text'] / 1024:.0f}, "
                            f"data {v['data'] / 1024:.0f}, bss {v['bss'] / 1024:.0f})"
                            for k, v in r["static_memory"].items())
            terms = f", {r['terms']} shot terms, at most {r['rank']} a phase" \
                if layout == "rank" else ""
            lines += [f"    {layout} layout{terms}: {mem}",
                      f"      C vs Python commands: largest relative difference "
                      f"{r['agreement']['max_rel_diff']:.1e} over {r['agreement']['steps']} "
                      "steps"]
    choice = result["solver_choice"]
    lines += ["", f"solver choice: {choice['python_mpc_solver']} ({choice['reason']})",
              "yardsticks: " + "; ".join(result["yardsticks"]),
              f"timing: {result['timing']}", "", "targets:"]
    for t in result["targets"]:
        mark = "-" if t["met"] is None else ("met" if t["met"] else "NOT met")
        ratio = "" if t["ratio"] is None else f"  ({t['ratio']:.2f}x the target)"
        lines.append(f"  {t['problem']:<16}{t['tuning']:<9}{t['layout']:<7}{t['what']:<30}"
                     f"{t['target']:>9}{t['value']:>11.2f}  {mark}{ratio}")
        if t.get("why"):
            lines.append(f"      why: {t['why']}")
    if result.get("dual_qp"):
        lines += ["", "dual active-set box QP (issue 26):",
                  codegen_dual_qp.format_table(result["dual_qp"])]
    return "\n".join(lines)
