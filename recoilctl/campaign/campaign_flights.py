"""A campaign's flights: one design over a batch of sample indices, one record per sample.

A task (:func:`run_task`) draws each sample's world (:mod:`recoilctl.campaign.campaign_worlds`),
trims the true plants together (:func:`recoilctl.ocp.plants.trim.trim_variants`), simulates
them with the batch simulator (:mod:`recoilctl.validate.batch`) and judges them with the
metrics of ``metrics.json``. A sample that cannot be flown (its drawn plant has no
equilibrium, its simulation fails) is recorded with its draw and the error; the campaign goes
on.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any, Sequence

import numpy as np

from recoilctl.campaign.campaign_plan import Plan, model_of
from recoilctl.campaign.campaign_worlds import start_state, world
from recoilctl.design.controller import Controller
from recoilctl.design.rebuild import rebuild
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.params import ParameterError, flatten
from recoilctl.ocp.plants.trim import TrimError, trim_variants
from recoilctl.ocp.recoil.pulse import RecoilError
from recoilctl.study.distributions import draw
from recoilctl.validate.batch import BatchError, World, simulate_batch
from recoilctl.validate.evaluate import Evaluation, Judging, judge
from recoilctl.validate.burst import shots_at_requirements
from recoilctl.validate.requirements import Requirements, flight_figures
from recoilctl.validate.scenario import Scenario

_REBUILT: dict[tuple[str, str], Controller] = {}
"""The design a worker process last rebuilt (its tasks of one design reuse it)."""


def _controller(plan: Plan, name: str) -> Controller:
    """The design rebuilt from its gain table, once per worker process and design."""
    key = (name, json.dumps(plan.designs[name].as_dict(), sort_keys=True, default=str))
    if key not in _REBUILT:
        _REBUILT.clear()
        _REBUILT[key] = rebuild(plan.designs[name], model_of(plan), plan.op,
                                study_params=plan.study_params)
    return _REBUILT[key]


def run_task(plan: Plan, design: str, samples: Sequence[int]) -> list[dict[str, Any]]:
    """One design over the samples ``samples``: a record per sample (module docstring)."""
    model = model_of(plan)
    controller = _controller(plan, design)
    records: dict[int, dict[str, Any]] = {}
    pending: list[tuple[int, dict[str, float], Any, Scenario]] = []
    for i in samples:
        drawn = draw(plan.distributions, plan.nominal, seed=plan.seed, sample=i)
        records[i] = {"design": design, "sample": i, "draw": drawn}
        try:
            params, scenario = world(plan, model, drawn, i)
            pending.append((i, drawn, params, scenario))
        except (ParameterError, RecoilError) as err:
            records[i]["error"] = f"{type(err).__name__}: {err}"
    if pending:
        try:
            xs, _ = trim_variants(model, plan.op, np.stack([flatten(w[2])[1] for w in pending]))
            ok = list(zip(pending, xs))
        except TrimError:  # one of them has no equilibrium: trim them one by one
            ok = []
            for w in pending:
                try:
                    ok.append((w, trim_variants(model, plan.op, flatten(w[2])[1][None])[0][0]))
                except TrimError as err:
                    records[w[0]]["error"] = f"TrimError: {err}"
        worlds = [World(p=flatten(w[2])[1], scenario=dataclasses.replace(
            w[3], x0=start_state(model, plan, x, w[1]))) for w, x in ok]
        try:
            trajectories = simulate_batch(model, controller, worlds) if worlds else []
        except (BatchError, RuntimeError, ValueError):
            trajectories = _one_by_one(model, controller, worlds, [w[0] for w, _ in ok],
                                       records)
        for (w, _), traj in zip(ok, trajectories):
            if traj is None:
                continue
            records[w[0]]["metrics"] = sample_metrics(judge(
                traj, trim_u=plan.op.u, judging=plan.judging, launcher_direction=plan.direction),
                requirements=plan.requirements, judging=plan.judging, trim_u=plan.op.u,
                launcher_direction=plan.direction)
    return [records[i] for i in samples]


def sample_metrics(ev: Evaluation, *, requirements: Requirements, judging: Judging,
                   trim_u: np.ndarray,
                   launcher_direction: tuple[float, float, float] | None = None
                   ) -> dict[str, Any]:
    """A flown sample's ``metrics``: the headline figures without the controller's counters,
    and what the requirements judge beside them over whatever the scenario flew (station
    excursion [m], tilt [deg] and the settling after the last shot at the requirements'
    tolerance, as the nominal verdict judges it:
    :func:`~recoilctl.validate.requirements.flight_figures`).

    Parameters
    ----------
    ev : Evaluation
        The flight, its shots judged with ``judging``.
    requirements : Requirements
        The bounds; the last shot's settling is judged at their ``recovery_tol_deg`` [deg].
    judging : Judging
        How ``ev``'s shots were judged.
    trim_u : numpy.ndarray
        The trim command [plant units].
    launcher_direction : tuple of float, optional
        Body direction of fire of a three-axis plant.
    """
    head = ev.metrics().headline()
    head.pop("controller")
    shots = shots_at_requirements(ev.trajectory, requirements, judging, trim_u=trim_u,
                                  launcher_direction=launcher_direction, shots=ev.shots)
    return {**head, **flight_figures(ev.trajectory, shots)}


def _one_by_one(model: PlantModel, controller: Controller, worlds: Sequence[World],
                samples: Sequence[int], records: dict[int, dict[str, Any]]) -> list[Any]:
    """The worlds of a batch that failed together, flown alone: one world's failure (a QP, a
    non-finite state) is its own record's error, not its batch's."""
    out: list[Any] = []
    for w, i in zip(worlds, samples):
        try:
            out.append(simulate_batch(model, controller, [w])[0])
        except (BatchError, RuntimeError, ValueError) as err:
            records[i]["error"] = f"{type(err).__name__}: {err}"
            out.append(None)
    return out
