"""The ``recoilctl`` command line: every verb takes a study (or the built-in default).

This module only parses arguments and prints; the verbs' work is in :mod:`recoilctl.verbs`,
:mod:`recoilctl.pipeline`, :mod:`recoilctl.records` and :mod:`recoilctl.benchmarks`. Bad input
of any kind ends with one line on stderr and exit status 2, with nothing written; an interrupt
(Ctrl-C) with exit status 130; a library warning is said in one line, never as a raw warning.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from pathlib import Path
from typing import Any, Callable, Sequence

from tqdm import tqdm

from recoilctl import text
from recoilctl.benchmarks import bench_mpc, bench_tuning
from recoilctl.benchmarks.reproduce import reproduction_page
from recoilctl.build import build_plant
from recoilctl.compare import compare_runs, load_metrics
from recoilctl.design import registry
from recoilctl.design.controller import ControllerError
from recoilctl.design.stability import UnstableError
from recoilctl.design.tuning import TuningError
from recoilctl.interrupts import stop_if, watching
from recoilctl.io import write_atomic
from recoilctl.launch import INTERRUPTED
from recoilctl.ocp.params import ParameterError
from recoilctl.ocp.recoil import RecoilError
from recoilctl.ocp.trim import TrimError, operating_point
from recoilctl.pipeline import QUICK, run
from recoilctl.records import check_target, write_run
from recoilctl.report import write_report
from recoilctl.study import Study, StudyError, load_study
from recoilctl.verbs import design_report, linearize_report, simulate_report, tune_report
from recoilctl.version import __version__

USER_ERRORS = (StudyError, ParameterError, TrimError, ControllerError, RecoilError,
               UnstableError, TuningError)


class UsageError(Exception):
    """Command-line usage is wrong (reported in one line, exit 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of argparse's usage block
        raise UsageError(message)


def _study(args: argparse.Namespace, *switch: str) -> Study:
    return load_study(args.study, switch + tuple(args.set))


def _emit(args: argparse.Namespace, report: dict[str, Any], show: Callable[[], None]) -> int:
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        show()
    return 0


def _study_verb(compute: Callable[[Study], dict[str, Any]],
                show: Callable[[dict[str, Any], str], None]) -> Callable[..., int]:
    def verb(args: argparse.Namespace) -> int:
        study = _study(args)
        report = compute(study)
        return _emit(args, report, lambda: show(report, study.source))
    return verb


def _cmd_design(args: argparse.Namespace) -> int:
    # --method switches the kind before the study is validated, like --set controller.kind:
    # the file's settings of another kind are left out, the method's own keys accepted.
    report = design_report(_study(args, *(() if args.method is None
                                          else (f"controller.kind={args.method}",))))
    return _emit(args, report, lambda: text.design(report))


def _cmd_run(args: argparse.Namespace) -> int:
    study = _study(args)
    out = Path(args.out)
    check_target(out)
    names = tuple(args.designs.split(",")) if args.designs else None
    quiet = args.quiet or not sys.stderr.isatty()
    with watching() as interrupted:
        with tqdm(disable=quiet, file=sys.stderr, unit="stage", bar_format="{desc}") as bar:
            result = run(study, quick=args.quick, designs=names,
                         progress=bar.set_description_str)
        stop_if(interrupted)
        write_run(result, out)
    results = result.results()
    if args.json:
        print(json.dumps({"out": str(out), "metrics": result.metrics(),
                          "verdict": results["verdict"]}, allow_nan=False))
    else:
        text.run(results, out)
    return 1 if result.failed else 0


def _cmd_report(args: argparse.Namespace) -> int:
    path = Path(args.run_dir) / "results.json"
    try:
        results = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise StudyError(f"{path}: cannot read the run's results ({err})") from None
    written = write_report(results, Path(args.run_dir))
    print(f"report: {Path(args.run_dir) / 'report.html'} ({len(written)} files)")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    diff = compare_runs(load_metrics(args.run_a), load_metrics(args.run_b))
    return _emit(args, diff, lambda: text.compare(diff))


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.what == "mpc":
        result = bench_mpc.run(quick=args.quick)
        return _emit(args, result, lambda: print(bench_mpc.format_table(result)))
    study = _study(args)
    if study.controller is None or study.controller.kind != "pid":
        raise StudyError("controller.kind: the tuning benchmark sweeps a planar pid")
    model = build_plant(study)
    result = bench_tuning.run(model, operating_point(model), base_gains=study.controller.gains,
                              grid=args.grid)
    return _emit(args, result, lambda: text.bench_tune(result, model.name))


def _cmd_reproduce(args: argparse.Namespace) -> int:
    page = reproduction_page(_study(args))
    if args.out:
        write_atomic(Path(args.out), page)
    else:
        sys.stdout.write(page)
    return 0


def _study_arguments(parser: argparse.ArgumentParser, *, json_flag: bool = True) -> None:
    parser.add_argument("study", nargs="?", help="study TOML file (default: built-in study)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a study value, e.g. plant.params.m=1.2")
    if json_flag:
        parser.add_argument("--json", action="store_true", help="print one JSON object")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every verb."""
    parser = _Parser(prog="recoilctl", description="Control design for multirotors carrying a "
                     "projectile-launching device.")
    parser.add_argument("--version", action="version", version=f"recoilctl {__version__}")
    verbs = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    def verb(name: str, doc: str, command: Callable[..., int], *, study: bool = True,
             json_flag: bool = True) -> argparse.ArgumentParser:
        sub = verbs.add_parser(name, help=doc)
        if study:
            _study_arguments(sub, json_flag=json_flag)
        sub.set_defaults(run=command)
        return sub

    verb("linearize", "trim, linearise, transfer functions and second-order fits",
         _study_verb(linearize_report, text.linearize))
    verb("simulate", "nonlinear closed loop through the study's shots, with per-shot metrics",
         _study_verb(simulate_report, text.simulate))
    verb("tune", "spring-mass-damper analogy tuning (thesis §3.2)",
         _study_verb(tune_report, text.tune))
    run_ = verb("run", "the whole pipeline: designs, validation, exports, report", _cmd_run)
    run_.add_argument("--out", default="recoilctl-run", metavar="DIR",
                      help="output folder (default: ./recoilctl-run)")
    run_.add_argument("--quick", action="store_true", help=f"reduced scenarios ({QUICK})")
    run_.add_argument("--designs", metavar="A,B,...", help="only these candidate designs")
    run_.add_argument("--quiet", action="store_true", help="no progress display")
    rpt = verb("report", "rebuild a run's report from its saved results", _cmd_report,
               study=False)
    rpt.add_argument("run_dir", metavar="RUN_DIR")
    cmp_ = verb("compare", "what changed between two runs", _cmd_compare, study=False)
    cmp_.add_argument("run_a", metavar="RUN_A")
    cmp_.add_argument("run_b", metavar="RUN_B")
    cmp_.add_argument("--json", action="store_true", help="print one JSON object")
    des = verb("design", "a controller design and its gain table", _cmd_design)
    des.add_argument("--method", choices=registry.names(),
                     help="design method (default: the study's controller.kind)")
    ben = verb("bench", "benchmarks that print measured figures and ratios", _cmd_bench)
    ben.add_argument("what", choices=("tune", "mpc"), help="what to benchmark (mpc runs its "
                     "fixed planar3dof and quad3d problems; tune sweeps the study)")
    ben.add_argument("--grid", type=int, default=100, help="points per gain axis (tune)")
    ben.add_argument("--quick", action="store_true", help="short closed loop (mpc)")
    rep = verb("reproduce", "the thesis's chapter 3 and 5 tables in simulation, as Markdown",
               _cmd_reproduce, json_flag=False)
    rep.add_argument("--out", metavar="FILE", help="write the page here (default: stdout)")
    return parser


def _say_warning(message: Any, category: type[Warning], filename: str, lineno: int,
                 file: Any = None, line: str | None = None) -> None:
    """A library warning as one line of the project's (no source line, no traceback)."""
    origin = Path(filename).parent.name or "python"
    print(f"recoilctl: warning ({origin}): {str(message).splitlines()[0]}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 1 a design failed, 2 bad input, 130
    interrupted)."""
    with warnings.catch_warnings(), watching() as interrupted:
        warnings.showwarning = _say_warning
        try:
            args = build_parser().parse_args(argv)
            status = args.run(args)
            stop_if(interrupted)  # the verb finished although a solver swallowed Ctrl-C
            return status
        except UsageError as err:
            print(f"recoilctl: usage error: {err}", file=sys.stderr)
        except USER_ERRORS as err:
            print(f"recoilctl: error: {err}", file=sys.stderr)
        except KeyboardInterrupt:
            print("recoilctl: interrupted; nothing was written", file=sys.stderr)
            return INTERRUPTED
        except BrokenPipeError:
            # The reader (e.g. `head`) closed stdout; the output was not wanted any more.
            sys.stdout = open(os.devnull, "w")
            return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
