"""The main job: a study in, every design compared on the nonlinear model, one typed result out.

trim -> linear analysis (transfer functions, second-order fits) -> the thesis's analogy tuning
-> every candidate design (:func:`recoilctl.study.build.design_candidates`) -> nonlinear validation
of each design (single shot, trigger delays, a burst, the firing interval) and, beside it in the
same workers, the physical-limit OCPs and the tuning's nonlinear check -> the verdict -> with
``campaign``, the robustness campaign (:mod:`recoilctl.campaign.robustness`). :func:`run` returns a
:class:`RunResult`, which serialises to the run folder's ``results.json`` and ``metrics.json``
(:mod:`recoilctl.job.run_folder` writes the folder). The study's plant, trim, scenario and
judging are built once and handed down: to the validation, to the campaign's plan
(:func:`recoilctl.campaign.campaign_plan.plan_of`) and, in the :class:`RunResult`, to the run
folder's writer. Nothing here reads or writes a file.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import sys
from concurrent.futures import Executor
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Any, Callable, ContextManager, Mapping

import numpy as np

from recoilctl.study.build import (analogy_tuning, build_controller, build_judging, build_plant,
                                   build_scenario, design_candidates, launcher_direction, rate_of,
                                   select, tuning_check)
from recoilctl.design.analogy.tuning import TuningResult
from recoilctl.base.executors import SerialExecutor
from recoilctl.base.interrupts import stop_if, watching
from recoilctl.linearize.analysis import LinearAnalysis, analyse
from recoilctl.ocp.limit.single_shot import physical_limit
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint, operating_point
from recoilctl.campaign.campaign_plan import plan_of, planned_timing
from recoilctl.campaign.robustness import Robustness, assess
from recoilctl.study import Study, StudyError, study_as_dict
from recoilctl.validate.confirm import NonlinearCheck, tuning_with_check
from recoilctl.validate.firing import FiringInterval, FiringSearch
from recoilctl.validate.limit_firing import limit_firing_interval
from recoilctl.validate.run import JITTERS_MS, DesignResult, RunScenarios, validate_beside
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.shot_plan import ShotPlan, shot_plan
from recoilctl.validate.verdict import Verdict, verdict
from recoilctl.base.version import __version__

QUICK = {"after_shot_s": 1.0, "burst_count": 3, "jitters_ms": (0.0, 5.0), "tuning_grid": 12,
         "firing": FiringSearch(shots=2, shortest_s=0.5, longest_s=1.0, resolution_s=0.5)}
"""The reduced scenario of ``run --quick`` (used by the tests to stay within CI time): the
OCP is judged at the controller samples only (its nodes every sample, not every output
sample; a quarter of the nodes at 250 Hz) and its firing rate is not searched."""
FIRING = FiringSearch(shots=10, shortest_s=0.05, longest_s=8.0, resolution_s=0.01)
"""The firing-rate search: a 10-shot burst, intervals from 50 ms to 8 s, to 3 samples."""
RUN_BURST = {"count": 10, "interval": 1.0}
"""Burst of a study that gives none: ten shots a second apart from its first shot."""
OCP_AFTER_SHOT_S = 0.35
"""How long after the shot the physical-limit OCP's horizon ends [s]."""
OCP_FIRING = FiringSearch(shots=3, shortest_s=0.1, longest_s=1.0, resolution_s=0.02,
                          longest_first=False)
"""The OCP's firing-rate search: a 3-shot burst (a 10-shot OCP costs about three times as
much per solve), intervals from 0.1 s to 1 s, to 5 samples; the 1 s burst, the longest
horizon and the dearest solve (a third of the search), is flown only if no shorter one
meets."""
VERSIONED = ("casadi", "control", "osqp", "cvxpy", "numpy", "scipy")
"""Libraries whose versions a run records."""

Progress = Callable[[str], None]


