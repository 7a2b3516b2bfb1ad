"""The ``recoilctl`` command line: every verb takes a study (or the built-in default).

Bad input of any kind ends with one line on stderr and exit status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import os
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from tqdm import tqdm

from recoilctl import __version__
from recoilctl.design.controller import ControllerError
from recoilctl.design.stability import UnstableError, require_stable
from recoilctl.design.presets import reference_gains
from recoilctl.design.tuning import TuningError, TuningResult, tune
from recoilctl.linearize.linear_model import LinearModel, linearize
from recoilctl.linearize.second_order import FitError, second_order
from recoilctl.linearize.transfer import transfer_matrix
from recoilctl.ocp.params import ParameterError
from recoilctl.ocp import rig2d
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.recoil import RecoilError
from recoilctl.ocp.trim import OperatingPoint, TrimError, operating_point
from recoilctl.design.export import c_identifier, export_all, write_atomic
from recoilctl.design.gains import Gain, GainTable
from recoilctl.ocp.limit import physical_limit
from recoilctl.study import (DEFAULT_RATE_HZ, Study, StudyError, build_controller,
                             build_judging, build_plant, build_scenario, design_candidates,
                             export_params, load_study, study_as_dict)
from recoilctl.validate.report import write_report
from recoilctl.validate.run import JITTERS_MS, RunScenarios, validate_designs, verdict
from recoilctl.validate import bench_mpc, bench_tuning
from recoilctl.validate.evaluate import evaluate
from recoilctl.validate.reproduction import Burst, chapter5, fig314, render

USER_ERRORS = (StudyError, ParameterError, TrimError, ControllerError, RecoilError,
               UnstableError, TuningError)


class UsageError(Exception):
    """Command-line usage is wrong (reported in one line, exit 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of argparse's usage block
        raise UsageError(message)


def linear_model_of(study: Study) -> LinearModel:
    """Trim the study's plant and linearise it, closed loop when the study has a controller."""
    model = build_plant(study)
    op = operating_point(model)
    return linearize(model, op, controller=build_controller(study, model, op))


def _matrix(a: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.atleast_2d(a)]


def linearize_report(study: Study) -> dict[str, Any]:
    """The ``linearize`` verb's result as JSON-ready data (keys are a public contract)."""
    lin = linear_model_of(study)
    tm = transfer_matrix(lin)
    entries = []
    for entry in tm.entries:
        item: dict[str, Any] = {
            "input": entry.input.name, "output": entry.output.name,
            "full": {"num": list(entry.full.num), "den": list(entry.full.den)},
            "minimal": {"num": list(entry.minimal.num), "den": list(entry.minimal.den)},
        }
        try:
            fits = second_order(entry)
            item["second_order"] = fits.as_dict()
            dom = fits.dominant
            item["dominant"] = {"gain": dom.gain, "wn": dom.wn, "zeta": dom.zeta, "wd": dom.wd}
        except FitError as err:
            item["second_order"], item["second_order_note"] = None, str(err)
        entries.append(item)
    poles = lin.poles()
    return {
        "plant": lin.plant,
        "closed_loop": lin.closed_loop,
        "controller": lin.controller,
        "operating_point": lin.operating_point.as_dict(),
        "states": [s.name for s in lin.states],
        "inputs": [s.name for s in lin.inputs],
        "disturbances": [s.name for s in lin.disturbances],
        "outputs": [s.name for s in lin.outputs],
        "units": {s.name: s.unit for s in lin.states + lin.inputs + lin.outputs},
        "A": _matrix(lin.A), "B": _matrix(lin.B), "E": _matrix(lin.E),
        "C": _matrix(lin.C), "D": _matrix(lin.D),
        "poles": [[float(p.real), float(p.imag)] for p in poles],
        "transfer_functions": entries,
    }


def _poly(coeffs: list[float]) -> str:
    return "[" + ", ".join(f"{c:.6g}" for c in coeffs) + "]"


def _print_linearize(report: dict[str, Any], source: str) -> None:
    op = report["operating_point"]
    loop = "closed loop (" + report["controller"]["kind"] + ")" if report["closed_loop"] \
        else "open loop"
    unstable = report["closed_loop"] and any(re > 0 for re, _ in report["poles"])
    print(f"{report['plant']}: {loop}, study: {source}"
          + (" -- UNSTABLE closed loop" if unstable else ""))
    print("trim: " + ", ".join(f"{k} = {v:.6g}" for k, v in op["u"].items())
          + f" (residual {op['residual']:.2g})")
    print("states: " + ", ".join(report["states"]))
    print("poles [1/s]: " + ", ".join(f"{re:.4g}{im:+.4g}j" if im else f"{re:.4g}"
                                      for re, im in report["poles"]))
    for tf in report["transfer_functions"]:
        if tf["full"]["num"] == [0.0]:
            continue
        print(f"\n{tf['input']} -> {tf['output']}")
        print(f"  full    num {_poly(tf['full']['num'])}")
        print(f"          den {_poly(tf['full']['den'])}")
        print(f"  minimal num {_poly(tf['minimal']['num'])}")
        print(f"          den {_poly(tf['minimal']['den'])}")
        fit = tf.get("second_order")
        if fit:
            print(f"  second order: gain {fit['gain']:.4g}, wn {fit['wn']:.4g} rad/s, "
                  f"zeta {fit['zeta']:.4g}, wd {fit['wd']:.4g} rad/s, "
                  f"fit error {fit['fit_error']:.2%}")
        elif tf.get("second_order_note"):
            print(f"  second order: {tf['second_order_note']}")


def _study_verb(args: argparse.Namespace, compute: Callable[[Study], dict[str, Any]],
                show: Callable[[dict[str, Any], str], None]) -> int:
    """Load the study, compute the verb's report, print it as JSON or as text."""
    study = load_study(args.study, tuple(args.set))
    report = compute(study)
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        show(report, study.source)
    return 0


def _cmd_linearize(args: argparse.Namespace) -> int:
    return _study_verb(args, linearize_report, _print_linearize)


def simulate_report(study: Study) -> dict[str, Any]:
    """The ``simulate`` verb's result: trajectory and metrics (keys are a public contract)."""
    model = build_plant(study)
    op = operating_point(model)
    controller = build_controller(study, model, op)
    if controller is None:
        raise StudyError("controller: missing section [controller] (simulate needs a design)")
    if hasattr(controller, "law"):  # a closed-form law; an MPC is judged by simulation
        require_stable(linearize(model, op, controller=controller))
    direction = getattr(study.plant.params, "launcher_direction", None)
    result = evaluate(model, controller, build_scenario(study, model, op), trim_u=op.u,
                      judging=build_judging(study), launcher_direction=direction)
    traj = result.trajectory.as_dict()
    return {"plant": model.name, "controller": controller.gain_table().as_dict(),
            "t": traj["t"], "states": traj["states"], "controls": traj["controls"],
            "disturbances": traj["disturbances"], "units": traj["units"],
            "shots": traj["shots"], "metrics": result.metrics()}


def _fmt(value: Any, spec: str) -> str:
    return format("n/a", ">" + spec.split(".")[0]) if value is None else format(value, spec)


def _print_simulate(report: dict[str, Any], source: str) -> None:
    m = report["metrics"]
    print(f"{report['plant']} with {report['controller']['design']} at "
          f"{report['controller']['rate_hz']:g} Hz, study: {source}")
    print(f"status: {m['status']}" + (f" (diverged at {m['diverged_at_s']:.3f} s)"
                                      if m["diverged_at_s"] is not None else ""))
    print(f"{'shot':>4} {'fired [s]':>9} {'exit err [deg]':>14} {'peak dev [deg]':>14} "
          f"{'recovery [s]':>12} {'inner [s]':>9} {'pos exc [m]':>11}")
    for row in m["per_shot"]:
        print(f"{row['shot']:>4} {row['fired_s']:>9.4f} {_fmt(row['exit_error_deg'], '14.4f')} "
              f"{_fmt(row['peak_deviation_deg'], '14.3f')} "
              f"{_fmt(row['recovery_time_s'], '12.3f')} "
              f"{_fmt(row['recovery_time_inner_s'], '9.3f')} "
              f"{_fmt(row['peak_position_excursion_m'], '11.4f')}")
    if m["burst"]:
        b = m["burst"]
        print(f"burst: accuracy offset {_fmt(b['accuracy_offset_deg'], '.3f')} deg, precision "
              f"{_fmt(b['precision_max_spread_deg'], '.3f')} deg (max spread), "
              f"{_fmt(b['precision_2sigma_deg'], '.3f')} deg (2 sigma); predicted CEP "
              f"{_fmt(b['cep_m'], '.4f')} m at {b['target_distance_m']:g} m")


def _cmd_simulate(args: argparse.Namespace) -> int:
    return _study_verb(args, simulate_report, _print_simulate)


CHANNELS = {"rig2d": ("F4", "theta")}
"""Recoil channel the analogy sweeps, where it is not the planar ``tau -> theta``."""


def _tuning_of(study: Study, model: PlantModel, op: OperatingPoint) -> TuningResult:
    if study.controller is None or study.controller.kind != "pid":
        raise StudyError("controller.kind: the analogy tunes the planar pid; give a [controller] "
                         "with kind = \"pid\"")
    spec, gains = study.tuning, dict(study.controller.gains)
    for name in ("kp_theta", "kd_theta"):
        if getattr(spec, name) is None and not gains.get(name, 0.0) > 0.0:
            raise StudyError(f"tuning.{name}: give a range, or a positive "
                             f"controller.gains.{name} to centre one on")
    kp = spec.kp_theta or (gains["kp_theta"] / 4, gains["kp_theta"] * 4)
    kd = spec.kd_theta or (gains["kd_theta"] / 4, gains["kd_theta"] * 4)
    return tune(model, op, base_gains=gains, kp_values=np.geomspace(*kp, spec.grid),
                kd_values=np.geomspace(*kd, spec.grid), zeta=spec.zeta, wn=spec.wn,
                channel=CHANNELS.get(model.name, ("tau", "theta")), method=spec.method,
                open_loops=spec.open_loops, rate_hz=study.controller.rate_hz)


def tune_report(study: Study) -> dict[str, Any]:
    """The ``tune`` verb's result: thesis §3.2 steps 1-6 as data."""
    model = build_plant(study)
    return _tuning_of(study, model, operating_point(model)).as_dict()


REPRODUCE_COMMAND = "recoilctl reproduce --out validate/REPRODUCTION.md"


def reproduction_page(study: Study) -> str:
    """The REPRODUCTION page for a planar3dof study: its tuned PID and the thesis's rig."""
    if study.plant.model != "planar3dof":
        raise StudyError(f"plant.model: reproduce runs the thesis's planar3dof and rig2d "
                         f"comparisons, not {study.plant.model}")
    model = build_plant(study)
    op = operating_point(model)
    tuned = _tuning_of(study, model, op)
    reference = reference_gains(tuned.gains["kp_theta"], tuned.gains["kd_theta"],
                                inertia=model.params.I, g=model.params.g)
    reference.update({k: v for k, v in tuned.gains.items() if k.endswith("_y")})
    rig = rig2d.build(dataclasses.replace(rig2d.Rig2dParams(), Q=study.launcher.offset))
    rate = study.controller.rate_hz
    rows = chapter5(model, rig, reference=reference, pulse=study.launcher.pulse,
                    offset=study.launcher.offset, rate_hz=rate, judging=build_judging(study))
    return render(fig=fig314(), tuning=tuned, rows=rows, burst=Burst(),
                  command=REPRODUCE_COMMAND if study.source == "built-in default study"
                  else f"recoilctl reproduce {study.source}", study_source=study.source,
                  rate_hz=rate)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    page = reproduction_page(load_study(args.study, tuple(args.set)))
    if args.out:
        write_atomic(Path(args.out), page)
    else:
        sys.stdout.write(page)
    return 0


def _print_table(table: list[list[Any]], stable: list[list[bool]], every: int) -> None:
    header, rows = table[0], table[1:]
    cols = list(range(1, len(header), every))
    print(f"  {header[0]}")
    print("  " + " " * 9 + "".join(f"{header[c]:>9.3g}" for c in cols))
    for i in range(0, len(rows), every):
        cells = [f"{rows[i][c]:>9.3g}" if rows[i][c] is not None
                 else f"{'-' if stable[i][c - 1] else 'unstable':>9}" for c in cols]
        print(f"  {rows[i][0]:>9.3g}" + "".join(cells))


def _print_tune(report: dict[str, Any], source: str) -> None:
    grid = report["grid"]
    every = max(1, len(grid["kp_theta"]) // 8)
    print(f"{report['plant']}: analogy tuning on {' -> '.join(report['channel'])}, "
          f"open loops {report['open_loops'] or 'none'}, study: {source}")
    print("('-': no such fit at a stable point, e.g. no oscillation for the log decrement)")
    for name, caption in (("zeta", "Fig. 3.16"), ("wd", "Fig. 3.17")):
        for method in ("thesis", "exact"):
            print(f"\n{caption} equivalent ({method}):")
            _print_table(report["tables"][name][method], grid["stable"], every)
    rel = report["relationship"]
    print(f"\nrelationship ({rel['method']}, {rel['points']} points):")
    for q in ("k_eq", "c_eq", "i_eq"):
        fit = rel[q]
        print(f"  {q} = {fit['const']:.4g} {fit['per_kp_theta']:+.4g} kp_theta "
              f"{fit['per_kd_theta']:+.4g} kd_theta [{fit['units']['const']}]   "
              f"(relative residual {fit['residual']:.3g})")
    choice = report["choice"]
    print(f"\nchosen for zeta = {choice['zeta']:g}, wn = {choice['wn']:.4g} rad/s "
          f"({choice['rule']}): kp_theta = {report['gains']['kp_theta']:.4g}, "
          f"kd_theta = {report['gains']['kd_theta']:.4g}")
    conf = report["confirmation"]
    for key in ("linear_least_squares", "nonlinear_least_squares", "linear_dominant"):
        fit = conf.get(key)
        if fit:
            print(f"  confirmation, {key.replace('_', ' ')}: zeta {fit['zeta']:.3f}, "
                  f"wn {fit['wn']:.3f} rad/s")
    for note in conf["notes"]:
        print(f"  note: {note}")


def _cmd_tune(args: argparse.Namespace) -> int:
    return _study_verb(args, tune_report, _print_tune)


def design_report(study: Study) -> dict[str, Any]:
    """The ``design`` verb's result: the gain table of the study's design."""
    if study.controller is None:
        raise StudyError("controller: missing section [controller] (design needs rate_hz)")
    model = build_plant(study)
    op = operating_point(model)
    controller = build_controller(study, model, op)
    table = controller.gain_table().as_dict()
    if hasattr(controller, "law"):
        table["continuous_closed_loop_poles"] = [[float(p.real), float(p.imag)] for p in
                                      linearize(model, op, controller=controller).poles()]
    return {"plant": model.name, "study": study.source, **table}


def _print_design(report: dict[str, Any]) -> None:
    print(f"{report['design']} for {report['plant']} at {report['rate_hz']:g} Hz "
          f"(study: {report['study']})")
    width = max(len(g["name"]) for g in report["gains"]) if report["gains"] else 4
    for g in report["gains"]:
        print(f"  {g['name']:<{width}} = {g['value']:>12.6g} {g['unit']:<14} "
              f"({g['multiplies']})")
    if "continuous_closed_loop_poles" in report:
        print("closed-loop poles of the continuous law [1/s]: " + ", ".join(
            f"{re:.4g}{im:+.4g}j" if im else f"{re:.4g}" for re, im in
            report["continuous_closed_loop_poles"]))


def _cmd_design(args: argparse.Namespace) -> int:
    # --method switches the design before the study is validated, so that the chosen
    # method's own keys (--set controller.poles=...) are accepted; gains belong to pid/pd.
    switch = () if args.method is None else (f"controller.kind={args.method}",)
    if args.method in ("lqr", "place", "mpc"):
        switch += ("controller.gains={}",)
    report = design_report(load_study(args.study, switch + tuple(args.set)))
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        _print_design(report)
    return 0


QUICK = {"after_shot_s": 1.0, "burst_count": 3, "jitters_ms": (0.0, 5.0), "tuning_grid": 12}
"""The reduced scenario of ``run --quick`` (used by the tests to stay within CI time)."""
RUN_BURST = {"count": 10, "interval": 1.0}
"""Burst of a study that gives none: ten shots a second apart from its first shot."""
OCP_AFTER_SHOT_S = 0.35


def _versions() -> dict[str, str]:
    out = {"recoilctl": __version__, "python": sys.version.split()[0]}
    for name in ("casadi", "control", "osqp", "cvxpy", "numpy", "scipy"):
        out[name] = importlib.metadata.version(name)
    return out


def _run_scenarios(study: Study, model: PlantModel, op: OperatingPoint, quick: bool
                   ) -> RunScenarios:
    spec = study.scenario
    if not spec.shots:
        raise StudyError("scenario.shots: run needs at least one shot")
    first = spec.shots[0]
    base = build_scenario(study, model, op)
    t_single = first + QUICK["after_shot_s"] if quick else spec.t_end
    single = dataclasses.replace(base, shots=(first,), trigger_jitter=0.0,
                                 t_end=max(t_single, first + 0.01))
    if spec.burst is not None and not quick:
        shots, interval = spec.shots, spec.burst["interval"]
    else:
        count = QUICK["burst_count"] if quick else RUN_BURST["count"]
        interval = spec.burst["interval"] if spec.burst else RUN_BURST["interval"]
        shots = tuple(first + k * interval for k in range(count))
    burst = dataclasses.replace(base, shots=shots, t_end=shots[-1] + interval)
    return RunScenarios(single=single, burst=burst,
                        jitters_ms=QUICK["jitters_ms"] if quick else JITTERS_MS)


def _ocp(study: Study, model: PlantModel, op: OperatingPoint, scenario) -> dict[str, Any]:
    shot = scenario.shots[0]
    sol = physical_limit(model, op, pulse=study.launcher.pulse,
                         recoil_input=scenario.recoil_input, shots=(shot,),
                         t_end=shot + OCP_AFTER_SHOT_S,
                         rate_hz=study.controller.rate_hz if study.controller
                         else DEFAULT_RATE_HZ)
    theta = np.degrees(sol.x[:, model.state_index("theta")])
    return {"status": sol.status, "success": sol.success,
            "peak_deviation_deg": sol.peak_deviation_deg, "exit_error_deg": sol.exit_error_deg,
            "peak_position_excursion_m": sol.peak_position_excursion_m,
            "lead_time_s": sol.lead_time_s(), "solve_time_s": sol.solve_time_s,
            "t": sol.t.tolist(), "theta_deg": theta.tolist()}


def run_job(study: Study, out: Path, *, quick: bool = False, quiet: bool = True
            ) -> tuple[dict[str, Any], int]:
    """The main job; writes ``out`` and returns the results and the exit status."""
    stages = ["linearise", "tune", "designs", "limit", "write"]
    bar = tqdm(total=len(stages), disable=quiet, file=sys.stderr, unit="stage")
    model = build_plant(study)
    op = operating_point(model)
    bar.set_description("linearise")
    resolved = study_as_dict(study)
    summary = {"source": resolved.pop("source"), "plant": study.plant.model,
               "plant_params": resolved.pop("plant")["params"], **resolved}
    results: dict[str, Any] = {"study": summary, "versions": _versions(),
                               "quick": quick, "linear": linearize_report(study)}
    bar.update()
    bar.set_description("analogy tuning")
    tuned = None
    if study.controller is not None and study.controller.kind == "pid":
        if quick:
            study_t = dataclasses.replace(study, tuning=dataclasses.replace(
                study.tuning, grid=QUICK["tuning_grid"]))
        else:
            study_t = study
        tuning = _tuning_of(study_t, model, op)
        tuned = dict(tuning.gains)
        results["tuning"] = tuning.as_dict()
    bar.update()
    scenarios = _run_scenarios(study, model, op, quick)
    designs = design_candidates(study, model, op, tuned=tuned)
    direction = getattr(study.plant.params, "launcher_direction", None)
    entries, singles = validate_designs(
        model, op, designs, scenarios, build_judging(study), launcher_direction=direction,
        progress=None if quiet else (lambda name: bar.set_description(f"design {name}")))
    results["designs"] = entries
    bar.update()
    bar.set_description("physical limit")
    try:
        results["ocp"] = _ocp(study, model, op, scenarios.single)
    except Exception as err:  # noqa: BLE001 -- the yardstick failing must not lose the run
        results["ocp"] = {"status": "failed", "error": f"{type(err).__name__}: {err}"}
    limit = results["ocp"].get("peak_deviation_deg")
    for entry in entries.values():
        peak = entry.get("single", {}).get("metrics", {}).get("peak_deviation_deg")
        entry["ocp_gap"] = peak / limit if peak is not None and limit else None
    results["verdict"] = verdict(entries)
    bar.update()
    bar.set_description("write")
    _write_run(out, study, results, singles)
    bar.update()
    bar.close()
    failed = [n for n, e in entries.items() if e["status"] == "failed"]
    return results, (1 if failed else 0)


def _write_run(out: Path, study: Study, results: dict[str, Any],
               singles: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    params = export_params(study)
    for name, entry in results["designs"].items():
        if "gain_table" in entry:
            export_all(GainTable(**{k: entry["gain_table"][k] for k in (
                "design", "rate_hz", "operating_point", "extra")},
                gains=tuple(Gain(**g) for g in entry["gain_table"]["gains"])),
                out / "gains", name=name, study_params=params, prefix=f"{c_identifier(name)}_")
    for name, ev in singles.items():
        write_atomic(out / "trajectories" / f"{name}.csv", ev.trajectory.to_csv())
    write_atomic(out / "study.json", json.dumps(study_as_dict(study), indent=1,
                                                allow_nan=False))
    write_atomic(out / "versions.json", json.dumps(results["versions"], indent=1))
    write_atomic(out / "metrics.json", json.dumps(
        {"designs": {n: {"status": e["status"], "error": e["error"],
                         **(e.get("single", {}).get("metrics") or {}),
                         "ocp_gap": e.get("ocp_gap")}
                     for n, e in results["designs"].items()},
         "ocp": {k: v for k, v in results["ocp"].items() if k not in ("t", "theta_deg")}},
        indent=1, allow_nan=False))
    write_atomic(out / "results.json", json.dumps(results, allow_nan=False))
    write_report(results, out)


def _print_run(results: dict[str, Any], out: Path) -> None:
    print(f"{'design':<18} {'status':<9} {'exit [deg]':>10} {'peak [deg]':>10} "
          f"{'recovery [s]':>12} {'pos exc [m]':>11} {'gap to limit':>12}")
    for name, e in results["designs"].items():
        m = e.get("single", {}).get("metrics", {})
        print(f"{name:<18} {e['status']:<9} {_fmt(m.get('exit_error_deg'), '10.4f')} "
              f"{_fmt(m.get('peak_deviation_deg'), '10.3f')} "
              f"{_fmt(m.get('recovery_time_s'), '12.3f')} "
              f"{_fmt(m.get('peak_position_excursion_m'), '11.4f')} "
              f"{_fmt(e.get('ocp_gap'), '12.2f')}")
        if e["error"]:
            print(f"  {e['error']}")
    ocp = results["ocp"]
    print(f"physical limit (OCP): {_fmt(ocp.get('peak_deviation_deg'), '.3f')} deg peak "
          f"deviation ({ocp['status']})")
    print(results["verdict"]["text"])
    print(f"report: {out / 'report.html'} (and report.md, metrics.json, gains/)")


def _cmd_run(args: argparse.Namespace) -> int:
    study = load_study(args.study, tuple(args.set))
    out = Path(args.out)
    quiet = args.quiet or not sys.stderr.isatty()
    results, status = run_job(study, out, quick=args.quick, quiet=quiet)
    if args.json:
        print(json.dumps({"out": str(out), "metrics": json.loads(
            (out / "metrics.json").read_text()), "verdict": results["verdict"]}))
    else:
        _print_run(results, out)
    return status


def _cmd_report(args: argparse.Namespace) -> int:
    path = Path(args.run_dir) / "results.json"
    try:
        results = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise StudyError(f"{path}: cannot read the run's results ({err})") from None
    written = write_report(results, Path(args.run_dir))
    print(f"report: {Path(args.run_dir) / 'report.html'} ({len(written)} files)")
    return 0


def _load_metrics(run_dir: str) -> dict[str, Any]:
    path = Path(run_dir) / "metrics.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise StudyError(f"{path}: cannot read the run's metrics ({err})") from None


def compare_runs(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """What changed between two runs' metrics: designs added/removed, changed numbers."""
    da, db = a["designs"], b["designs"]
    changed = {}
    for name in sorted(set(da) & set(db)):
        diffs = {}
        for key in sorted(set(da[name]) | set(db[name])):
            va, vb = da[name].get(key), db[name].get(key)
            if isinstance(va, (int, float)) and isinstance(vb, (int, float)) \
                    and not isinstance(va, bool):
                if va != vb:
                    diffs[key] = {"a": va, "b": vb, "change": vb - va}
            elif va != vb and not isinstance(va, (dict, list)):
                diffs[key] = {"a": va, "b": vb}
        if diffs:
            changed[name] = diffs
    return {"added": sorted(set(db) - set(da)), "removed": sorted(set(da) - set(db)),
            "changed": changed}


def _cmd_compare(args: argparse.Namespace) -> int:
    diff = compare_runs(_load_metrics(args.run_a), _load_metrics(args.run_b))
    if args.json:
        print(json.dumps(diff, allow_nan=False))
        return 0
    for key in ("added", "removed"):
        if diff[key]:
            print(f"{key}: {', '.join(diff[key])}")
    for name, diffs in diff["changed"].items():
        print(name)
        for key, d in diffs.items():
            change = f" ({d['change']:+.4g})" if "change" in d else ""
            print(f"  {key}: {d['a']} -> {d['b']}{change}")
    if not any(diff.values()):
        print("no differences")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.what == "mpc":
        result = bench_mpc.run(quick=args.quick)
        print(json.dumps(result, allow_nan=False) if args.json else bench_mpc.format_table(result))
        return 0
    study = load_study(args.study, tuple(args.set))
    if args.what == "tune":
        if study.controller is None or study.controller.kind != "pid":
            raise StudyError("controller.kind: the tuning benchmark sweeps a planar pid")
        model = build_plant(study)
        result = bench_tuning.run(model, operating_point(model),
                                  base_gains=study.controller.gains, grid=args.grid)
        if args.json:
            print(json.dumps(result, allow_nan=False))
        else:
            print(f"analogy sweep, {result['grid']} x {result['grid']} grid on {model.name}: "
                  f"{result['seconds']:.3f} s median of {result['repeats']} "
                  f"({result['microseconds_per_point']:.1f} us per point)")
            print(f"point by point (linearize + transfer function + fits): "
                  f"{result['baseline_microseconds_per_point']:.0f} us per point, "
                  f"{result['baseline_seconds_estimate']:.1f} s for the grid; "
                  f"ratio {result['speedup']:.0f}x")
    return 0


def _add_study_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study", nargs="?", help="study TOML file (default: built-in study)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a study value, e.g. plant.params.m=1.2")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every verb."""
    parser = _Parser(prog="recoilctl", description="Control design for multirotors carrying a "
                     "projectile-launching device.")
    parser.add_argument("--version", action="version", version=f"recoilctl {__version__}")
    verbs = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    lin = verbs.add_parser("linearize", help="trim, linearise, transfer functions and "
                           "second-order fits")
    _add_study_arguments(lin)
    lin.set_defaults(run=_cmd_linearize)
    sim = verbs.add_parser("simulate", help="nonlinear closed loop through the study's shots, "
                           "with per-shot metrics")
    _add_study_arguments(sim)
    sim.set_defaults(run=_cmd_simulate)
    tun = verbs.add_parser("tune", help="spring-mass-damper analogy tuning (thesis §3.2)")
    _add_study_arguments(tun)
    tun.set_defaults(run=_cmd_tune)
    run = verbs.add_parser("run", help="the whole pipeline: designs, validation, exports, "
                           "report")
    _add_study_arguments(run)
    run.add_argument("--out", default="recoilctl-run", metavar="DIR",
                     help="output folder (default: ./recoilctl-run)")
    run.add_argument("--quick", action="store_true", help="reduced scenarios (shorter runs, "
                     "3-shot burst, jitter 0 and 5 ms, 12 x 12 tuning grid)")
    run.add_argument("--quiet", action="store_true", help="no progress display")
    run.set_defaults(run=_cmd_run)
    rpt = verbs.add_parser("report", help="rebuild a run's report from its saved results")
    rpt.add_argument("run_dir", metavar="RUN_DIR")
    rpt.set_defaults(run=_cmd_report)
    cmp_ = verbs.add_parser("compare", help="what changed between two runs")
    cmp_.add_argument("run_a", metavar="RUN_A")
    cmp_.add_argument("run_b", metavar="RUN_B")
    cmp_.add_argument("--json", action="store_true", help="print one JSON object")
    cmp_.set_defaults(run=_cmd_compare)
    des = verbs.add_parser("design", help="a controller design and its gain table")
    _add_study_arguments(des)
    des.add_argument("--method", choices=("pid", "pd", "lqr", "place", "mpc"),
                     help="design method (default: the study's controller.kind)")
    des.set_defaults(run=_cmd_design)
    ben = verbs.add_parser("bench", help="benchmarks that print measured figures and ratios")
    ben.add_argument("what", choices=("tune", "mpc"), help="what to benchmark (mpc runs its "
                     "fixed planar3dof and quad3d problems; tune sweeps the study)")
    _add_study_arguments(ben)
    ben.add_argument("--grid", type=int, default=100, help="points per gain axis (tune)")
    ben.add_argument("--quick", action="store_true", help="short closed loop (mpc)")
    ben.set_defaults(run=_cmd_bench)
    rep = verbs.add_parser("reproduce", help="the thesis's chapter 3 and 5 tables in "
                           "simulation, as Markdown")
    rep.add_argument("study", nargs="?", help="study TOML file (default: built-in study)")
    rep.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a study value")
    rep.add_argument("--out", metavar="FILE", help="write the page here (default: stdout)")
    rep.set_defaults(run=_cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input)."""
    try:
        args = build_parser().parse_args(argv)
        return args.run(args)
    except UsageError as err:
        print(f"recoilctl: usage error: {err}", file=sys.stderr)
    except USER_ERRORS as err:
        print(f"recoilctl: error: {err}", file=sys.stderr)
    except BrokenPipeError:
        # The reader (e.g. `head`) closed stdout; the output was not wanted any more.
        sys.stdout = open(os.devnull, "w")
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
