"""The main job's robustness check (``run --campaign N``): the designs it validated, flown in
``N`` true worlds drawn from the study's spreads, and a robust verdict beside the nominal one.

Every design is built on the nominal study as the main job validated it, its shots' timing
planned against the campaign's latency spread
(:func:`recoilctl.campaign.campaign_plan.planned_timing`); what varies is the world
(:mod:`recoilctl.campaign.campaign_worlds`), and each world flies the study's own scenario
(its shots, not the main job's burst). A sample *meets the tolerances* when it meets the study's
``[requirements]`` as the nominal verdict judges a burst
(:func:`recoilctl.validate.requirements.sample_check`): the design held, every exit error within
``exit_tol_deg``, within ``station_m`` of the station and ``max_tilt_deg`` of level over the run,
and the attitude settled within ``recovery_tol_deg`` after the last shot. The robust verdict
names the design with the highest probability of meeting them (over every sample drawn: one
that could not be flown is a miss, :mod:`recoilctl.validate.statistics`), ties going to the
smaller 95th-percentile peak deviation.
"""

from __future__ import annotations

import dataclasses
import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from recoilctl.campaign.campaign_batches import fly_in_memory
from recoilctl.campaign.campaign_plan import Plan, model_of, plan_of
from recoilctl.campaign.campaign_summary import failures, summary, worst
from recoilctl.design.gains import ExportError, GainTable
from recoilctl.design.rebuild import rebuild
from recoilctl.base.executors import SerialExecutor
from recoilctl.study import Study
from recoilctl.validate.requirements import Requirements
from recoilctl.validate.scenario import Scenario

DISTRIBUTED = ("exit_error_deg", "peak_deviation_deg", "peak_position_excursion_m",
               "recovery_time_s")
"""The metrics whose distributions the report draws (``metrics.json`` names)."""
WORST = 10
"""Samples listed per design, the largest peak deviations first."""


@dataclass(frozen=True)
class Robustness:
    """A run's campaign, summarised.

    Parameters
    ----------
    samples, seed : int
        Worlds per design and the campaign's seed.
    distributions : Mapping[str, str]
        What each sample draws, by study key, as the study writes it.
    designs : Mapping[str, dict]
        Per design the campaign summary
        (:func:`recoilctl.campaign.campaign_summary.summary`), its ``p_meets_tolerances``
        among it.
    values : Mapping[str, Mapping[str, list]]
        Per design each of :data:`DISTRIBUTED` over the samples drawn (None where a sample has
        none: not flown, or e.g. no recovery).
    worst : Mapping[str, list]
        Per design the :data:`WORST` samples with the largest peak deviation: index, draw and
        metrics.
    skipped : Mapping[str, str]
        Designs not flown and why (no gain table, or one that does not rebuild).
    failures : list of dict
        Samples that could not be flown, with their draw and the error.
    scenario : str
        What each world flies, in words (:func:`flown_scenario`).
    best : str or None
        The robust verdict's design.
    text : str
        The robust verdict.
    seconds : float
        Wall time of the campaign [s].
    """

    samples: int
    seed: int
    distributions: Mapping[str, str]
    designs: Mapping[str, dict[str, Any]]
    values: Mapping[str, Mapping[str, list[float | None]]] = field(repr=False)
    worst: Mapping[str, list[dict[str, Any]]] = field(repr=False)
    skipped: Mapping[str, str]
    failures: list[dict[str, Any]]
    scenario: str
    best: str | None
    text: str
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        """The ``results.json`` entry ``robustness``."""
        return {"samples": self.samples, "seed": self.seed,
                "distributions": dict(self.distributions), "designs": dict(self.designs),
                "values": {k: dict(v) for k, v in self.values.items()},
                "worst": dict(self.worst), "skipped": dict(self.skipped),
                "failures": self.failures, "scenario": self.scenario,
                "verdict": {"best": self.best, "text": self.text}, "seconds": self.seconds}


def flyable(tables: Mapping[str, GainTable | None], plan: Plan
            ) -> tuple[dict[str, GainTable], dict[str, str]]:
    """The designs a campaign can rebuild in its workers, and why each other one is left out."""
    ok: dict[str, GainTable] = {}
    skipped: dict[str, str] = {}
    for name, table in tables.items():
        if table is None:
            skipped[name] = "no gain table (the design failed to build)"
            continue
        try:
            rebuild(table, model_of(plan), plan.op, study_params=plan.study_params)
        except ExportError as err:
            skipped[name] = f"its gain table does not rebuild ({err})"
            continue
        ok[name] = table
    return ok, skipped