@dataclass(frozen=True)
class LimitResult:
    """The physical-limit OCP on the single shot: the yardstick of every design.

    Parameters
    ----------
    status : str
        The solver's status, or ``"failed"``.
    success : bool or None
        Whether the solver reported success (None when it failed to run).
    error : str or None
        Why it failed to run.
    peak_deviation_deg, exit_error_deg : float or None
        Smallest achievable peak deviation around the shot and its exit error [deg].
    peak_position_excursion_m : float or None
        The optimum's position excursion [m].
    lead_time_s : float or None
        How long before the shot the optimum starts to act [s].
    solve_time_s : float or None
        Solver wall time [s].
    t, theta_deg : tuple of float
        The optimal pitch trajectory [s], [deg].
    firing : FiringInterval or None
        The station-keeping burst OCP's firing interval under the study's requirements
        (:mod:`recoilctl.validate.limit_firing`); None when it was not searched or failed.
    firing_error : str or None
        Why it was not searched, or failed.
    """

    status: str
    success: bool | None = None
    error: str | None = None
    peak_deviation_deg: float | None = None
    exit_error_deg: float | None = None
    peak_position_excursion_m: float | None = None
    lead_time_s: float | None = None
    solve_time_s: float | None = None
    t: tuple[float, ...] = ()
    theta_deg: tuple[float, ...] = ()
    firing: FiringInterval | None = None
    firing_error: str | None = None

    def _firing(self) -> dict[str, Any]:
        return {"firing_interval_s": self.firing.interval_s if self.firing else None,
                "firing_error": self.firing_error}

    def metrics_entry(self) -> dict[str, Any]:
        """The ``metrics.json`` entry: every number, no trajectory."""
        if self.error is not None:
            return {"status": self.status, "error": self.error, **self._firing()}
        return {"status": self.status, "success": self.success,
                "peak_deviation_deg": self.peak_deviation_deg,
                "exit_error_deg": self.exit_error_deg,
                "peak_position_excursion_m": self.peak_position_excursion_m,
                "lead_time_s": self.lead_time_s, "solve_time_s": self.solve_time_s,
                **self._firing()}

    def as_dict(self) -> dict[str, Any]:
        """The ``results.json`` entry: :meth:`metrics_entry`, the trajectory and the firing
        search."""
        out = self.metrics_entry()
        if self.error is None:
            out.update(t=list(self.t), theta_deg=list(self.theta_deg))
        out["firing"] = self.firing.as_dict() if self.firing else None
        return out


@dataclass(frozen=True)
class RunResult:
    """Everything the main job found (module docstring).

    Parameters
    ----------
    study : Study
        The study as run.
    model : PlantModel
        Its plant model, as the job built it (the run folder's C code and autopilot files are
        made on it).
    op : OperatingPoint
        The plant's trim the designs were built around.
    quick : bool
        Whether the reduced scenarios (:data:`QUICK`) were used.
    versions : Mapping[str, str]
        recoilctl's, Python's and the libraries' versions.
    linear : LinearAnalysis
        The linear analysis (closed loop with the study's controller when it has a law).
    tuning : TuningResult or None
        The analogy tuning (a study with a planar PID).
    designs : Mapping[str, DesignResult]
        Every candidate's results, in comparison order.
    limit : LimitResult
        The physical-limit OCP.
    verdict : Verdict
        The best design among those that meet the study's requirements.
    robustness : Robustness or None
        The designs flown in a campaign (``run --campaign N``).
    """

    study: Study
    model: PlantModel = dataclasses.field(repr=False)
    op: OperatingPoint = dataclasses.field(repr=False)
    quick: bool
    versions: Mapping[str, str]
    linear: LinearAnalysis
    tuning: TuningResult | None
    designs: Mapping[str, DesignResult]
    limit: LimitResult
    verdict: Verdict
    robustness: Robustness | None = None

    @property
    def failed(self) -> tuple[str, ...]:
        """Designs some part of whose judging did not run."""
        return tuple(name for name, d in self.designs.items() if d.failed)

    def results(self) -> dict[str, Any]:
        """``results.json``: the study summary, versions, linear analysis, tuning, every
        design's entry, the OCP and the verdict."""
        resolved = study_as_dict(self.study)
        summary = {"source": resolved.pop("source"), "plant": self.study.plant.model,
                   "plant_params": resolved.pop("plant")["params"], **resolved}
        out: dict[str, Any] = {"study": summary, "versions": dict(self.versions),
                               "quick": self.quick, "linear": self.linear.as_dict()}
        if self.tuning is not None:
            out["tuning"] = self.tuning.as_dict()
        out["designs"] = {name: d.as_dict() for name, d in self.designs.items()}
        out["ocp"] = self.limit.as_dict()
        out["verdict"] = self.verdict.as_dict()
        if self.robustness is not None:
            out["robustness"] = self.robustness.as_dict()
        return out

    def metrics(self) -> dict[str, Any]:
        """``metrics.json``: each design's status and single-shot figures, and the OCP's."""
        return {"designs": {name: d.metrics_entry() for name, d in self.designs.items()},
                "ocp": self.limit.metrics_entry()}


def versions() -> dict[str, str]:
    """recoilctl's, Python's and :data:`VERSIONED` libraries' versions."""
    out = {"recoilctl": __version__, "python": sys.version.split()[0]}
    for name in VERSIONED:
        out[name] = importlib.metadata.version(name)
    return out


