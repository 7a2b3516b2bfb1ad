"""The run folder: what the main job leaves behind, written so that it is whole or absent.

Layout (a public contract): ``results.json``, ``metrics.json``, ``study.json`` (the resolved
study), ``versions.json``, ``gains/<design>.{json,csv,toml,h}``, ``code/<design>.{h,c}`` (the
design as a C99 module, for every design whose kind has a code generator and whose gain table
rebuilds it), ``trajectories/<design>.csv`` and the report (``report.html``, ``report.md``,
``figures/``, ``tables/``).

``autopilot/`` holds every design as PX4 and ArduPilot parameter files, a cascade-ff design's
feed-forward profile as CSV and C, and ``index.json`` (:mod:`recoilctl.job.autopilot_verbs`).

Everything is written into a fresh folder beside the target and moved into place at the end,
so an interrupted or failed write leaves the previous run folder (or none), never one that
looks complete. A folder that holds something other than a run is never replaced.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from recoilctl.study.build import export_params
from recoilctl.design.codegen import CodegenError, code_from_table
from recoilctl.design.export import c_identifier, export_all
from recoilctl.base.executors import fork_map
from recoilctl.job.autopilot_verbs import write_run_autopilot
from recoilctl.base.io import write_atomic
from recoilctl.job.pipeline import RunResult
from recoilctl.report import figure_names, render_figure, write_report
from recoilctl.study import StudyError, study_as_dict

RUN_MARKER = "results.json"
"""The file that makes a folder a run folder."""


def check_target(out: Path) -> None:
    """Refuse a target that exists and is not a run folder (before any work is done).

    Raises
    ------
    StudyError
        Naming ``--out`` and the folder.
    """
    if out.exists() and (not out.is_dir() or (any(out.iterdir())
                                                and not (out / RUN_MARKER).is_file())):
        raise StudyError(f"--out {out}: exists and is not a recoilctl run folder (it would be "
                         "replaced); choose a new or empty folder")


def _dump(data: Any, *, indent: int | None = 1) -> str:
    return json.dumps(data, indent=indent, allow_nan=False)


def _write_designs(folder: Path, result: RunResult) -> None:
    """Every design's gain table exports, C module, trajectory and autopilot files, made on
    the plant model and trim the job built."""
    params = export_params(result.study)
    for name, design in result.designs.items():
        if design.gain_table is not None:
            export_all(design.gain_table, folder / "gains", name=name, study_params=params,
                       prefix=f"{c_identifier(name)}_")
            try:
                code = code_from_table(design.gain_table, result.model, None, name=name,
                                       study_params=params)
            except CodegenError:
                code = None  # the gain table does not determine this design's code
            if code is not None:
                code.write(folder / "code")
        if design.trajectory is not None:
            write_atomic(folder / "trajectories" / f"{name}.csv", design.trajectory.to_csv())
    write_run_autopilot(folder, {n: d.gain_table for n, d in result.designs.items()
                                 if d.gain_table is not None}, model=result.model, op=result.op)


def _write_part(job: tuple[Path, RunResult, dict[str, Any]], part: str | None
                ) -> bytes | None:
    """The designs' files written (``None``), or the report's figure ``part`` rendered."""
    folder, result, results = job
    if part is None:
        _write_designs(folder, result)
        return None
    return render_figure(results, part)


def _write_into(folder: Path, result: RunResult) -> None:
    results = result.results()
    # The designs' files and each of the report's figures are independent: made side by side.
    names = figure_names(results)
    done = dict(fork_map(_write_part, (folder, result, results), [None, *names]))
    write_report(results, folder, figures={name: done[name] for name in names})
    write_atomic(folder / "study.json", _dump(study_as_dict(result.study)))
    write_atomic(folder / "versions.json", _dump(results["versions"]))
    write_atomic(folder / "metrics.json", _dump(result.metrics()))
    write_atomic(folder / RUN_MARKER, _dump(results, indent=None))


def write_run(result: RunResult, out: str | os.PathLike[str]) -> Path:
    """Write the run folder ``out`` (module docstring) and return it.

    Raises
    ------
    StudyError
        If ``out`` exists and is not a run folder.
    """
    out = Path(out)
    check_target(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.partial-"))
    try:
        _write_into(staging, result)
        staging.chmod(0o755)
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
            os.replace(out, old / out.name)
            os.replace(staging, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return out
