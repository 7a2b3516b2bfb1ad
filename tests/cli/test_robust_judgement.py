"""One judgement: a campaign's worlds, the robust verdict and the nominal verdict hold a flight
to the study's ``[requirements]`` alike, station excursion and tilt included."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl import campaign
from recoilctl.campaign import robustness
from recoilctl.ocp.plants import planar3dof
from recoilctl.study import load_study
from recoilctl.validate.burst import burst_check
from recoilctl.validate.evaluate import Judging, judge
from recoilctl.validate.metrics import shot_metrics
from recoilctl.validate.requirements import Requirements, check, sample_check
from recoilctl.validate.scenario import ShotEvent
from recoilctl.validate.trajectory import Trajectory

T = np.arange(3001) * 1e-3


def _drifting() -> Trajectory:
    """One shot at 0.5 s with the barrel on the aim at its exit, a 4 deg tilt that settles by
    1.2 s, and a slide of 0.5 m away from the station over the second after the shot."""
    names = [s.name for s in planar3dof.STATES]
    x = np.zeros((len(T), len(names)))
    x[:, names.index("x")] = 0.5 * np.clip(T - 0.5, 0.0, 1.0)
    x[:, names.index("theta")] = np.radians(4.0) * np.exp(-((T - 0.8) / 0.1) ** 2)
    return Trajectory(t=T, x=x, u=np.zeros((len(T), 2)), d=np.zeros((len(T), 1)),
                      states=planar3dof.STATES, controls=planar3dof.CONTROLS,
                      disturbances=planar3dof.DISTURBANCES,
                      shots=(ShotEvent(0, 0.5, 0.5, 0.6e-3, 1.3),),
                      saturated=np.zeros(len(T), bool), attitude_states=("theta",),
                      attitude_command=np.zeros((len(T), 1)), info={"diverged": None})


def test_a_drifting_flight_misses_the_robust_judgement_as_it_misses_the_nominal_one():
    traj = _drifting()
    req = Requirements()
    nominal = check(req, traj, shot_metrics(traj, trim_u=np.zeros(2), tol_deg=0.5))
    assert nominal.misses == ("station excursion 0.5 m > 0.3 m",)
    metrics = campaign.sample_metrics(judge(traj, trim_u=np.zeros(2)), requirements=req,
                                      judging=Judging(), trim_u=np.zeros(2))
    # What the record keeps, against the closed forms: 0.5 m of slide, a 4 deg peak tilt.
    assert metrics["peak_station_excursion_m"] == pytest.approx(0.5, rel=1e-12)
    assert metrics["max_tilt_deg"] == pytest.approx(4.0, rel=1e-6)
    assert metrics["exit_error_deg"] <= req.exit_tol_deg and metrics["recovered"]
    records = [{"design": "drifts", "sample": 0, "draw": {}, "metrics": metrics},
               {"design": "drifts", "sample": 1, "draw": {}, "error": "TrimError: none"}]
    s = campaign.summary(records, designs=["drifts"], requirements=req)["drifts"]
    assert s["p_meets_tolerances"] == 0.0 and s["p_exit_within_tol"] == 0.5
    held = campaign.summary(records, designs=["drifts"],
                            requirements=Requirements(station_m=0.6))["drifts"]
    assert held["p_meets_tolerances"] == 0.5  # the unflown world is a miss


def test_mpc_aim_drifts_off_station_and_misses_the_robust_verdict():
    """The aim-holding MPC hits and recovers in a world of the default study but slides well
    over 0.3 m from its station: the robust judgement, like the nominal one, counts a miss."""
    study = load_study(None, ("scenario.t_end=1.5",))
    tables = dict(campaign.plan(study, designs=("mpc-aim",)).designs)
    robust = robustness.assess(study, tables, samples=2)
    records = campaign.run_task(campaign.plan_of(study, tables), "mpc-aim", [0, 1])
    hits = [r["metrics"] for r in records if r["metrics"]["status"] == "ok"
            and r["metrics"]["recovered"]
            and r["metrics"]["exit_error_deg"] <= study.requirements.exit_tol_deg]
    assert hits and all(m["peak_position_excursion_m"] > study.requirements.station_m
                        for m in hits)
    assert robust.designs["mpc-aim"]["p_meets_tolerances"] == 0.0


def _settling_off(offset_deg: float) -> Trajectory:
    """Two shots at 0.5 and 1.0 s, each exiting on the aim; after the second the attitude
    settles onto ``offset_deg`` off the aim and stays there, on the station, level."""
    names = [s.name for s in planar3dof.STATES]
    x = np.zeros((len(T), len(names)))
    kick = np.exp(-((T - 0.6) / 0.05) ** 2) + np.exp(-((T - 1.1) / 0.05) ** 2)
    x[:, names.index("theta")] = np.radians(2.0 * kick + offset_deg * (T > 1.3)
                                            * (1.0 - np.exp(-(T - 1.3).clip(0) / 0.05)))
    return Trajectory(t=T, x=x, u=np.zeros((len(T), 2)), d=np.zeros((len(T), 1)),
                      states=planar3dof.STATES, controls=planar3dof.CONTROLS,
                      disturbances=planar3dof.DISTURBANCES,
                      shots=(ShotEvent(0, 0.5, 0.5, 0.6e-3, 1.3),
                             ShotEvent(1, 1.0, 1.0, 0.6e-3, 1.3)),
                      saturated=np.zeros(len(T), bool), attitude_states=("theta",),
                      attitude_command=np.zeros((len(T), 1)), info={"diverged": None})


@pytest.mark.parametrize("offset_deg, settles", [(0.2, False), (0.02, True)])
def test_the_last_shot_settles_at_the_requirements_tolerance_in_both_judgements(offset_deg,
                                                                                 settles):
    """The scenario judges recovery at 0.5 deg, the requirements at 0.05 deg: a flight that
    settles 0.2 deg off recovers for the first and misses the second, in the nominal check
    and in a campaign's record alike."""
    traj, req, judging = _settling_off(offset_deg), Requirements(recovery_tol_deg=0.05), \
        Judging(tol_deg=0.5)
    ev = judge(traj, trim_u=np.zeros(2), judging=judging)
    assert ev.metrics().headline()["recovered"]
    nominal = burst_check(traj, req, judging, trim_u=np.zeros(2), shots=ev.shots)
    assert nominal == check(req, traj, shot_metrics(traj, trim_u=np.zeros(2), tol_deg=0.05))
    metrics = campaign.sample_metrics(ev, requirements=req, judging=judging,
                                      trim_u=np.zeros(2))
    assert metrics["settled"] is settles and nominal.recovered is settles
    assert sample_check(req, metrics).misses == nominal.misses
    assert nominal.meets is settles


def test_resume_flies_again_a_record_without_the_judged_figures():
    """A record written before the requirements' figures were kept would count as a miss:
    ``resume`` flies it again; a retry is flown again, a whole record and an error kept."""
    from recoilctl.campaign.campaign_batches import _kept
    whole = {"metrics": {"status": "ok", "peak_station_excursion_m": 0.1, "max_tilt_deg": 3.0,
                         "settled": True}}
    old = {"metrics": {"status": "ok", "recovered": True}}
    assert [_kept(r) for r in (whole, old, {"error": "TrimError: none"},
                               {"error": "BatchError", "retry": True})] \
        == [True, False, True, False]
