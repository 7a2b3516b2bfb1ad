"""The main job's validation stage: every design through the same scenarios, one typed result.

Each design is built for each scenario's shot plan (:mod:`recoilctl.validate.shot_plan`; the
firing search's bursts too), checked for closed-loop stability (designs with a closed-form
law), and simulated on the nonlinear model through a single shot (at several trigger delays)
and a burst, which is held to the requirements (:mod:`recoilctl.validate.requirements`:
station, tilt, exit errors, settling) and gives the aim correction; then its firing interval
is searched (:mod:`recoilctl.validate.firing`). A design that fails to build, is unstable or
fails in simulation is recorded with its reason and does not stop the others; a design is
``ok`` only if every scenario it is judged on ran. An interrupt (Ctrl-C) is never recorded as
a design's failure: it stops the job.
"""

from __future__ import annotations

import dataclasses
import traceback
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable
from recoilctl.design.kind import DesignFactory
from recoilctl.design.stability import UnstableError, require_stable
from recoilctl.base.executors import fork_map, one_blas_thread
from recoilctl.base.interrupts import stop_if, watching
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint
from recoilctl.validate.aim_correction import AimCorrection, aim_correction
from recoilctl.validate.burst import BurstFlight, burst_check
from recoilctl.validate.evaluate import Evaluation, Judging, Metrics, evaluate
from recoilctl.validate.firing import FiringInterval, FiringSearch, firing_interval
from recoilctl.validate.metrics import Summary
from recoilctl.validate.pattern import BurstStatistics
from recoilctl.validate.requirements import BurstCheck, Requirements
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.shot_plan import shot_plan
from recoilctl.validate.trajectory import Trajectory

JITTERS_MS = (0.0, 1.0, 2.0, 5.0)
TRAJECTORY_POINTS = 600
"""Samples kept per trajectory in the results (the full trajectory goes to CSV)."""
PATTERN_POINTS = 2000
"""Predicted hits kept per burst pattern in the results (of the Monte-Carlo draw)."""
JITTER_KEYS = ("exit_error_deg", "peak_deviation_deg", "recovery_time_s", "status")
"""What the results keep of each trigger-delay run."""


@dataclass(frozen=True)
class RunScenarios:
    """The scenarios every design is judged on.

    Parameters
    ----------
    single : Scenario
        One shot (the first of the study's shots), no trigger delay.
    burst : Scenario
        The burst, with the study's trigger jitter.
    jitters_ms : tuple of float
        Trigger delays [ms] at which the single shot is repeated (uniform draws up to the
        value; 0 = on time).
    requirements : Requirements
        What the burst is held to.
    firing : FiringSearch or None
        The firing-rate search (None: not searched).
    """

    single: Scenario
    burst: Scenario
    jitters_ms: tuple[float, ...] = JITTERS_MS
    requirements: Requirements = Requirements()
    firing: FiringSearch | None = FiringSearch()

    @property
    def settle_s(self) -> float:
        """Time the single shot's run lasts after the shot [s]: how long a burst is given to
        settle after its last shot."""
        return self.single.t_end - self.single.shots[0]


