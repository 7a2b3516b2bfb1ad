"""The ``recoilctl`` command line: every verb takes a study (or the built-in default).

Bad input of any kind ends with one line on stderr and exit status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np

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
from recoilctl.study import (Study, StudyError, build_controller, build_judging, build_plant,
                             build_scenario, load_study)
from recoilctl.validate import bench_tuning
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
            item["second_order"] = second_order(entry).as_dict()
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


def _cmd_linearize(args: argparse.Namespace) -> int:
    study = load_study(args.study, tuple(args.set))
    report = linearize_report(study)
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        _print_linearize(report, study.source)
    return 0


def simulate_report(study: Study) -> dict[str, Any]:
    """The ``simulate`` verb's result: trajectory and metrics (keys are a public contract)."""
    model = build_plant(study)
    op = operating_point(model)
    controller = build_controller(study, model, op)
    if controller is None:
        raise StudyError("controller: missing section [controller] (simulate needs a design)")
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
    study = load_study(args.study, tuple(args.set))
    report = simulate_report(study)
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        _print_simulate(report, study.source)
    return 0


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


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (no half files)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", encoding="utf-8", dir=path.parent, delete=False,
                                     prefix=f".{path.name}.", suffix=".tmp") as tmp:
        tmp.write(text)
    os.replace(tmp.name, path)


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
    study = load_study(args.study, tuple(args.set))
    report = tune_report(study)
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        _print_tune(report, study.source)
    return 0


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
    if args.method in ("lqr", "place"):
        switch += ("controller.gains={}",)
    report = design_report(load_study(args.study, switch + tuple(args.set)))
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        _print_design(report)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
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
    des = verbs.add_parser("design", help="a controller design and its gain table")
    _add_study_arguments(des)
    des.add_argument("--method", choices=("pid", "pd", "lqr", "place"),
                     help="design method (default: the study's controller.kind)")
    des.set_defaults(run=_cmd_design)
    ben = verbs.add_parser("bench", help="benchmarks that print measured figures and ratios")
    ben.add_argument("what", choices=("tune",), help="what to benchmark")
    _add_study_arguments(ben)
    ben.add_argument("--grid", type=int, default=100, help="points per gain axis (tune)")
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
