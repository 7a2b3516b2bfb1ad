"""Monte Carlo campaigns: every design, built once on the nominal study, flown in many true
worlds drawn from the field's spreads.

A :class:`Plan` holds what a worker needs and nothing it cannot pickle: the plant's
parameters, each design as its gain table (rebuilt in the worker exactly as a flight
controller loads it, :func:`recoilctl.design.rebuild.rebuild`), the nominal scenario, the
distributions and the seed. A task runs one design over a batch of sample indices
(:func:`run_task`): it draws each sample's world (:mod:`recoilctl.study.distributions`), trims the
true plants together (:func:`recoilctl.ocp.plants.trim.trim_variants`), simulates them with the
batch simulator (:mod:`recoilctl.validate.batch`) and judges them with the metrics of
``metrics.json``. A sample that cannot be flown (its drawn plant has no equilibrium, its
simulation fails) is recorded with its draw and the error; the campaign goes on.

Records are appended to a JSON-lines file as tasks finish (:func:`run`): an interrupted
campaign keeps what finished, and ``resume`` runs only what is missing, so that the summary
(:func:`summary`) equals an uninterrupted run's.
"""

from __future__ import annotations

import dataclasses
import json
import os
from concurrent.futures import Executor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

from recoilctl.study.build import (build_judging, build_plant, build_scenario, design_candidates,
                                   export_params, launcher_direction, select)
from recoilctl.design.gains import GainTable
from recoilctl.design.rebuild import rebuild
from recoilctl.study.distributions import Distribution, draw, scenario_seed
from recoilctl.base.executors import WINDOW, finished_tasks
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.ocp.plants.params import ParameterError, flatten, validate
from recoilctl.ocp.plants.catalog import PLANTS
from recoilctl.ocp.recoil.pulse import RecoilError
from recoilctl.ocp.plants.trim import OperatingPoint, TrimError, operating_point, trim_variants
from recoilctl.study.spreads import default_spreads
from recoilctl.study.study_file import Study, StudyError
from recoilctl.validate.batch import BatchError, World, simulate_batch
from recoilctl.validate.evaluate import Evaluation, Judging, judge
from recoilctl.validate.requirements import Requirements, flight_figures, sample_check
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.shot_plan import ShotPlan, shot_plan
from recoilctl.validate.statistics import probability, statistics

BATCH = 50
"""Samples per task: large enough to amortise a task's setup, small enough to share out."""
EXIT_TOL_DEG = Requirements().exit_tol_deg
"""Exit error :func:`summary`'s ``p_exit_within_tol`` counts as a hit by default [deg]; the
verbs pass the study's ``[requirements]``."""
METRICS = ("exit_error_deg", "peak_deviation_deg", "recovery_time_s", "recovery_time_inner_s",
           "peak_position_excursion_m", "final_position_excursion_m", "saturation_time_s")
"""The metrics a campaign summarises (``metrics.json``'s names); control effort too."""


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
    direction: tuple[float, float, float] | None
    distributions: Mapping[str, Distribution]
    nominal: Mapping[str, float]
    seed: int


def distributions_of(study: Study) -> dict[str, Distribution]:
    """The study's spreads: the defaults (unless ``defaults = false``), then its own."""
    spec = study.campaign
    out: dict[str, Distribution] = {}
    if spec.defaults:
        model = build_plant(study)
        out = default_spreads(
            study.plant.model, tuple(f.name for f in dataclasses.fields(study.plant.params)),
            model.state_names(), armed=study.launcher is not None,
            launcher_offset="offset" in PLANTS[study.plant.model].launcher_keys)
    out.update(spec.draws)
    return out