def _decimate(traj: Trajectory, n: int) -> dict[str, Any]:
    data = traj.as_dict()
    keep = slice(None, None, max(1, len(data["t"]) // n))
    return {"t": data["t"][keep],
            "states": {k: v[keep] for k, v in data["states"].items()},
            "controls": {k: v[keep] for k, v in data["controls"].items()},
            "shots": data["shots"], "units": data["units"],
            "aim_states": list(traj.pointing_states)}


@dataclass(frozen=True)
class BurstResult:
    """A design's burst: the pattern statistics, the per-shot summary and the exits.

    Parameters
    ----------
    statistics : BurstStatistics or None
        Accuracy, precision and predicted pattern (None with fewer than two shots).
    summary : Summary
        Worst and mean of each per-shot number.
    exits : tuple of (float, float)
        Each shot's exit elevation and azimuth [deg].
    check : BurstCheck
        The burst against the requirements (station excursion, tilt, misses).
    aim_correction : AimCorrection or None
        What to add to the aim to centre the exits (None when no shot exited).
    """

    statistics: BurstStatistics | None
    summary: Summary
    exits: tuple[tuple[float | None, float | None], ...]
    check: BurstCheck
    aim_correction: AimCorrection | None

    def metrics_entry(self) -> dict[str, Any]:
        """The ``metrics.json`` ``burst`` entry: station excursion [m], tilt [deg]."""
        return {"peak_station_excursion_m": self.check.station_excursion_m,
                "max_tilt_deg": self.check.max_tilt_deg}

    def as_dict(self) -> dict[str, Any]:
        """``metrics`` (the statistics), ``summary``, ``points`` (at most
        :data:`PATTERN_POINTS` predicted hits [m]), ``exit`` ([elevation, azimuth] [deg]),
        :meth:`metrics_entry`'s figures, ``requirements`` (the check) and
        ``aim_correction`` (with its spread)."""
        stats = self.statistics
        points = stats.points[:PATTERN_POINTS].tolist() if stats is not None else []
        return {"metrics": stats.as_dict() if stats is not None else None,
                "summary": self.summary.as_dict(), "points": points,
                "exit": [list(e) for e in self.exits], **self.metrics_entry(),
                "requirements": self.check.as_dict(),
                "aim_correction": (self.aim_correction.details()
                                   if self.aim_correction is not None else None)}


@dataclass(frozen=True)
class DesignResult:
    """One design's results in the main job.

    Parameters
    ----------
    kind : str or None
        The design's kind (None if it failed before it was built).
    status : str
        ``"ok"``; ``"unstable"`` (the closed loop diverges: a result, not a failure);
        ``"failed"`` (it could not be built or its single shot did not run); or
        ``"failed: <parts>"`` naming the scenarios that did not run (``"jitter 5 ms"``,
        ``"burst"``) while the single shot did.
    error : str or None
        What went wrong, per failed part.
    rate_hz : float or None
        Sample rate [Hz].
    gain_table : GainTable or None
        The design's gains.
    single : Metrics or None
        The single shot without trigger delay.
    trajectory : Trajectory or None
        The single shot's response.
    controller_stats : Mapping
        Run statistics of the single shot (MPC solve times, fallbacks).
    jitter : Mapping[str, Mapping]
        Per trigger delay [ms, as text] the :data:`JITTER_KEYS` of its single shot.
    burst : BurstResult or None
        The burst.
    firing : FiringInterval or None
        The firing-rate search (None when it was not run, or failed).
    ocp_gap : float or None
        Peak deviation over the physical-limit OCP's (1 = as good as any controller can be).
    traceback : str or None
        Where a failure was raised (for the record, not the report).
    """

    kind: str | None
    status: str
    error: str | None = None
    rate_hz: float | None = None
    gain_table: GainTable | None = None
    single: Metrics | None = None
    trajectory: Trajectory | None = field(default=None, repr=False, compare=False)
    controller_stats: Mapping[str, Any] = field(default_factory=dict)
    jitter: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    burst: BurstResult | None = None
    firing: FiringInterval | None = None
    ocp_gap: float | None = None
    traceback: str | None = field(default=None, repr=False, compare=False)

    @property
    def failed(self) -> bool:
        """Whether any part of the design's judging did not run."""
        return self.status.startswith("failed")

    def as_dict(self) -> dict[str, Any]:
        """The ``results.json`` entry of the design."""
        out: dict[str, Any] = {"kind": self.kind, "status": self.status, "error": self.error}
        if self.gain_table is not None:
            out.update(rate_hz=self.rate_hz, gain_table=self.gain_table.as_dict())
        if self.single is not None:
            out["single"] = {"metrics": self.single.headline(),
                             "trajectory": _decimate(self.trajectory, TRAJECTORY_POINTS)}
            out["controller_stats"] = dict(self.controller_stats)
            out["jitter"] = {k: dict(v) for k, v in self.jitter.items()}
        if self.burst is not None:
            out["burst"] = self.burst.as_dict()
        if self.firing is not None:
            out["firing"] = self.firing.as_dict()
        if self.traceback is not None:
            out["traceback"] = self.traceback
        out["ocp_gap"] = self.ocp_gap
        return out

    @property
    def meets(self) -> bool:
        """Whether the design ran every part and its burst met every requirement."""
        return self.status == "ok" and self.burst is not None and self.burst.check.meets

    def metrics_entry(self) -> dict[str, Any]:
        """The ``metrics.json`` entry: status, error, the single shot's figures, the gap,
        the firing interval, the burst's station excursion and tilt, the aim correction and
        the requirements met."""
        head = self.single.headline() if self.single is not None else {}
        burst = self.burst
        # The design's status, not its single shot's (the single shot may be ok while a
        # later scenario failed).
        return {"status": self.status, "error": self.error,
                **{k: v for k, v in head.items() if k != "status"}, "ocp_gap": self.ocp_gap,
                "firing_interval_s": self.firing.interval_s if self.firing else None,
                "burst": burst.metrics_entry() if burst is not None else None,
                "aim_correction_deg": (burst.aim_correction.as_dict()
                                       if burst is not None and burst.aim_correction else None),
                "requirements": ({"meets": self.meets, "misses": list(burst.check.misses)}
                                 if burst is not None else None)}


def _failure(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}"


def evaluate_design(model: PlantModel, op: OperatingPoint, factory: DesignFactory,
                    scenarios: RunScenarios, judging: Judging, *,
                    launcher_direction: tuple[float, float, float] | None = None
                    ) -> DesignResult:
    """Build one design and judge it on every scenario (module docstring).

    Raises
    ------
    KeyboardInterrupt
        When the user interrupted, whatever a solver made of it.
    """
    kw = dict(trim_u=op.u, judging=judging, launcher_direction=launcher_direction)

    def build(scenario: Scenario) -> Controller:
        return shot_plan(scenario).build(factory)

    with watching() as interrupted:
        result = DesignResult(kind=None, status="failed")
        try:
            controller = build(scenarios.single)
            result = dataclasses.replace(result, kind=controller.kind, rate_hz=controller.rate_hz,
                                         gain_table=controller.gain_table())
            if controller.law is not None:
                require_stable(linearize(model, op, controller=controller))
            single = evaluate(model, controller, scenarios.single, **kw)
        except Exception as err:  # noqa: BLE001 -- one design's failure must not hide the others
            if interrupted():
                raise KeyboardInterrupt from None
            return dataclasses.replace(
                result, status="unstable" if isinstance(err, UnstableError) else "failed",
                error=_failure(err), traceback=traceback.format_exc(limit=3))
        stop_if(interrupted)
        metrics = single.metrics()
        result = dataclasses.replace(
            result, status="unstable" if metrics.status == "unstable" else "ok", single=metrics,
            trajectory=single.trajectory, controller_stats=single.controller_stats)
        failed: dict[str, str] = {}
        jitter: dict[str, dict[str, Any]] = {}
        for ms in scenarios.jitters_ms:
            jittered = dataclasses.replace(scenarios.single, trigger_jitter=ms * 1e-3)
            try:
                # The single shot's own delay is the single shot: not flown twice.
                head = (metrics if ms * 1e-3 == scenarios.single.trigger_jitter else evaluate(
                    model, build(jittered), jittered, **kw).metrics()).headline()
                jitter[f"{ms:g}"] = {k: head[k] for k in JITTER_KEYS}
            except Exception as err:  # noqa: BLE001 -- recorded as this part's failure
                if interrupted():
                    raise KeyboardInterrupt from None
                failed[f"jitter {ms:g} ms"] = _failure(err)
            stop_if(interrupted)
        burst = None
        try:
            ev = evaluate(model, build(scenarios.burst), scenarios.burst, **kw)
            burst = _burst_result(ev, scenarios.requirements, judging, launcher_direction,
                                  op.u)
        except Exception as err:  # noqa: BLE001 -- recorded as this part's failure
            if interrupted():
                raise KeyboardInterrupt from None
            failed["burst"] = _failure(err)
        stop_if(interrupted)
        firing = None
        if scenarios.firing is not None:
            flight = BurstFlight(model=model, build=build, base=scenarios.burst,
                                 requirements=scenarios.requirements, judging=judging,
                                 trim_u=op.u, rate_hz=controller.rate_hz,
                                 shots=scenarios.firing.shots, settle=scenarios.settle_s,
                                 launcher_direction=launcher_direction)
            try:
                firing = firing_interval(flight, rate_hz=controller.rate_hz,
                                         search=scenarios.firing)
            except Exception as err:  # noqa: BLE001 -- recorded as this part's failure
                if interrupted():
                    raise KeyboardInterrupt from None
                failed["firing rate"] = _failure(err)
            stop_if(interrupted)
    if failed:
        result = dataclasses.replace(
            result, status="failed: " + ", ".join(failed),
            error="; ".join(f"{part}: {why}" for part, why in failed.items()))
    return dataclasses.replace(result, jitter=jitter, burst=burst, firing=firing)


def _burst_result(ev: Evaluation, requirements: Requirements, judging: Judging,
                  launcher_direction: tuple[float, float, float] | None,
                  trim_u: np.ndarray) -> BurstResult:
    """The burst's statistics, exits, requirements check and aim correction."""
    exits = tuple((m.exit_elevation_deg, m.exit_azimuth_deg) for m in ev.shots)
    return BurstResult(statistics=ev.burst, summary=ev.summary, exits=exits,
                       check=burst_check(ev.trajectory, requirements, judging, trim_u=trim_u,
                                         launcher_direction=launcher_direction,
                                         shots=ev.shots),
                       aim_correction=aim_correction(exits))


def validate_designs(model: PlantModel, op: OperatingPoint,
                     designs: Mapping[str, DesignFactory], scenarios: RunScenarios,
                     judging: Judging, *,
                     launcher_direction: tuple[float, float, float] | None = None,
                     progress: Callable[[str], None] | None = None, workers: int = 1
                     ) -> dict[str, DesignResult]:
    """Judge every design; each result carries its single-shot trajectory.

    With ``workers > 1`` the designs are judged in that many forked local processes
    (:func:`recoilctl.base.executors.fork_map`; they are independent, so the results are the same
    as in one process); ``progress`` is then told of each design as it finishes. The results
    keep the order of ``designs``.
    """
    return validate_beside(model, op, designs, scenarios, judging,
                           launcher_direction=launcher_direction, progress=progress,
                           workers=workers)[0]


def validate_beside(model: PlantModel, op: OperatingPoint,
                    designs: Mapping[str, DesignFactory], scenarios: RunScenarios,
                    judging: Judging, *,
                    launcher_direction: tuple[float, float, float] | None = None,
                    progress: Callable[[str], None] | None = None, workers: int = 1,
                    beside: Callable[[], Any] | None = None
                    ) -> tuple[dict[str, DesignResult], Any]:
    """:func:`validate_designs`, with one more job ``beside`` (the physical-limit OCP) run in
    the same workers, first, as the longest job: ``(designs' results, beside's result)``
    (None without ``beside``). Its result must be picklable.

    In workers the designs go out in reverse order: the main job lists the classical designs
    first and the state-space ones and MPCs (a QP every sample) last, which take longest, so
    the long jobs start first and the short ones fill in at the end.
    """
    job = _Job(model, op, designs, scenarios, judging, launcher_direction, beside)
    items: list[str | None] = ([None] if beside is not None else []) + list(designs)
    done: dict[str | None, Any] = {}
    if workers <= 1:
        with watching() as interrupted:
            for name in items:
                if progress:
                    progress(name if name is not None else "physical limit")
                with one_blas_thread():  # as in a worker
                    done[name] = _task(job, name)
                stop_if(interrupted)  # a solver of the last job may have swallowed one
    else:
        longest_first = ([None] if beside is not None else []) + list(designs)[::-1]
        for name, result in fork_map(_task, job, longest_first, workers=workers):
            if progress:
                label = name if name is not None else "physical limit"
                progress(f"{label} done ({len(done) + 1} of {len(items)})")
            done[name] = result
    return {name: done[name] for name in designs}, done.get(None)


@dataclass(frozen=True)
class _Job:
    model: PlantModel
    op: OperatingPoint
    designs: Mapping[str, DesignFactory]
    scenarios: RunScenarios
    judging: Judging
    launcher_direction: tuple[float, float, float] | None
    beside: Callable[[], Any] | None = None


def _task(job: _Job, name: str | None) -> Any:
    """The design ``name`` judged, or (``None``) the job beside."""
    if name is None:
        return job.beside()
    return evaluate_design(job.model, job.op, job.designs[name], job.scenarios, job.judging,
                           launcher_direction=job.launcher_direction)