def run_scenarios(study: Study, model: PlantModel, op: OperatingPoint, *, quick: bool = False
                  ) -> RunScenarios:
    """The single shot, the burst, the trigger delays, the requirements and the firing-rate
    search every design is judged on.

    The single shot is the study's first; the burst is the study's own, else
    :data:`RUN_BURST` from the first shot, and runs on after its last shot as long as the
    single shot does after its own (at least one interval), so that its settling is judged;
    the search is :data:`FIRING` (with ``quick``, :data:`QUICK`'s shorter ones).

    Raises
    ------
    StudyError
        For a scenario without shots.
    """
    return _run_scenarios(study, build_scenario(study, model, op), quick=quick)


def _run_scenarios(study: Study, base: Scenario, *, quick: bool) -> RunScenarios:
    """:func:`run_scenarios` from the study's scenario ``base``, built already."""
    spec = study.scenario
    if not spec.shots:
        raise StudyError("scenario.shots: run compares designs through a shot; give at least "
                         "one (and a [launcher])")
    first = spec.shots[0]
    t_single = first + QUICK["after_shot_s"] if quick else spec.t_end
    single = dataclasses.replace(base, shots=(first,), trigger_jitter=0.0,
                                 t_end=max(t_single, first + 0.01))
    if spec.burst is not None and not quick:
        shots, interval = spec.shots, spec.burst["interval"]
    else:
        count = QUICK["burst_count"] if quick else RUN_BURST["count"]
        interval = spec.burst["interval"] if spec.burst else RUN_BURST["interval"]
        shots = tuple(first + k * interval for k in range(count))
    # Long enough after the last shot to settle, as the single shot is given.
    burst = dataclasses.replace(base, shots=shots,
                                t_end=shots[-1] + max(interval, single.t_end - first))
    return RunScenarios(single=single, burst=burst,
                        jitters_ms=QUICK["jitters_ms"] if quick else JITTERS_MS,
                        requirements=study.requirements,
                        firing=QUICK["firing"] if quick else FIRING)


def recorded_plan(study: Study, model: PlantModel, op: OperatingPoint) -> ShotPlan:
    """The shots the designs the main job records (their ``gains/``, ``code/`` and
    ``autopilot/`` files) are built for: its single shot's (:func:`run_scenarios`), so that
    ``export`` and ``codegen`` write what a run writes. A study without shots, which the main
    job refuses, plans none."""
    if not study.scenario.shots:
        return shot_plan(build_scenario(study, model, op))
    return shot_plan(run_scenarios(study, model, op).single)


def physical_limit_of(study: Study, model: PlantModel, op: OperatingPoint,
                      scenario: Scenario, *, quick: bool = False) -> LimitResult:
    """The OCP yardstick on ``scenario``'s shot and, unless ``quick`` (:data:`QUICK`), its
    firing interval under the study's requirements (:data:`OCP_FIRING`); a failure to solve
    is a result, not an error."""
    shot = scenario.shots[0]
    rate = rate_of(study)
    try:
        sol = physical_limit(model, op, pulse=scenario.pulse,
                             recoil_input=scenario.recoil_input, shots=(shot,),
                             t_end=shot + OCP_AFTER_SHOT_S, rate_hz=rate,
                             output_dt=1.0 / rate if quick else scenario.output_dt)
    except Exception as err:  # noqa: BLE001 -- the yardstick failing must not lose the run
        return LimitResult(status="failed", error=f"{type(err).__name__}: {err}",
                           firing_error="the single-shot OCP failed")
    # The pitch of a three-axis plant: the barrel's elevation with a forward launcher.
    theta = np.degrees(sol.x[:, model.state_index(model.aim[0] if len(model.aim) == 1
                                                  else "theta")])
    interval, why = None, "not searched (run --quick)"
    if not quick:
        try:
            interval, why = limit_firing_interval(
                model, op, pulse=scenario.pulse, recoil_input=scenario.recoil_input,
                first_shot=shot, rate_hz=rate_of(study), requirements=study.requirements,
                search=OCP_FIRING, tol_rate_deg_s=study.scenario.recovery_tol_rate_deg_s,
                output_dt=scenario.output_dt), None
        except Exception as err:  # noqa: BLE001 -- recorded beside the single-shot yardstick
            why = f"{type(err).__name__}: {err}"
    return LimitResult(status=sol.status, success=sol.success,
                       peak_deviation_deg=sol.peak_deviation_deg,
                       exit_error_deg=sol.exit_error_deg,
                       peak_position_excursion_m=sol.peak_position_excursion_m,
                       lead_time_s=sol.lead_time_s(), solve_time_s=sol.solve_time_s,
                       t=tuple(sol.t.tolist()), theta_deg=tuple(theta.tolist()),
                       firing=interval, firing_error=why)


