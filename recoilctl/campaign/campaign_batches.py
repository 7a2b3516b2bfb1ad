"""A campaign's batches and its records file: the tasks shared out on an executor, each
task's records appended to a JSON-lines file as it finishes.

An interrupted campaign keeps what finished, and ``resume`` runs only what is missing
(:func:`run`), so that its summary (:func:`recoilctl.campaign.campaign_summary.summary`)
equals an uninterrupted run's.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import Executor
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

from recoilctl.base.executors import WINDOW, finished_tasks
from recoilctl.campaign.campaign_flights import run_task
from recoilctl.campaign.campaign_plan import Plan
from recoilctl.study.distributions import draw
from recoilctl.validate.requirements import JUDGED

BATCH = 50
"""Samples per task: large enough to amortise a task's setup, small enough to share out."""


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


def fly_in_memory(plan: Plan, *, samples: int, pool: Executor,
                  progress: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """The whole campaign in memory: every record, sorted by design and sample."""
    return _ordered(plan, (r for records in fly_tasks(plan, batches(plan, samples), pool,
                                                      progress=progress) for r in records),
                    samples)


def _kept(record: dict[str, Any]) -> bool:
    """Whether ``resume`` keeps a record as flown: not a batch's failure to retry, and, if
    flown, with every figure the requirements judge (a record written before they were kept
    is flown again rather than counted a miss)."""
    return not record.get("retry") and ("metrics" not in record
                                        or all(k in record["metrics"] for k in JUDGED))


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
    done = [r for r in read_records(path) if _kept(r)] if resume else []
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

