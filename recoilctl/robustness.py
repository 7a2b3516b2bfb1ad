"""The main job's robustness check (``run --campaign N``): the designs it validated, flown in
``N`` true worlds drawn from the study's spreads, and a robust verdict beside the nominal one.

Every design is built on the nominal study as the main job validated it, its shots' timing
planned against the campaign's latency spread (:func:`recoilctl.campaign.planned_timing`);
what varies is the world (:mod:`recoilctl.campaign`). A sample *meets the tolerances* when
the design held (``status == "ok"``), the exit error is at most the study's
``requirements.exit_tol_deg`` and the attitude recovered within the study's ``[judging]``
tolerances by the end of the run. The robust verdict names the design with the highest
probability of meeting them (over every sample drawn: one that could not be flown is a miss),
ties going to the smaller 95th-percentile peak deviation.
"""

from __future__ import annotations

import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from recoilctl import campaign
from recoilctl.design.gains import ExportError, GainTable
from recoilctl.design.rebuild import rebuild
from recoilctl.executors import SerialExecutor
from recoilctl.study import Study

DISTRIBUTED = ("exit_error_deg", "peak_deviation_deg", "peak_position_excursion_m",
               "recovery_time_s")
"""The metrics whose distributions the report draws (``metrics.json`` names)."""
WORST = 10
"""Samples listed per design, the largest peak deviations first."""


def meets(metrics: Mapping[str, Any], exit_tol_deg: float = campaign.EXIT_TOL_DEG) -> bool:
    """Whether a flown sample meets the tolerances (module docstring)."""
    exit_error = metrics.get("exit_error_deg")
    return (metrics.get("status") == "ok" and bool(metrics.get("recovered"))
            and exit_error is not None and exit_error <= exit_tol_deg)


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
        Per design the campaign summary (:func:`recoilctl.campaign.summary`) and
        ``p_meets_tolerances``.
    values : Mapping[str, Mapping[str, list]]
        Per design each of :data:`DISTRIBUTED` over the flown samples (None where a sample has
        none, e.g. no recovery).
    worst : Mapping[str, list]
        Per design the :data:`WORST` samples with the largest peak deviation: index, draw and
        metrics.
    skipped : Mapping[str, str]
        Designs not flown and why (no gain table, or one that does not rebuild).
    failures : list of dict
        Samples that could not be flown, with their draw and the error.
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
    best: str | None
    text: str
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        """The ``results.json`` entry ``robustness``."""
        return {"samples": self.samples, "seed": self.seed,
                "distributions": dict(self.distributions), "designs": dict(self.designs),
                "values": {k: dict(v) for k, v in self.values.items()},
                "worst": dict(self.worst), "skipped": dict(self.skipped),
                "failures": self.failures,
                "verdict": {"best": self.best, "text": self.text}, "seconds": self.seconds}


def flyable(tables: Mapping[str, GainTable | None], plan: campaign.Plan
            ) -> tuple[dict[str, GainTable], dict[str, str]]:
    """The designs a campaign can rebuild in its workers, and why each other one is left out."""
    ok: dict[str, GainTable] = {}
    skipped: dict[str, str] = {}
    for name, table in tables.items():
        if table is None:
            skipped[name] = "no gain table (the design failed to build)"
            continue
        try:
            rebuild(table, campaign.model_of(plan), plan.op,
                    study_params=plan.study_params)
        except ExportError as err:
            skipped[name] = f"its gain table does not rebuild ({err})"
            continue
        ok[name] = table
    return ok, skipped


def assess(study: Study, tables: Mapping[str, GainTable | None], *, samples: int,
           pool: Executor | None = None, progress: Callable[[int], None] | None = None,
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
    pool : concurrent.futures.Executor, optional
        Where the batches run (default: this process).
    progress : callable, optional
        Called with the number of samples each finished batch flew.
    clock : callable, optional
        Wall clock [s] (default :func:`time.perf_counter`).
    """
    clock = clock or time.perf_counter
    begin = clock()
    plan = campaign.plan_of(study, {})
    ok, skipped = flyable(tables, plan)
    plan = campaign.plan_of(study, ok, op=plan.op, scenario=plan.scenario)
    records = campaign.fly(plan, samples=samples, pool=pool or SerialExecutor(),
                           progress=progress)
    tol = study.requirements.exit_tol_deg
    summary = campaign.summary(records, designs=list(ok), exit_tol_deg=tol)
    values: dict[str, dict[str, list[float | None]]] = {}
    for name in ok:
        flown = [r["metrics"] for r in records if r["design"] == name and "metrics" in r]
        # Over every sample drawn: a sample that could not be flown is a miss.
        summary[name]["p_meets_tolerances"] = sum(meets(f, tol) for f in flown) / samples
        values[name] = {m: [f.get(m) for f in flown] for m in DISTRIBUTED}
    best, text = _verdict(summary, samples)
    return Robustness(
        samples=samples, seed=study.campaign.seed,
        distributions={k: d.describe() for k, d in sorted(plan.distributions.items())},
        designs=summary, values=values,
        worst={name: [{"sample": r["sample"], "draw": r["draw"], "metrics": r["metrics"]}
                      for r in campaign.worst(records, name, count=WORST)] for name in ok},
        skipped=skipped, failures=campaign.failures(records), best=best, text=text,
        seconds=clock() - begin)


def _verdict(summary: Mapping[str, dict[str, Any]], samples: int) -> tuple[str | None, str]:
    rated = {n: s for n, s in summary.items() if s["failed"] < samples}
    if not rated:
        return None, "No design was flown in the campaign."

    def p95(name: str) -> float:
        peak = rated[name]["summary"].get("peak_deviation_deg")
        return peak["p95"] if peak else float("inf")

    # Counts of samples that met them, not their ratio, so that equal counts tie exactly.
    best = min(rated, key=lambda n: (-round(rated[n]["p_meets_tolerances"] * samples), p95(n)))
    s = rated[best]
    exit_stats = s["summary"].get("exit_error_deg") or {}
    text = (f"{best} meets the tolerances (exit error at most {s['exit_tol_deg']:g} deg, "
            f"attitude recovered) in {100 * s['p_meets_tolerances']:.1f} % of {samples} "
            f"sampled worlds; 95th percentiles: exit error "
            f"{exit_stats.get('p95', float('nan')):.3f} deg, peak deviation {p95(best):.2f} "
            "deg.")
    return best, text
