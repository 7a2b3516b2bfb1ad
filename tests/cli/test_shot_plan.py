"""One shot plan: a scenario's shot timing derived once (the due times, a campaign's spread,
against hand values), and the verbs that write a design's files (``export``, ``codegen``)
building it on the shots the main job validates and records, byte for byte, with a late and
jittery trigger."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from scipy.stats import norm

from recoilctl import campaign
from recoilctl.job.autopilot_verbs import study_design
from recoilctl.study.build import build_plant, build_scenario, design_spec, export_params
from recoilctl.cli.command_line import main
from recoilctl.design.export import c_identifier, export_all
from recoilctl.study.distributions import PLANNED_MASS
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.job.pipeline import recorded_plan
from recoilctl.study import load_study
from recoilctl.validate.shot_plan import ShotPlan, shot_plan

SETTINGS = ("controller.kind=lqr", "scenario.trigger_latency=0.003",
            "scenario.trigger_jitter=0.001")
"""A late, jittery trigger on a study without the analogy tuning (whose grid ``--quick``
coarsens, so that a quick run's tuned designs are not the export's)."""
DESIGNS = ("cascade-ff", "lqr", "mpc")
"""A design with a feed-forward profile, one mapped into the autopilots' cascade, one with C
code that plans the shots (an online optimisation: no autopilot files)."""
TWO_SHOTS = ("scenario.shots=[0.5, 0.9]", "scenario.trigger_latency=0.003",
             "scenario.trigger_jitter=0.001")
Z = float(norm.ppf((1 + PLANNED_MASS) / 2))
"""Half-width of a normal spread's planned span [sd]."""


def _sets(settings: tuple[str, ...] = SETTINGS) -> list[str]:
    return [arg for s in settings for arg in ("--set", s)]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "run"
    status = main(["run", "--quick", "--quiet", "--executor", "serial", "--designs",
                   ",".join(DESIGNS), "--out", str(out), *_sets()])
    assert status == 0
    return out


@pytest.mark.parametrize("autopilot, suffix", [("px4", "px4.params"),
                                               ("ardupilot", "ardupilot.param")])
@pytest.mark.parametrize("design", ("cascade-ff", "lqr"))
def test_export_writes_the_runs_autopilot_files(run_folder, tmp_path, capsys, design,
                                                autopilot, suffix):
    target = tmp_path / f"{design}.{suffix}"
    assert main(["export", autopilot, "--design", design, "--out", str(target),
                 *_sets()]) == 0
    capsys.readouterr()
    assert target.read_bytes() == (run_folder / "autopilot" / target.name).read_bytes()
    profiles = sorted(tmp_path.glob(f"{design}.ff.*"))
    ran = sorted((run_folder / "autopilot").glob(f"{design}.{autopilot}.ff.*"))
    assert [p.suffix for p in profiles] == [p.suffix for p in ran]
    assert (design == "cascade-ff") == bool(ran)
    for mine, theirs in zip(profiles, ran):
        assert mine.read_bytes() == theirs.read_bytes(), mine.name


@pytest.mark.parametrize("design", ("mpc", "lqr"))
def test_codegen_writes_the_runs_c_module(run_folder, tmp_path, capsys, design):
    # --method names the kind; the run's candidate of that kind has the kind's name.
    assert main(["codegen", "--method", design, "--out", str(tmp_path),
                 *_sets(SETTINGS[1:])]) == 0
    capsys.readouterr()
    for ext in (".h", ".c"):
        assert (tmp_path / f"{design}{ext}").read_bytes() == \
            (run_folder / "code" / f"{design}{ext}").read_bytes()


@pytest.mark.parametrize("design", DESIGNS)
def test_the_exported_design_is_the_runs_gain_table(run_folder, tmp_path, design):
    study = load_study(None, SETTINGS)
    _, _, table = study_design(study, design)
    written = export_all(table, tmp_path, name=design, study_params=export_params(study),
                         prefix=f"{c_identifier(design)}_")
    for fmt, path in written.items():
        assert path.read_bytes() == (run_folder / "gains" / path.name).read_bytes(), fmt


def _built(settings: tuple[str, ...]):
    study = load_study(None, settings)
    model = build_plant(study)
    op = operating_point(model)
    return study, model, op, build_scenario(study, model, op)