def planned_timing(study: Study, scenario: Scenario) -> ShotPlan:
    """When a campaign's designs plan each pulse.

    The flight controller knows the trigger's spread, not the shot's delay: the designs plan
    ``scenario``'s shots against the spans (:meth:`Distribution.span
    <recoilctl.study.distributions.Distribution.span>`) of the latency and jitter the campaign
    draws (:meth:`~recoilctl.validate.shot_plan.ShotPlan.spread`). Without spreads of either,
    the study's own latency and jitter.
    """
    spreads = distributions_of(study)
    nominal = shot_plan(scenario)
    latency = (spreads["scenario.trigger_latency"].span(nominal.latency)
               if "scenario.trigger_latency" in spreads else (nominal.latency, nominal.latency))
    jitter = (spreads["scenario.trigger_jitter"].span(nominal.jitter)[1]
              if "scenario.trigger_jitter" in spreads else nominal.jitter)
    return nominal.spread(latency=latency, jitter=jitter)


def _nominal(study: Study, scenario: Scenario, key: str) -> float:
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
        return float(scenario.x0[build_plant(study).state_index(name)])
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
    scenario = _scenario(study, model, op)
    candidates = select(design_candidates(study, model, op, tuned=None), tuple(designs)
                        if designs else None)
    timing = planned_timing(study, scenario)
    return plan_of(study, {name: timing.build(factory).gain_table()
                           for name, factory in candidates.items()}, op=op, scenario=scenario)


def plan_of(study: Study, tables: Mapping[str, GainTable], *, op: OperatingPoint | None = None,
            scenario: Scenario | None = None) -> Plan:
    """The campaign of designs already built on the nominal study, as their gain tables
    (the main job's ``run --campaign`` flies the designs it validated)."""
    if op is None or scenario is None:
        model = build_plant(study)
        op = operating_point(model)
        scenario = _scenario(study, model, op)
    dists = distributions_of(study)
    return Plan(plant=study.plant.model, params=study.plant.params, op=op, designs=dict(tables),
                study_params=export_params(study),
                scenario=dataclasses.replace(scenario, sensor_noise=dict(scenario.sensor_noise)),
                judging=build_judging(study), direction=launcher_direction(study),
                distributions=dists,
                nominal={k: _nominal(study, scenario, k) for k in dists}, seed=study.campaign.seed)


def _scenario(study: Study, model: Any, op: OperatingPoint) -> Scenario:
    scenario = build_scenario(study, model, op)
    if not scenario.shots:
        raise StudyError("scenario.shots: a campaign flies through shots; give at least one "
                         "(and a [launcher])")
    return scenario


def model_of(plan: Plan) -> Any:
    """The nominal plant model of ``plan`` (built once per process)."""
    return _model(plan.plant, plan.params)


@lru_cache(maxsize=4)
def _model(plant: str, params: Any) -> Any:
    return PLANTS[plant].build(params)


_REBUILT: dict[tuple[str, str], Any] = {}
"""The design a worker process last rebuilt (its tasks of one design reuse it)."""


def _controller(plan: Plan, name: str) -> Any:
    """The design rebuilt from its gain table, once per worker process and design."""
    key = (name, json.dumps(plan.designs[name].as_dict(), sort_keys=True, default=str))
    if key not in _REBUILT:
        _REBUILT.clear()
        _REBUILT[key] = rebuild(plan.designs[name], _model(plan.plant, plan.params), plan.op,
                                study_params=plan.study_params)
    return _REBUILT[key]