def assess(study: Study, tables: Mapping[str, GainTable | None], *, samples: int,
           plan: Plan | None = None, pool: Executor | None = None,
           progress: Callable[[int], None] | None = None,
           clock: Callable[[], float] | None = None) -> Robustness:
    """Fly ``tables`` (the run's designs) in ``samples`` worlds of the study's campaign.

    Parameters
    ----------
    study : Study
        The nominal study; ``[campaign]`` gives the spreads and the seed.
    tables : Mapping[str, GainTable or None]
        The designs as validated, in comparison order.
    samples : int
        Worlds per design.
    plan : Plan, optional
        The campaign's worlds as the caller planned them on the study's plant, trim and
        scenario (:func:`~recoilctl.campaign.campaign_plan.plan_of`; its designs are replaced
        by those of ``tables`` that rebuild); default: planned here.
    pool : concurrent.futures.Executor, optional
        Where the batches run (default: this process).
    progress : callable, optional
        Called with the number of samples each finished batch flew.
    clock : callable, optional
        Wall clock [s] (default :func:`time.perf_counter`).
    """
    clock = clock or time.perf_counter
    begin = clock()
    if plan is None:
        plan = plan_of(study, {})
    ok, skipped = flyable(tables, plan)
    plan = dataclasses.replace(plan, designs=ok)
    records = fly_in_memory(plan, samples=samples, pool=pool or SerialExecutor(),
                            progress=progress)
    summarised = summary(records, designs=list(ok), requirements=study.requirements)
    values: dict[str, dict[str, list[float | None]]] = {}
    for name in ok:
        drawn = [r.get("metrics") or {} for r in records if r["design"] == name]
        values[name] = {m: [f.get(m) for f in drawn] for m in DISTRIBUTED}
    best, text = _verdict(summarised, samples, study.requirements, plan.scenario)
    return Robustness(
        samples=samples, seed=study.campaign.seed,
        distributions={k: d.describe() for k, d in sorted(plan.distributions.items())},
        designs=summarised, values=values,
        worst={name: [{"sample": r["sample"], "draw": r["draw"], "metrics": r["metrics"]}
                      for r in worst(records, name, count=WORST)] for name in ok},
        skipped=skipped, failures=failures(records),
        scenario=flown_scenario(plan.scenario), best=best, text=text, seconds=clock() - begin)


def flown_scenario(scenario: Scenario) -> str:
    """What each world of the campaign flies, in words (the report names it beside each
    figure)."""
    shots = ", ".join(f"{t:g}" for t in scenario.shots)
    fired = (f"{len(scenario.shots)} shot{'s' if len(scenario.shots) != 1 else ''} at "
             f"{shots} s" if scenario.shots else "no shot")
    return f"the study's scenario: {fired}, {scenario.t_end:g} s of flight"


def _verdict(summary: Mapping[str, dict[str, Any]], samples: int, requirements: Requirements,
             scenario: Scenario) -> tuple[str | None, str]:
    rated = {n: s for n, s in summary.items() if s["failed"] < samples}
    if not rated:
        return None, "No design was flown in the campaign."

    def p95(name: str) -> float:
        peak = rated[name]["summary"].get("peak_deviation_deg") or {}
        return float("inf") if peak.get("p95") is None else peak["p95"]

    # Counts of samples that met them, not their ratio, so that equal counts tie exactly.
    best = min(rated, key=lambda n: (-round(rated[n]["p_meets_tolerances"] * samples), p95(n)))
    s = rated[best]
    exit_stats = s["summary"].get("exit_error_deg") or {}
    r = requirements
    text = (f"{best} meets the requirements (exit error at most {r.exit_tol_deg:g} deg, within "
            f"{r.station_m:g} m of the station, tilt at most {r.max_tilt_deg:g} deg, settled "
            f"within {r.recovery_tol_deg:g} deg after the last shot) in "
            f"{100 * s['p_meets_tolerances']:.1f} % of {samples} sampled worlds "
            f"of {flown_scenario(scenario)}; 95th percentiles: exit error "
            f"{_degrees(exit_stats.get('p95'), 3)}, peak deviation {_degrees(p95(best), 2)}.")
    return best, text


def _degrees(value: float | None, digits: int) -> str:
    # A quantile that reaches a world without a value is missing (recoilctl.validate.statistics).
    if value is None or value == float("inf"):
        return "missing (it reaches a world without one)"
    return f"{value:.{digits}f} deg"
