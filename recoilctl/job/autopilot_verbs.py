"""The autopilot verbs on a study: ``recoilctl export`` (a candidate design as an autopilot's
parameter files), ``recoilctl import`` (a vehicle's parameter file as a ``cascade`` design on
the study's plant, with what the file holds beyond the documented ranges, what it holds that is
not used, and its hover throttle against the plant's) and the run folder's ``autopilot/`` (the
files themselves: :mod:`recoilctl.design.autopilot.parameter_files`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from recoilctl.base.io import write_atomic
from recoilctl.design.autopilot.cascade_kind import DEFAULT_HEIGHT
from recoilctl.design.autopilot.parameter_files import (SUFFIX, AutopilotExport, export_design,
                                                        import_parameters, loop_rate_check,
                                                        read_parameters, run_folder_files)
from recoilctl.design.autopilot.ranges import range_warnings
from recoilctl.design.autopilot.vehicle_files import hover_comparison
from recoilctl.design.gains import GainTable
from recoilctl.job.pipeline import recorded_plan, select
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint, operating_point
from recoilctl.study.build import analogy_tuning, build_plant, design_candidates
from recoilctl.study import Study


def write_run_autopilot(folder: Path, designs: dict[str, GainTable], *, model: PlantModel,
                        op: OperatingPoint) -> None:
    """Write ``autopilot/`` of a run folder (module docstring): ``designs`` mapped on the
    plant ``model`` and its trim ``op`` the main job built them on."""
    files, _ = run_folder_files(designs, model, op)
    for rel, text in files.items():
        write_atomic(folder / "autopilot" / rel, text)


def study_design(study: Study, name: str) -> tuple[PlantModel, OperatingPoint, GainTable]:
    """The main job's candidate ``name`` of ``study``, built for the shots the main job
    records it for (:func:`recoilctl.job.pipeline.recorded_plan`; the analogy tuning runs first
    for a study with a planar PID, as in the main job).

    Raises
    ------
    StudyError
        For a name that is not a candidate of the study (:func:`recoilctl.job.pipeline.select`).
    """
    model = build_plant(study)
    op = operating_point(model)
    tuned = None
    if study.controller is not None and study.controller.kind == "pid":
        # As the main job does: the tuned PID is the cascade baselines' source.
        tuned = dict(analogy_tuning(study, model, op).gains)
    candidates = design_candidates(study, model, op, tuned=tuned)
    factory = select(candidates, (name,))[name]
    return model, op, recorded_plan(study, model, op).build(factory).gain_table()


def export_verb(study: Study, autopilot: str, design: str, out: str | None
                ) -> tuple[AutopilotExport, list[Path]]:
    """``recoilctl export px4|ardupilot``: the files of ``design``; written beside ``out``
    (the parameter file at ``out``, a profile as ``<stem>.ff.csv``/``.ff.h``) when given."""
    model, op, table = study_design(study, design)
    result = export_design(design, table, model, op, autopilot)
    written: list[Path] = []
    if out is not None:
        target = Path(out)
        stem = target.name[:-len(SUFFIX[autopilot])] if target.name.endswith(
            SUFFIX[autopilot]) else target.stem
        for rel, text in result.files.items():
            path = target if rel.endswith(SUFFIX[autopilot]) else \
                target.with_name(f"{stem}.ff{rel.rsplit('.ff', 1)[1]}")
            written.append(write_atomic(path, text))
    return result, written


def import_verb(study: Study, autopilot: str, path: str) -> dict[str, Any]:
    """``recoilctl import px4|ardupilot FILE``: the cascade the file describes on the study's
    plant, its closed-loop poles, and the ``[controller]`` that makes it a study's baseline;
    ``warnings``, one line per value outside its documented display range (imported as it
    is); ``ignored``, the file's parameters nothing read, by name; ``hover``, the file's hover
    throttle against the plant's :math:`1 / (T/W)` (``None`` for a file without one or a plant
    without rotors' thrust); ``loop_rate``, the file's rate-loop rate against the cascade's
    (``None`` for a file without it,
    :func:`~recoilctl.design.autopilot.parameter_files.loop_rate_check`).

    Raises
    ------
    ExportError
        For a file that cannot be read, a value outside a limit the firmware enforces, or a
        cascade the plant cannot carry (one line each).
    """
    model = build_plant(study)
    op = operating_point(model)
    rate = study.controller.rate_hz if study.controller else 250.0
    parsed = read_parameters(path, autopilot)
    ctrl, ignored = import_parameters(parsed, model, op, rate_hz=rate)
    hover = None if not model.thrust_to_weight else hover_comparison(
        parsed.values, autopilot, hover_fraction=1.0 / model.thrust_to_weight)
    if hover is not None:
        ignored = [n for n in ignored if n not in hover.read]
    table = ctrl.gain_table()
    poles = linearize(model, op, controller=ctrl).poles()
    own = [g for g in table.gains if g.name in parsed.values or g.name in DEFAULT_HEIGHT]
    snippet = ["[controller]", 'kind = "cascade"', f'autopilot = "{autopilot}"',
               f"rate_hz = {rate:g}"]
    airframe_given = {n: v for n, v in parsed.values.items()
                      if n.startswith("CA_ROTOR") or n in ("FRAME_CLASS", "FRAME_TYPE")}
    if airframe_given:
        snippet.append("airframe = {" + ", ".join(f"{k} = {v!r}" for k, v in
                                                 airframe_given.items()) + "}")
    snippet.append("[controller.gains]")
    snippet += [f"{g.name} = {g.value!r}" for g in own]
    return {"autopilot": autopilot, "file": str(path), "plant": model.name,
            "design": table.as_dict(), "ignored": ignored,
            "warnings": list(range_warnings(parsed.values, autopilot)),
            "hover": None if hover is None else {
                "parameter": hover.parameter, "file_value": hover.file_value,
                "implied": hover.implied, "motor_output": hover.output,
                "agrees": hover.agrees, "line": hover.line()},
            "loop_rate": loop_rate_check(parsed.values, autopilot, rate),
            "continuous_closed_loop_poles": [[float(p.real), float(p.imag)] for p in poles],
            "stable": bool(np.all(poles.real <= 1e-9 * max(1.0, float(np.max(np.abs(poles)))))),
            "study_controller": "\n".join(snippet) + "\n"}