def world(plan: Plan, model: Any, drawn: Mapping[str, float], sample: int
           ) -> tuple[Any, Scenario]:
    """A sample's true parameters and scenario (its start is set once it is trimmed).

    Parameters
    ----------
    plan : Plan
        The campaign.
    model : PlantModel
        The nominal plant model (:func:`model_of`).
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


def run_task(plan: Plan, design: str, samples: Sequence[int]) -> list[dict[str, Any]]:
    """One design over the samples ``samples``: a record per sample (module docstring)."""
    model = _model(plan.plant, plan.params)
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
                traj, trim_u=plan.op.u, judging=plan.judging, launcher_direction=plan.direction))
    return [records[i] for i in samples]


def sample_metrics(ev: Evaluation) -> dict[str, Any]:
    """A flown sample's ``metrics``: the headline figures without the controller's counters,
    and what the requirements judge beside them (station excursion [m], tilt [deg],
    :func:`~recoilctl.validate.requirements.flight_figures`) over whatever the scenario flew."""
    head = ev.metrics().headline()
    head.pop("controller")
    return {**head, **flight_figures(ev.trajectory)}


def _one_by_one(model: Any, controller: Any, worlds: Sequence[World], samples: Sequence[int],
                records: dict[int, dict[str, Any]]) -> list[Any]:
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


def start_state(model: Any, plan: Plan, trim_x: np.ndarray, drawn: Mapping[str, float]
           ) -> np.ndarray:
    """The true plant's trim, offset as the nominal scenario starts from its trim, with the
    drawn initial states."""
    x0 = trim_x + (np.asarray(plan.scenario.x0) - np.asarray(plan.op.x))
    for key, value in drawn.items():
        if key.startswith("scenario.initial."):
            x0[model.state_index(key.split(".")[2])] = value
    return x0


def read_records(path: Path) -> list[dict[str, Any]]:
    """The records a campaign file holds: the last of each design and sample (a batch flown
    again on resume supersedes its partial records); a line cut short is dropped."""
    if not path.exists():
        return []
    out: dict[tuple[str, int], dict[str, Any]] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        out[(record["design"], record["sample"])] = record
    return list(out.values())


def _last_byte(path: Path) -> bytes:
    with open(path, "rb") as handle:
        handle.seek(-1, os.SEEK_END)
        return handle.read(1)


def _append(handle: Any, records: Iterable[dict[str, Any]]) -> None:
    for rec in records:
        handle.write(json.dumps(rec, allow_nan=False) + "\n")
    handle.flush()
    os.fsync(handle.fileno())


def batches(plan: Plan, samples: int) -> list[tuple[str, list[int]]]:
    """The campaign's tasks: each design over fixed batches of :data:`BATCH` sample indices,
    the same on every executor (so a sample's result never depends on where it ran)."""
    return [(name, list(range(start, min(start + BATCH, samples))))
            for name in plan.designs for start in range(0, samples, BATCH)]


def fly_tasks(plan: Plan, tasks: Sequence[tuple[str, list[int]]], pool: Executor, *,
              window: int = WINDOW, progress: Callable[[int], None] | None = None
              ) -> Iterator[list[dict[str, Any]]]:
    """Each task's records, as tasks finish (:func:`recoilctl.base.executors.finished_tasks`).

    Parameters
    ----------
    plan : Plan
        The campaign.
    tasks : sequence of (str, list of int)
        Design and sample indices of each task (:func:`batches`).
    pool : concurrent.futures.Executor
        Where the tasks run.
    window : int
        Tasks in flight at once.
    progress : callable, optional
        Called with the number of samples of each finished task.

    Yields
    ------
    list of dict
        A finished task's records. A task that raised (a worker lost, say) gives each of its
        samples an error record marked ``"retry": True``, which ``resume`` flies again.

    Raises
    ------
    KeyboardInterrupt
        When interrupted; the tasks not started are cancelled.
    """
    jobs = [((name, tuple(idx)), (plan, name, idx)) for name, idx in tasks]
    for (name, idx), future in finished_tasks(pool, run_task, jobs, window=window):
        try:
            records = future.result()
        except Exception as err:  # noqa: BLE001 -- a failed task's samples
            records = [{"design": name, "sample": i, "draw": draw(
                plan.distributions, plan.nominal, seed=plan.seed, sample=i),
                "error": f"{type(err).__name__}: {err}", "retry": True} for i in idx]
        yield records
        if progress:
            progress(len(records))


def _ordered(plan: Plan, records: Iterable[dict[str, Any]], samples: int
             ) -> list[dict[str, Any]]:
    order = list(plan.designs)
    return sorted((r for r in records if r["design"] in plan.designs and r["sample"] < samples),
                  key=lambda r: (order.index(r["design"]), r["sample"]))


def fly(plan: Plan, *, samples: int, pool: Executor,
        progress: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """The whole campaign in memory: every record, sorted by design and sample."""
    return _ordered(plan, (r for records in fly_tasks(plan, batches(plan, samples), pool,
                                                      progress=progress) for r in records),
                    samples)


def run(plan: Plan, path: Path, *, samples: int, pool: Executor, resume: bool = False,
        progress: Callable[[int], None] | None = None,
        started: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """Run (or with ``resume`` complete) the campaign into the JSON-lines file ``path``.

    Returns every record, sorted by design and sample. ``progress`` is called with each
    finished task's sample count, ``started`` once with the number of samples to fly (on
    ``resume``, only the missing ones).

    Raises
    ------
    KeyboardInterrupt
        When interrupted; what finished is in the file.
    """
    done = [r for r in read_records(path) if not r.get("retry")] if resume else []
    have = {(r["design"], r["sample"]) for r in done}
    # A batch an interrupt left incomplete is flown again whole, so every sample keeps its batch.
    todo = [(name, idx) for name, idx in batches(plan, samples)
            if not all((name, i) in have for i in idx)]
    again = {(name, i) for name, idx in todo for i in idx}
    done = [r for r in done if (r["design"], r["sample"]) not in again]
    path.parent.mkdir(parents=True, exist_ok=True)
    if started:
        started(sum(len(idx) for _, idx in todo))
    cut = resume and path.exists() and path.stat().st_size > 0 and _last_byte(path) != b"\n"
    with open(path, "a" if resume else "w", encoding="utf-8") as handle:
        if cut:  # a record cut short by a hard kill: end its line, read_records drops it
            handle.write("\n")
        for records in fly_tasks(plan, todo, pool, progress=progress):
            _append(handle, records)
            done.extend(records)
    return _ordered(plan, done, samples)


def summary(records: Sequence[dict[str, Any]], *, designs: Sequence[str],
            requirements: Requirements = Requirements()) -> dict[str, Any]:
    """Per design each metric's ``mean, std, p05, p50, p95, max`` and ``n`` (the samples that
    have it: an unrecovered sample has no recovery time), ``p_exit_within_tol`` (exit error at
    most ``requirements.exit_tol_deg``), ``p_meets_tolerances`` (every one of
    ``requirements``, :func:`~recoilctl.validate.requirements.sample_check`), ``unstable``
    and ``failed`` (samples that could not be flown).

    Every statistic is over the samples drawn, a sample without a value counting as worse
    than any (:mod:`recoilctl.validate.statistics`): an unflown sample is a miss.
    """
    out: dict[str, Any] = {}
    for name in designs:
        mine = [r.get("metrics") for r in records if r["design"] == name]
        flown = [m for m in mine if m is not None]
        effort = [k for k in (flown[0] if flown else {}) if k.startswith("control_effort_")]
        stats = {m: statistics([None if f is None else f.get(m) for f in mine])
                 for m in METRICS + tuple(effort)}
        tol = requirements.exit_tol_deg
        hits = [f is not None and f["exit_error_deg"] is not None and f["exit_error_deg"] <= tol
                for f in mine]
        out[name] = {"summary": stats, "p_exit_within_tol": probability(hits),
                     "p_meets_tolerances": probability(
                         f is not None and sample_check(requirements, f).meets for f in mine),
                     "exit_tol_deg": tol,
                     "unstable": sum(f["status"] != "ok" for f in flown),
                     "failed": len(mine) - len(flown)}
    return out


def failures(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The samples that could not be flown, with their draw and the error."""
    return [{k: r[k] for k in ("design", "sample", "draw", "error")} for r in records
            if "error" in r]


def worst(records: Sequence[dict[str, Any]], design: str, *, count: int = 10,
          metric: str = "peak_deviation_deg") -> list[dict[str, Any]]:
    """The ``count`` flown samples of ``design`` with the largest ``metric``, with draws."""
    flown = [r for r in records if r["design"] == design and "metrics" in r
             and r["metrics"].get(metric) is not None]
    return sorted(flown, key=lambda r: -r["metrics"][metric])[:count]

