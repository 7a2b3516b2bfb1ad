"""``recoilctl reproduce``: the thesis's chapter 3 and 5 tables for a planar3dof study.

The study's PID is tuned by the analogy (thesis §3.2), the six Fig. 5.6 configurations are
scaled from it and run on the study's plant and on the thesis's rig, and the page
(:func:`recoilctl.benchmarks.reproduction.render`) sets them beside the printed numbers.
"""

from __future__ import annotations

import dataclasses

from recoilctl.benchmarks.reproduction import Burst, chapter5, fig314, render
from recoilctl.study.build import analogy_tuning, build_judging, build_plant
from recoilctl.design.laws.presets import reference_gains
from recoilctl.ocp.plants import rig2d
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import Study, StudyError

REPRODUCE_COMMAND = "recoilctl reproduce --out benchmarks/REPRODUCTION.md"
"""The command that writes the committed page (named in the README)."""


def reproduction_page(study: Study) -> str:
    """The REPRODUCTION page for a planar3dof study: its tuned PID and the thesis's rig.

    Raises
    ------
    StudyError
        For another plant, or a study without a launcher or a pid controller.
    """
    if study.plant.model != "planar3dof":
        raise StudyError(f"plant.model: reproduce runs the thesis's planar3dof and rig2d "
                         f"comparisons, not {study.plant.model}")
    if study.launcher is None:
        raise StudyError("launcher: missing section [launcher] (reproduce fires the thesis's "
                         "shots)")
    model = build_plant(study)
    op = operating_point(model)
    tuned = analogy_tuning(study, model, op)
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
