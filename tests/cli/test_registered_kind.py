"""A design kind registered here alone goes through every place that reads the registry: study
validation, ``design --method``, the main job's candidates, export and rebuild. Two broken
candidates of the same kind show how failures are reported: one that cannot be built, one
whose burst cannot be built (its single shot ran, so it is ``failed: burst``, not ``ok``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from recoilctl.study.build import build_controller, build_plant
from recoilctl.cli.command_line import main
from recoilctl.design import registry
from recoilctl.design.export import read_json, rebuild
from recoilctl.design.kind import CandidateBase, DesignKind, DesignSpec, Option, number
from recoilctl.design.laws.lqr_kind import rebuild_state_feedback
from recoilctl.design.laws.lqr import default_weights, lqr, state_feedback
from recoilctl.linearize import linearize
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import StudyError, load_study

NAME = "lqr-stiff"


def stiff_lqr(spec: DesignSpec):
    """Bryson's LQR with every state weight multiplied by ``stiffness``, as its own kind."""
    q, r = default_weights(spec.model)
    scale = spec.options.get("stiffness", 10.0)
    base = lqr(spec.model, spec.op, Q={k: scale * v for k, v in q.items()}, R=r,
               rate_hz=spec.rate_hz)
    return state_feedback(spec.model, spec.op, linearize(spec.model, spec.op), kind=NAME,
                          gain=base.K, integral=(), rate_hz=spec.rate_hz,
                          saturate=spec.saturate, extra=dict(base.extra))


def candidates(base: CandidateBase):
    def broken(shots, jitter):
        raise RuntimeError("deliberately broken design")

    def broken_in_bursts(shots, jitter):
        if len(shots) > 1:
            raise RuntimeError("deliberately broken burst")
        return stiff_lqr(base.spec(shots, jitter))

    return {NAME: lambda shots, jitter: stiff_lqr(base.spec(shots, jitter)),
            "broken": broken, "burst-broken": broken_in_bursts}


KIND = DesignKind(
    name=NAME, summary="LQR with stiffer state weights (a test's own kind)", build=stiff_lqr,
    rebuild=rebuild_state_feedback, candidates=candidates,
    options=(Option("stiffness", "1", "state weight multiplier",
                    lambda v: number(v, minimum=1.0)),))


@pytest.fixture(scope="module", autouse=True)
def registered():
    registry.register(KIND)
    yield KIND
    registry.unregister(NAME)


def test_study_validation_reads_the_registry():
    study = load_study(None, (f"controller.kind={NAME}", "controller.stiffness=4"))
    assert study.controller.kind == NAME and study.controller.options == {"stiffness": 4.0}
    with pytest.raises(StudyError, match=r"^controller\.stiffness: must be >= 1"):
        load_study(None, (f"controller.kind={NAME}", "controller.stiffness=0.5"))
    with pytest.raises(StudyError, match=r"^controller\.horizon: unknown key"):
        load_study(None, (f"controller.kind={NAME}", "controller.horizon=5"))


def test_design_method_offers_the_registered_kind(capsys):
    assert main(["design", "--method", NAME, "--json", "--set", "controller.stiffness=4"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["design"] == NAME
    study = load_study(None, ("controller.kind=lqr",))
    model = build_plant(study)
    plain = build_controller(study, model, operating_point(model)).gain_table().values()
    ours = {g["name"]: g["value"] for g in doc["gains"]}
    assert ours.keys() == plain.keys()
    # Stiffer state weights, same effort weight: the position gain grows.
    assert abs(ours["K[F1,x]"]) > abs(plain["K[F1,x]"])


def test_run_exports_and_rebuilds_the_registered_kind(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(["run", "--quick", "--quiet", "--json", "--out", str(out),
                   "--designs", f"{NAME},broken,burst-broken"])
    doc = json.loads(capsys.readouterr().out)
    assert status == 1  # a design failed; the others are not lost
    designs = doc["metrics"]["designs"]
    assert list(designs) == [NAME, "broken", "burst-broken"]
    assert designs[NAME]["status"] == "ok" and designs[NAME]["peak_deviation_deg"] > 0
    assert designs["broken"]["status"] == "failed"
    assert designs["broken"]["error"] == "RuntimeError: deliberately broken design"
    # the firing-rate search flies bursts too
    assert designs["burst-broken"]["status"] == "failed: burst, firing rate"
    assert "deliberately broken burst" in designs["burst-broken"]["error"]
    # The single shot of the design whose burst failed still ran, and is reported.
    assert designs["burst-broken"]["peak_deviation_deg"] == designs[NAME]["peak_deviation_deg"]
    assert "deliberately broken design" in (out / "report.md").read_text()

    exported = read_json(out / "gains" / f"{NAME}.json")
    model = build_plant(load_study())
    op = operating_point(model)
    again = rebuild(exported.table, model, op, study_params=exported.study_params)
    assert again.kind == NAME
    expected = stiff_lqr(DesignSpec(model=model, op=op, rate_hz=250.0))
    x = op.x + 0.01 * np.arange(model.nx)
    np.testing.assert_allclose(again.step(0.0, x, again.initial_internal())[0],
                               expected.step(0.0, x, expected.initial_internal())[0],
                               rtol=1e-12)
    assert not (out / "gains" / "broken.json").exists()


def test_a_kind_is_registered_once():
    with pytest.raises(ValueError, match="already registered"):
        registry.register(KIND)
    assert registry.kind(NAME) is KIND
    with pytest.raises(registry.UnknownKindError, match="unknown kind 'fuzzy'"):
        registry.kind("fuzzy")
