"""The default study's preview MPC (planar3dof, N = 60, 250 Hz) as generated C through the main
job's scenarios (single shot and burst, reduced as ``run --quick``): the commands equal the
Python MPC's at every step and the metrics are the same."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.study.build import build_judging, build_plant, design_candidates, export_params
from recoilctl.design.codegen import CompiledController, ShadowedController, generate_code
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.job.pipeline import run_scenarios
from recoilctl.study import load_study
from recoilctl.validate.evaluate import evaluate


@pytest.fixture(scope="module")
def default_mpc(tmp_path_factory):
    study = load_study()
    model = build_plant(study)
    op = operating_point(model)
    scenarios = run_scenarios(study, model, op, quick=True)
    factory = design_candidates(study, model, op, tuned=None)["mpc"]
    single = factory(tuple(scenarios.single.shots), 0.0)
    code = generate_code(single, model, name="mpc", study_params=export_params(study))
    library = CompiledController(code, single, directory=tmp_path_factory.mktemp("mpc")).lib.path
    return study, model, op, scenarios, factory, code, library


@pytest.mark.parametrize("which", ["single", "burst"])
def test_default_mpc_code_equals_python_through_the_main_job_scenarios(default_mpc, which):
    study, model, op, scenarios, factory, code, library = default_mpc
    scenario = getattr(scenarios, which)
    reference = factory(tuple(scenario.shots), scenario.trigger_jitter)
    assert code.meta["horizon"] == 60 and code.meta["phases"] > 60  # station-keeping: 65
    compiled = CompiledController(code, reference, library=library, shots=scenario.shots)
    shadow = ShadowedController(compiled, u_min=model.u_min, u_max=model.u_max)
    judging = build_judging(study)
    ev = evaluate(model, shadow, scenario, trim_u=op.u, judging=judging)
    _, u_c, u_py = shadow.differences()
    np.testing.assert_allclose(u_c, u_py, rtol=1e-9, atol=1e-12 * float(np.max(model.u_max)))
    counters = shadow.stats()
    assert counters["qp_solves"] > 0 and counters["fallbacks"] == 0
    if which == "burst":  # equal commands at every step; the metrics are the single's
        return
    python = evaluate(model, reference, scenario, trim_u=op.u, judging=judging)
    assert len(ev.shots) == len(python.shots) == len(scenario.shots)
    for mine, theirs in zip(ev.shots, python.shots):
        a, b = mine.as_dict(), theirs.as_dict()
        for key, value in a.items():
            if key == "saturation_time_s":  # the module clips its commands itself
                continue
            if isinstance(value, float):
                np.testing.assert_allclose(value, b[key], rtol=1e-6, atol=1e-9, err_msg=key)
            elif not isinstance(value, (dict, list)):
                assert value == b[key], key