def _with_gaps(designs: Mapping[str, DesignResult], limit: LimitResult
               ) -> dict[str, DesignResult]:
    """Each design's peak deviation over the OCP's (None where either is missing)."""
    best = limit.peak_deviation_deg
    out = {}
    for name, d in designs.items():
        peak = d.single.worst.peak_deviation_deg if d.single is not None else None
        out[name] = dataclasses.replace(d, ocp_gap=peak / best if peak is not None and best
                                        else None)
    return out


def run(study: Study, *, quick: bool = False, designs: tuple[str, ...] | None = None,
        progress: Progress | None = None, workers: int = 1, campaign: int = 0,
        pool: Callable[[], ContextManager[tuple[Executor, int]]] | None = None,
        flown: Callable[[int], None] | None = None) -> RunResult:
    """The main job on ``study`` (module docstring).

    Parameters
    ----------
    study : Study
        The study.
    quick : bool
        The reduced scenarios of :data:`QUICK`.
    designs : tuple of str, optional
        Only these candidates (default: every one, :func:`recoilctl.study.build.design_candidates`).
    progress : callable, optional
        Called with the name of each stage (and each design) as it starts.
    workers : int
        Local processes judging the designs in parallel (1: in this process); the results
        are the same.
    campaign : int
        Worlds per design of the robustness campaign (0: none).
    pool : callable, optional
        Opens where the campaign's batches run: a context manager of ``(executor, workers)``
        such as :func:`recoilctl.base.executors.executor`, entered only for the campaign, after
        the designs' validation has forked its own workers (default: this process).
    flown : callable, optional
        Called with the number of samples each finished campaign batch flew.

    Raises
    ------
    StudyError
        For a study the job cannot run (no shot), or an unknown name in ``designs``.
    KeyboardInterrupt
        When interrupted, whatever a solver made of it.
    """
    with watching() as interrupted:
        def stage(name: str) -> None:
            stop_if(interrupted)  # a solver of the last stage may have swallowed one
            if progress:
                progress(name)

        try:
            # The study's plant, trim, scenario and judging, built once and handed down.
            model = build_plant(study)
            op = operating_point(model)
            nominal = build_scenario(study, model, op)
            scenarios = _run_scenarios(study, nominal, quick=quick)
            judging = build_judging(study)
            stage("linearise")
            controller = build_controller(study, model, op, plan=shot_plan(nominal))
            linear = analyse(model, op, controller=controller if controller is not None
                             and controller.law is not None else None)
            stage("analogy tuning")
            tuning = None
            if study.controller is not None and study.controller.kind == "pid":
                tuned_study = study if not quick else dataclasses.replace(
                    study, tuning=dataclasses.replace(study.tuning, grid=QUICK["tuning_grid"]))
                tuning = analogy_tuning(tuned_study, model, op, confirm=False)
            candidates = select(design_candidates(
                study, model, op, tuned=dict(tuning.gains) if tuning else None), designs)

            def beside() -> tuple[LimitResult, NonlinearCheck | None]:
                return (physical_limit_of(study, model, op, scenarios.single, quick=quick),
                        None if tuning is None else tuning_check(study, model, op, tuning))

            # The physical-limit OCPs and the tuning's nonlinear check (which decides no
            # gain) run beside the designs, in the same workers.
            results, (limit, check) = validate_beside(
                model, op, candidates, scenarios, judging,
                launcher_direction=launcher_direction(study),
                progress=(lambda name: stage(name if name.startswith("physical limit")
                                             else f"design {name}")) if progress else None,
                workers=workers, beside=beside)
            if check is not None:
                tuning = tuning_with_check(tuning, check)
            robust = None
            if campaign:
                stage(f"campaign of {campaign} samples")
                worlds = plan_of(study, {}, model=model, op=op, scenario=nominal,
                                 judging=judging)
                timing = planned_timing(worlds.scenario, worlds.distributions)
                recorded = shot_plan(scenarios.single)
                # A design planned as it was validated is not built again.
                same = (timing.due, timing.jitter) == (recorded.due, recorded.jitter)
                planned = {n: None if d.gain_table is None else d.gain_table
                           if same else timing.build(candidates[n]).gain_table()
                           for n, d in results.items()}
                with (pool or (lambda: nullcontext((SerialExecutor(), 1))))() as (where, _):
                    robust = assess(study, planned, samples=campaign, plan=worlds, pool=where,
                                    progress=flown)
        except Exception:
            stop_if(interrupted)
            raise
        stop_if(interrupted)
    results = _with_gaps(results, limit)
    return RunResult(study=study, model=model, op=op, quick=quick, versions=versions(),
                     linear=linear, tuning=tuning, designs=results, limit=limit,
                     verdict=verdict(results, study.requirements), robustness=robust)
