"""``recoilctl campaign``: a campaign of a study in a folder, on the executor asked for.

The folder holds ``campaign.jsonl`` (every sample's record, appended as tasks finish),
``summary.json`` (the object ``--json`` prints) and ``study.json`` (the study as resolved).
With ``resume`` an interrupted campaign in the folder is completed: only the missing samples
run, and the summary equals an uninterrupted campaign's.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from recoilctl.campaign.campaign_batches import run
from recoilctl.campaign.campaign_plan import plan
from recoilctl.campaign.campaign_summary import failures, summary
from recoilctl.base.executors import executor
from recoilctl.base.io import write_atomic
from recoilctl.study import Study, StudyError, study_as_dict

RECORDS = "campaign.jsonl"
SUMMARY = "summary.json"


@dataclass(frozen=True)
class CampaignResult:
    """A finished campaign.

    Parameters
    ----------
    records : list of dict
        Every sample's record, by design then sample.
    report : dict
        The summary object (``summary.json``, module docstring).
    """

    records: list[dict[str, Any]]
    report: dict[str, Any]


def fly(study: Study, out: Path, *, samples: int | None = None,
        designs: Sequence[str] | None = None, kind: str = "processes",
        workers: int | None = None, scheduler: str | None = None, resume: bool = False,
        progress: Callable[[int], None] | None = None,
        started: Callable[[int], None] | None = None) -> CampaignResult:
    """Run the study's campaign into ``out`` (module docstring).

    Parameters
    ----------
    study : Study
        The study; ``[campaign]`` gives the spreads, the sample count and the seed.
    out : pathlib.Path
        The campaign folder.
    samples : int, optional
        Overrides ``campaign.samples``.
    designs : sequence of str, optional
        Only these candidate designs.
    kind, workers, scheduler
        The executor (:func:`recoilctl.base.executors.executor`).
    resume : bool
        Complete the campaign already in ``out``.
    progress : callable, optional
        Called with the number of samples each finished task flew.
    started : callable, optional
        Called with the number of samples to fly once the work is planned (on ``resume``,
        only the missing ones).

    Raises
    ------
    StudyError
        For ``resume`` without a campaign in ``out``, or one of another study.
    """
    count = study.campaign.samples if samples is None else samples
    if count < 1:
        raise StudyError(f"--samples: must be at least 1 (got {count})")
    planned = plan(study, designs=designs)
    resolved = study_as_dict(study)
    records_path = out / RECORDS
    if resume:
        stored = out / "study.json"
        if not records_path.is_file() or not stored.is_file():
            raise StudyError(f"--resume: {out} holds no campaign to complete")
        if json.loads(stored.read_text(encoding="utf-8")) != json.loads(json.dumps(resolved)):
            raise StudyError(f"--resume: the campaign in {out} is of another study")
    else:
        write_atomic(out / "study.json", json.dumps(resolved, indent=1))
    # Until this campaign completes, the folder holds no summary that could pass for its own.
    (out / SUMMARY).unlink(missing_ok=True)
    flown = 0

    def count_flown(samples: int) -> None:
        nonlocal flown
        flown += samples
        if progress:
            progress(samples)

    begin = time.perf_counter()
    with executor(kind, workers=workers, scheduler=scheduler) as (pool, used):
        records = run(planned, records_path, samples=count, pool=pool, resume=resume,
                      progress=count_flown, started=started)
    seconds = time.perf_counter() - begin
    report = {"samples": count, "seed": study.campaign.seed, "executor": kind,
              "workers": used,
              "distributions": {k: d.describe()
                                for k, d in sorted(planned.distributions.items())},
              "designs": summary(records, designs=list(planned.designs),
                                 requirements=study.requirements),
              "failures": failures(records), "seconds": seconds,
              "samples_per_s": flown / seconds if seconds and flown else None}
    write_atomic(out / SUMMARY, json.dumps(report, indent=1, allow_nan=False))
    return CampaignResult(records=records, report=report)
