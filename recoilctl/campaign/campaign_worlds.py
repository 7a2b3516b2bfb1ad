"""A campaign's worlds: each sample's true plant, launcher, trigger and sensors, from its draw
(:mod:`recoilctl.study.distributions`) and the plan's nominal study."""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

from recoilctl.campaign.campaign_plan import Plan
from recoilctl.ocp.plants.catalog import PLANTS
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.params import validate
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.study.distributions import scenario_seed
from recoilctl.validate.scenario import Scenario


def world(plan: Plan, model: PlantModel, drawn: Mapping[str, float], sample: int
          ) -> tuple[Any, Scenario]:
    """A sample's true parameters and scenario (its start is set once it is trimmed,
    :func:`start_state`).

    Parameters
    ----------
    plan : Plan
        The campaign.
    model : PlantModel
        The nominal plant model (:func:`~recoilctl.campaign.campaign_plan.model_of`).
    drawn : Mapping[str, float]
        The sample's draw, by study key.
    sample : int
        The sample's index (its scenario's seed derives from it).

    Raises
    ------
    ParameterError, RecoilError
        For a drawn plant or pulse that is not physical (a negative mass, impulse, ...).
    """
    entry = PLANTS[plan.plant]
    changes = {k.split(".")[2]: v for k, v in drawn.items() if k.startswith("plant.params.")}
    sc, pulse = plan.scenario, plan.scenario.pulse
    offset = drawn.get("launcher.offset", plan.study_params["launcher"]["offset"]
                       if plan.study_params["launcher"] else 0.0)
    if "launcher.offset" in drawn and "offset" in entry.launcher_params:
        changes[entry.launcher_params["offset"]] = offset
    params = dataclasses.replace(plan.params, **changes)
    validate(params)
    if pulse is not None:
        pulse = pulse.scaled(impulse=drawn.get("launcher.impulse", pulse.impulse),
                             duration=drawn.get("launcher.duration", pulse.duration))
    noise = dict(sc.sensor_noise)
    noise.update({k.split(".")[2]: abs(v) for k, v in drawn.items()
                  if k.startswith("scenario.sensor_noise.")})
    scenario = dataclasses.replace(
        sc, pulse=pulse, sensor_noise=noise, seed=scenario_seed(plan.seed, sample),
        recoil_input=recoil_input(model, offset=offset) if pulse is not None
        else sc.recoil_input,
        trigger_jitter=max(drawn.get("scenario.trigger_jitter", sc.trigger_jitter), 0.0),
        trigger_latency=max(drawn.get("scenario.trigger_latency", sc.trigger_latency), 0.0))
    return params, scenario


def start_state(model: PlantModel, plan: Plan, trim_x: np.ndarray, drawn: Mapping[str, float]
                ) -> np.ndarray:
    """The true plant's trim, offset as the nominal scenario starts from its trim, with the
    drawn initial states."""
    x0 = trim_x + (np.asarray(plan.scenario.x0) - np.asarray(plan.op.x))
    for key, value in drawn.items():
        if key.startswith("scenario.initial."):
            x0[model.state_index(key.split(".")[2])] = value
    return x0
