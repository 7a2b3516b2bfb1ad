"""A campaign's plan: every design, built once on the nominal study, and what its worlds are
drawn from.

A :class:`Plan` holds what a worker needs and nothing it cannot pickle: the plant's
parameters, each design as its gain table (rebuilt in the worker exactly as a flight
controller loads it, :func:`recoilctl.design.rebuild.rebuild`), the nominal scenario, the
distributions and the seed. The plant model, trim and scenario a plan is made from are built
once by its caller (the main job hands down its own) and the model is kept for this process's
flights (:func:`model_of`), so that nothing is derived from the study twice.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from recoilctl.design.gains import GainTable
from recoilctl.ocp.plants.catalog import PLANTS
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint, operating_point
from recoilctl.study import Study, StudyError
from recoilctl.study.build import (build_judging, build_plant, build_scenario, design_candidates,
                                   export_params, launcher_direction, select)
from recoilctl.study.distributions import Distribution
from recoilctl.study.spreads import default_spreads
from recoilctl.validate.evaluate import Judging
from recoilctl.validate.requirements import Requirements
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.shot_plan import ShotPlan, shot_plan

MODELS_KEPT = 4
"""Nominal plant models a process keeps for its flights (a sweep plans many studies)."""


@dataclass(frozen=True)
class Plan:
    """Everything a campaign's tasks need, picklable (module docstring).

    Parameters
    ----------
    plant : str
        Plant model name.
    params : object
        The nominal plant's parameter dataclass.
    op : OperatingPoint
        Its trim.
    designs : Mapping[str, GainTable]
        Every design to fly, by name, as built on the nominal study.
    study_params : dict
        What the gain tables record of their study (the launcher, for the MPC's rebuild).
    scenario : Scenario
        The nominal scenario (each world draws its own from it).
    judging : Judging
        How shots are judged.
    requirements : Requirements
        What a flight must do to count (the study's ``[requirements]``).
    direction : tuple of float or None
        Body direction of fire of a three-axis plant.
    distributions : Mapping[str, Distribution]
        What each sample draws, by study key.
    nominal : Mapping[str, float]
        The study's own value of every drawn key.
    seed : int
        The campaign's seed.
    """

    plant: str
    params: Any
    op: OperatingPoint
    designs: Mapping[str, GainTable]
    study_params: dict[str, Any]
    scenario: Scenario
    judging: Judging
    requirements: Requirements
    direction: tuple[float, float, float] | None
    distributions: Mapping[str, Distribution]
    nominal: Mapping[str, float]
    seed: int


def distributions_of(study: Study, *, model: PlantModel | None = None
                     ) -> dict[str, Distribution]:
    """The study's spreads: the defaults (unless ``defaults = false``), then its own.

    ``model`` is the study's plant model when it is built already (the defaults name its
    states' sensor noise)."""
    spec = study.campaign
    out: dict[str, Distribution] = {}
    if spec.defaults:
        if model is None:
            model = build_plant(study)
        out = default_spreads(
            study.plant.model, tuple(f.name for f in dataclasses.fields(study.plant.params)),
            model.state_names(), armed=study.launcher is not None,
            launcher_offset="offset" in PLANTS[study.plant.model].launcher_keys)
    out.update(spec.draws)
    return out


def planned_timing(scenario: Scenario, spreads: Mapping[str, Distribution]) -> ShotPlan:
    """When a campaign's designs plan each pulse of ``scenario``, its worlds drawn from
    ``spreads`` (:func:`distributions_of`).

    The flight controller knows the trigger's spread, not the shot's delay: the designs plan
    ``scenario``'s shots against the spans (:meth:`Distribution.span
    <recoilctl.study.distributions.Distribution.span>`) of the latency and jitter the campaign
    draws (:meth:`~recoilctl.validate.shot_plan.ShotPlan.spread`). Without spreads of either,
    the study's own latency and jitter.
    """
    nominal = shot_plan(scenario)
    latency = (spreads["scenario.trigger_latency"].span(nominal.latency)
               if "scenario.trigger_latency" in spreads else (nominal.latency, nominal.latency))
    jitter = (spreads["scenario.trigger_jitter"].span(nominal.jitter)[1]
              if "scenario.trigger_jitter" in spreads else nominal.jitter)
    return nominal.spread(latency=latency, jitter=jitter)


def _nominal(study: Study, model: PlantModel, scenario: Scenario, key: str) -> float:
    section, _, rest = key.partition(".")
    if section == "plant":
        return float(getattr(study.plant.params, rest.partition(".")[2]))
    if section == "launcher":
        mapped = PLANTS[study.plant.model].launcher_params.get(rest)
        if mapped is not None:  # the plant carries it as a parameter (rig2d's Q)
            return float(getattr(study.plant.params, mapped))
        return float(study.launcher.pulse.impulse if rest == "impulse" else
                     study.launcher.pulse.duration if rest == "duration" else
                     study.launcher.offset)
    table, _, name = rest.partition(".")
    if table == "sensor_noise":
        return float(scenario.sensor_noise.get(name, 0.0))
    if table == "initial":  # where the nominal scenario starts: trim unless the study says
        return float(scenario.x0[model.state_index(name)])
    return float(getattr(scenario, table))


def plan(study: Study, *, designs: Sequence[str] | None = None) -> Plan:
    """Build every design once on the nominal study, planning the shots' timing against the
    campaign's latency spread (:func:`planned_timing`), and gather what the tasks need.

    The candidates are the main job's (:func:`recoilctl.study.build.design_candidates`), without the
    analogy-tuned PID and its thesis presets (they need the tuning; give the study's own PID
    those gains to fly them).

    Raises
    ------
    StudyError
        For an unknown design name, or a study without shots.
    """
    model = build_plant(study)
    op = operating_point(model)
    worlds = plan_of(study, {}, model=model, op=op, scenario=campaign_scenario(study, model, op))
    candidates = select(design_candidates(study, model, op, tuned=None), tuple(designs)
                        if designs else None)
    timing = planned_timing(worlds.scenario, worlds.distributions)
    return dataclasses.replace(worlds, designs={name: timing.build(factory).gain_table()
                                                for name, factory in candidates.items()})


def plan_of(study: Study, tables: Mapping[str, GainTable], *, model: PlantModel | None = None,
            op: OperatingPoint | None = None, scenario: Scenario | None = None,
            judging: Judging | None = None) -> Plan:
    """The campaign of designs already built on the nominal study, as their gain tables
    (the main job's ``run --campaign`` flies the designs it validated).

    ``model``, ``op``, ``scenario`` and ``judging`` are the study's plant model, its trim, its
    scenario (:func:`campaign_scenario`) and judging as the caller built them (each built here
    when not given); ``model`` is this process's model of the plan (:func:`model_of`).
    """
    if model is None:
        model = build_plant(study)
    if op is None:
        op = operating_point(model)
    if scenario is None:
        scenario = campaign_scenario(study, model, op)
    dists = distributions_of(study, model=model)
    out = Plan(plant=study.plant.model, params=study.plant.params, op=op, designs=dict(tables),
               study_params=export_params(study),
               scenario=dataclasses.replace(scenario, sensor_noise=dict(scenario.sensor_noise)),
               judging=build_judging(study) if judging is None else judging,
               requirements=study.requirements,
               direction=launcher_direction(study), distributions=dists,
               nominal={k: _nominal(study, model, scenario, k) for k in dists},
               seed=study.campaign.seed)
    _keep(out, model)
    return out


def campaign_scenario(study: Study, model: PlantModel, op: OperatingPoint) -> Scenario:
    """The study's scenario, which every world of a campaign flies.

    Raises
    ------
    StudyError
        For a scenario without shots.
    """
    scenario = build_scenario(study, model, op)
    if not scenario.shots:
        raise StudyError("scenario.shots: a campaign flies through shots; give at least one "
                         "(and a [launcher])")
    return scenario


_MODELS: dict[tuple[str, Any], PlantModel] = {}
"""The nominal plant models of this process's plans, the latest last (forked workers inherit
the planning process's)."""


def _keep(plan: Plan, model: PlantModel) -> None:
    key = (plan.plant, plan.params)
    _MODELS.pop(key, None)
    _MODELS[key] = model
    while len(_MODELS) > MODELS_KEPT:
        _MODELS.pop(next(iter(_MODELS)))


def model_of(plan: Plan) -> PlantModel:
    """The nominal plant model of ``plan``: the one it was planned with in this process, else
    built once per process (a worker that did not fork from the planner)."""
    key = (plan.plant, plan.params)
    if key not in _MODELS:
        _keep(plan, PLANTS[plan.plant].build(plan.params))
    return _MODELS[key]