def test_a_scenarios_plan_is_due_at_the_commanded_times_plus_the_latency():
    study, model, op, scenario = _built(TWO_SHOTS)
    plan = shot_plan(scenario)
    assert plan.commanded == (0.5, 0.9)
    assert plan.latency == 0.003 and plan.jitter == 0.001
    assert plan.due == pytest.approx((0.503, 0.903), abs=1e-15)
    # The simulator's own delay of a shot without jitter: the same times.
    calm = dataclasses.replace(scenario, trigger_jitter=0.0)
    assert plan.due == tuple(e.fired for e in calm.shot_events())
    assert plan.build(lambda due, jitter: (due, jitter)) == (plan.due, 0.001)
    spec = design_spec(study, model, op)
    assert (spec.shots, spec.jitter) == (plan.due, 0.001)


def test_the_main_job_records_its_designs_for_the_single_shot():
    study, model, op, _ = _built(TWO_SHOTS)
    # run's single shot: the first commanded, the latency kept, no jitter.
    assert recorded_plan(study, model, op) == ShotPlan((0.5,), latency=0.003, jitter=0.0)
    # a study without shots (which run refuses) plans none
    study, model, op, _ = _built(("scenario.shots=[]", "scenario.trigger_latency=0.003"))
    assert recorded_plan(study, model, op) == ShotPlan((), latency=0.003, jitter=0.0)


def test_a_campaign_plans_the_least_latency_and_the_rest_as_jitter():
    plan = ShotPlan((0.5, 0.9), latency=0.003, jitter=0.001)
    # latency drawn on 0 .. 2 ms: shots as commanded, 2 ms of latency plus 1 ms of jitter
    spread = plan.spread(latency=(0.0, 0.002), jitter=0.001)
    assert spread.due == (0.5, 0.9) and spread.jitter == pytest.approx(0.003, abs=1e-15)
    later = plan.spread(latency=(0.001, 0.004), jitter=0.0015)
    assert later.due == pytest.approx((0.501, 0.901), abs=1e-15)
    assert later.jitter == pytest.approx(0.003 + 0.0015, abs=1e-15)
    # a span reaching below zero plans no negative latency
    clipped = plan.spread(latency=(-0.0005, 0.002), jitter=0.0)
    assert clipped.latency == 0.0 and clipped.jitter == pytest.approx(0.002, abs=1e-15)


@pytest.mark.parametrize("spreads, latency, jitter", [
    (('campaign."scenario.trigger_latency"={uniform=[0, 0.002]}',), 0.0, 0.002 + 0.001),
    (('campaign."scenario.trigger_latency"={uniform=[0.001, 0.004]}',
      'campaign."scenario.trigger_jitter"={uniform=[0, 0.0015]}'), 0.001, 0.003 + 0.0015),
    # mean 2 ms, sd 1 ms: the span's lower end is below zero and clipped
    (('campaign."scenario.trigger_latency"={normal=[0.002, 0.001]}',), 0.0,
     0.002 + Z * 0.001 + 0.001),
    ((), 0.003, 0.001)])
def test_planned_timing_is_the_campaigns_spread_of_the_scenarios_plan(spreads, latency,
                                                                        jitter):
    study, _, _, scenario = _built((*TWO_SHOTS, "campaign.defaults=false", *spreads))
    timing = campaign.planned_timing(scenario, campaign.distributions_of(study))
    assert timing.commanded == (0.5, 0.9)
    assert timing.latency == pytest.approx(latency, abs=1e-15)
    assert timing.jitter == pytest.approx(jitter, abs=1e-15)
    assert timing.due == pytest.approx((0.5 + latency, 0.9 + latency), abs=1e-15)


def test_build_controller_keeps_its_timing_keyword():
    """``rc.build_controller(..., timing=(due shots, jitter))``, the package root's keyword,
    builds the design its shot plan builds."""
    import recoilctl as rc
    from recoilctl.validate.shot_plan import ShotPlan
    study = rc.load_study(overrides=("controller.kind=mpc",))
    model = rc.build_plant(study)
    op = rc.operating_point(model)
    by_timing = rc.build_controller(study, model, op, timing=((0.503,), 0.001))
    by_plan = rc.build_controller(study, model, op, plan=ShotPlan((0.5,), 0.003, 0.001))
    assert by_timing.gain_table().as_dict() == by_plan.gain_table().as_dict()
    assert by_timing.gain_table().as_dict() != rc.build_controller(
        study, model, op, timing=((0.503,), 0.0)).gain_table().as_dict()
