"""The verbs' commands: parsed arguments in, the verb's work done, its result printed.

Each ``cmd_*`` takes the :mod:`argparse` namespace :func:`recoilctl.cli.command_line.build_parser`
made and returns the exit status; the work itself is in :mod:`recoilctl.job.verbs`,
:mod:`recoilctl.job.pipeline`, :mod:`recoilctl.job.run_folder`,
:mod:`recoilctl.campaign.campaign_folder`,
:mod:`recoilctl.sweep.sweep_folder` and :mod:`recoilctl.benchmarks`, and the text in
:mod:`recoilctl.cli.text`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Callable

from tqdm import tqdm

from recoilctl.cli import text
from recoilctl.job.autopilot_verbs import export_verb, import_verb
from recoilctl.benchmarks.reproduce import reproduction_page
from recoilctl.benchmarks.verb import bench
from recoilctl.campaign.campaign_batches import read_records
from recoilctl.campaign.campaign_folder import RECORDS, fly
from recoilctl.job.compare import compare_runs, load_metrics
from recoilctl.design.gains import ExportError
from recoilctl.base.executors import default_workers, executor
from recoilctl.base.interrupts import stop_if, watching
from recoilctl.base.io import write_atomic
from recoilctl.job.pipeline import run
from recoilctl.job.run_folder import check_target, write_run
from recoilctl.report import write_report
from recoilctl.study import Study, StudyError, load_study, vehicle_study
from recoilctl.sweep.sweep_folder import run_sweep
from recoilctl.sweep.space import parse_range, parse_values
from recoilctl.job.verbs import codegen_report, design_report


def _noted(study: Study, said: tuple[str, ...] = ()) -> Study:
    """``study``, its plant's notes (what its parameter file said) on standard error, but
    those in ``said`` (what the command's own report says)."""
    for note in study.plant.notes:
        if note not in said:
            print(f"recoilctl: {note}", file=sys.stderr)
    return study


def _study(args: argparse.Namespace, *switch: str) -> Study:
    return _noted(load_study(args.study, switch + tuple(args.set)))


def _executor_name(args: argparse.Namespace) -> str:
    """The executor asked for: ``--executor``, else dask with ``--scheduler``, else processes."""
    return args.executor or ("dask" if args.scheduler else "processes")


def _emit(args: argparse.Namespace, report: dict[str, Any], show: Callable[[], None]) -> int:
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        show()
    return 0


def study_verb(compute: Callable[[Study], dict[str, Any]],
                show: Callable[[dict[str, Any], str], None]) -> Callable[..., int]:
    def verb(args: argparse.Namespace) -> int:
        study = _study(args)
        report = compute(study)
        return _emit(args, report, lambda: show(report, study.source))
    return verb


def cmd_design(args: argparse.Namespace) -> int:
    # --method switches the kind before the study is validated, like --set controller.kind:
    # the file's settings of another kind are left out, the method's own keys accepted.
    report = design_report(_study(args, *(() if args.method is None
                                          else (f"controller.kind={args.method}",))))
    return _emit(args, report, lambda: text.design(report))


def cmd_codegen(args: argparse.Namespace) -> int:
    study = _study(args, *(() if args.method is None else (f"controller.kind={args.method}",)))
    report = codegen_report(study, Path(args.out), "float32" if args.float32 else "float64")
    return _emit(args, report, lambda: text.codegen(report))


def cmd_run(args: argparse.Namespace) -> int:
    study = _study(args)
    out = Path(args.out)
    check_target(out)
    names = tuple(args.designs.split(",")) if args.designs else None
    quiet = args.quiet or not sys.stderr.isatty()
    if args.campaign is not None and args.campaign < 1:
        raise StudyError(f"--campaign: give at least 1 sample (got {args.campaign})")
    if args.workers is not None and args.workers < 1:
        raise StudyError(f"--workers: must be at least 1 (got {args.workers})")
    if args.scheduler is not None and not args.campaign:
        raise StudyError("--scheduler: only a campaign's batches run on a Dask cluster (give "
                         "--campaign N)")
    with watching() as interrupted:
        with tqdm(disable=quiet, file=sys.stderr, unit="stage", bar_format="{desc}") as bar:
            flown = _counter(bar, f"campaign: {{}} samples flown ({args.campaign} per design)")
            result = run(study, quick=args.quick, designs=names,
                         progress=bar.set_description_str,
                         workers=1 if _executor_name(args) == "serial" else
                         args.workers or default_workers(),
                         campaign=args.campaign or 0,
                         pool=lambda: executor(_executor_name(args), workers=args.workers,
                                               scheduler=args.scheduler), flown=flown)
        stop_if(interrupted)
        write_run(result, out)
    results = result.results()
    if args.json:
        report = {"out": str(out), "metrics": result.metrics(), "verdict": results["verdict"]}
        if result.robustness is not None:
            report["robust_verdict"] = results["robustness"]["verdict"]
        print(json.dumps(report, allow_nan=False))
    else:
        text.run(results, out)
    return 1 if result.failed else 0


def _counter(bar: tqdm, template: str) -> Callable[[int], None]:
    done = 0

    def count(samples: int) -> None:
        nonlocal done
        done += samples
        bar.set_description_str(template.format(done))
    return count


def cmd_report(args: argparse.Namespace) -> int:
    path = Path(args.run_dir) / "results.json"
    try:
        results = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise StudyError(f"{path}: cannot read the run's results ({err})") from None
    written = write_report(results, Path(args.run_dir))
    print(f"report: {Path(args.run_dir) / 'report.html'} ({len(written)} files)")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    diff = compare_runs(load_metrics(args.run_a), load_metrics(args.run_b))
    return _emit(args, diff, lambda: text.compare(diff))


def cmd_bench(args: argparse.Namespace) -> int:
    result, table = bench(args.what, _study(args), quick=args.quick, grid=args.grid)
    return _emit(args, result, lambda: print(table))


def cmd_export(args: argparse.Namespace) -> int:
    # A range error (or a design without an attitude block) is bad input: one line, exit 2.
    try:
        result, written = export_verb(_study(args), args.autopilot, args.design, args.out)
    except ExportError as err:
        raise StudyError(f"--design {args.design}: {err}") from None
    report = {"autopilot": result.autopilot, "design": args.design, "values": result.values,
              "exact": result.exact, "residual": result.residual,
              "warnings": list(result.warnings), "files": [str(p) for p in written]}
    return _emit(args, report, lambda: text.exported(report, result.files))


def cmd_import(args: argparse.Namespace) -> int:
    # --airframe: the plant is the file's own vehicle, a multirotor of its rotor layout; its
    # notes are printed but for the hover check, which the report's own hover line says.
    study = vehicle_study(args.file, args.study, tuple(args.set)) if args.airframe \
        else _study(args)
    try:
        report = import_verb(study, args.autopilot, args.file)
    except ExportError as err:
        raise StudyError(str(err)) from None
    if args.airframe:
        _noted(study, said=(report["hover"]["line"],) if report["hover"] else ())
    return _emit(args, report, lambda: text.imported(report, args.autopilot))


def cmd_campaign(args: argparse.Namespace) -> int:
    out = Path(args.out)
    with tqdm(disable=not sys.stderr.isatty(), file=sys.stderr, unit="sample",
              smoothing=0.05) as bar:
        try:
            result = fly(_study(args), out, samples=args.samples,
                         designs=tuple(args.designs.split(",")) if args.designs else None,
                         kind=_executor_name(args), workers=args.workers,
                         scheduler=args.scheduler, resume=args.resume, progress=bar.update,
                         started=lambda total: bar.reset(total=total))
        except KeyboardInterrupt:
            kept = len(read_records(out / RECORDS))
            if not kept:
                raise
            raise KeyboardInterrupt(f"interrupted; {kept} sample records kept in "
                                    f"{out / RECORDS}, no summary (--resume completes the "
                                    "campaign)") from None
    return _emit(args, result.report, lambda: text.campaign(result.report, out))


def cmd_sweep(args: argparse.Namespace) -> int:
    axes = [parse_range(spec, lhs=args.lhs is not None) for spec in args.param] + [
        parse_values(spec) for spec in args.values]
    out = Path(args.out)
    with tqdm(disable=not sys.stderr.isatty(), file=sys.stderr, unit="point",
              smoothing=0.05) as bar:
        result = run_sweep(args.study, tuple(args.set), axes, out, lhs=args.lhs,
                           seed=args.seed, samples=args.samples,
                           executor_name=_executor_name(args), workers=args.workers,
                           scheduler=args.scheduler, progress=bar.update,
                           started=lambda total: bar.reset(total=total))
    _emit(args, result.report, lambda: text.sweep(result.report, out))
    return 0 if result.report["counts"]["ok"] else 1  # no point flew: nothing to compare


def cmd_reproduce(args: argparse.Namespace) -> int:
    page = reproduction_page(_study(args))
    if args.out:
        write_atomic(Path(args.out), page)
    else:
        sys.stdout.write(page)
    return 0
