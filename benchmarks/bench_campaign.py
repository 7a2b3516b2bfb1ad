"""Benchmark of Monte Carlo campaigns: the batch simulator against the CVODES reference, and
the executors that share the batches out (issue 9, items 1 and 7).

Two designs of the study are flown, single shot, in worlds drawn from the field's spreads
(:mod:`recoilctl.campaign`): the study's PID (``study-pid``, the compiled batch path)
and the preview MPC (``mpc``, a QP per world and sample). Measured:

* the **CVODES path**, one sample after the other in this process (:func:`reference`: the
  sample's world, its true plant built from the drawn parameters, trimmed on its own,
  simulated by :func:`recoilctl.validate.simulate.simulate` and judged);
* the **batch path** (:func:`recoilctl.campaign.campaign_batches.run`) over the same samples on
  every executor (:mod:`recoilctl.base.executors`): serial, local processes with one and with
  :data:`WORKERS` workers, and a loopback Dask ``LocalCluster`` of :data:`WORKERS` workers,
  whose start and stop are timed apart from the campaign; every executor's records are compared
  with the serial ones;
* the MPC campaign on the processes, and both designs serially for their per-sample ratio to
  the CVODES path (the MPC over as many samples as its CVODES row);
* the **agreement** of the two paths (:func:`agreement`): the same drawn samples through both,
  metric by metric within :data:`TOLERANCES`.

Before anything is timed one sample of each design is flown in a throwaway worker, so that the
compiled functions are in the disk cache (:mod:`recoilctl.validate.compiled_plant`) and no timing
holds a compilation. A pool's workers rebuild the plant and the design in their first task,
inside the campaign's wall; the serial and CVODES rows have the design rebuilt beforehand. A
wall time asked of a size that was not run is extrapolated linearly from the run and labelled
so (the workers' rebuild is paid once, so this errs on the slow side).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

from recoilctl import campaign
from recoilctl.campaign import Plan
from recoilctl.design.controller import Controller
from recoilctl.design.rebuild import rebuild
from recoilctl.study.distributions import draw
from recoilctl.base.executors import executor
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.params import ParameterError
from recoilctl.ocp.plants.catalog import PLANTS
from recoilctl.ocp.plants.trim import TrimError, operating_point
from recoilctl.study import Study
from recoilctl.validate.compiled_plant import compiler
from recoilctl.validate.evaluate import judge
from recoilctl.validate.simulate import simulate

PID, MPC = "study-pid", "mpc"
"""The designs flown: the study's PID and the preview MPC."""
SAMPLES, QUICK_SAMPLES = 1000, 100
"""Samples of every executor row of the PID (full and quick run)."""
MPC_SAMPLES, QUICK_MPC_SAMPLES = 1000, 100
"""Samples of the MPC campaign on the processes."""
CVODES_SAMPLES, QUICK_CVODES_SAMPLES = 5, 2
"""Samples of each design flown through the CVODES path for its throughput."""
AGREEMENT, QUICK_AGREEMENT = 50, 10
"""Samples of each design flown through both paths for the agreement check."""
WORKERS = 2
"""Workers of the parallel rows (the cores of the machine the targets were set on)."""
READY_S = 0.3
"""How long each worker's readiness task sleeps [s] (:func:`timed_campaign`)."""
TARGET_SAMPLES = 1000
"""Campaign size the wall-time targets speak of."""
TARGETS = (
    {"what": "pid_campaign_wall_s", "label": "PID campaign, 1000 samples, processes x2",
     "at_most": 15.0, "unit": "s"},
    {"what": "pid_batch_over_cvodes", "label": "PID batch serial vs CVODES per sample",
     "at_least": 40.0, "unit": "x"},
    {"what": "mpc_campaign_wall_s", "label": "MPC campaign, 1000 samples, processes x2",
     "at_most": 90.0, "unit": "s"},
    {"what": "scaling_2_over_1", "label": "PID processes, 2 workers vs 1",
     "at_least": 1.7, "unit": "x"},
    {"what": "dask_over_processes", "label": "PID Dask wall / processes wall (2 workers)",
     "at_most": 1.15, "unit": "x"})
"""Issue 9's targets, printed beside the measured values (never asserted)."""
TOLERANCES = {"exit_error_deg": (0.0, 1e-3), "peak_deviation_deg": (1e-2, 1e-3),
              "recovery_time_s": (1e-2, 1e-3), "peak_position_excursion_m": (1e-2, 1e-4)}
"""Agreement of the batch path with the CVODES path, per metric ``(rtol, atol)``: a sample
agrees when :math:`|b - r| \\le \\max(\\mathrm{rtol}\\,|r|, \\mathrm{atol})`. The exit error
within 1e-3 deg; the others within 1 %, with a floor where the reference is about zero: 1e-3
deg of peak deviation, one output step (1 ms) of recovery time, 0.1 mm of excursion."""

ROW_REPEATS = 2
"""Runs of each PID executor row; the fastest is kept (records are identical)."""

def _count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer (got {value!r})")
    return value


def reference(plan: Plan, design: str, sample: int, *, nominal: PlantModel,
              controller: Controller) -> dict[str, Any]:
    """Sample ``sample`` of ``design`` through the CVODES path, as a campaign record.

    The sample's world is the campaign's (the same draw, parameters and scenario); its true
    plant is built from the drawn parameters and trimmed by
    :func:`~recoilctl.ocp.plants.trim.operating_point`, independently of the batch's trim.

    Parameters
    ----------
    plan : Plan
        The campaign's plan.
    design : str
        The design's name in ``plan.designs``.
    sample : int
        The sample's index.
    nominal : PlantModel
        The nominal plant (``PLANTS[plan.plant].build(plan.params)``).
    controller : Controller
        The design rebuilt from its gain table (as the batch path's workers rebuild it).

    Returns
    -------
    dict
        ``design``, ``sample``, ``draw`` and ``metrics`` (the headline figures without the
        controller's statistics), or ``error`` when the world cannot be flown.
    """
    drawn = draw(plan.distributions, plan.nominal, seed=plan.seed, sample=sample)
    record: dict[str, Any] = {"design": design, "sample": sample, "draw": drawn}
    try:
        params, scenario = campaign.world(plan, nominal, drawn, sample)
        true = PLANTS[plan.plant].build(params)
        trim = operating_point(true)
    except (ParameterError, TrimError) as err:
        record["error"] = f"{type(err).__name__}: {err}"
        return record
    scenario = dataclasses.replace(scenario, x0=campaign.start_state(true, plan, trim.x, drawn))
    traj = simulate(true, controller, scenario)
    head = judge(traj, trim_u=plan.op.u, judging=plan.judging,
                 launcher_direction=plan.direction).metrics().headline()
    head.pop("controller")
    record["metrics"] = head
    return record


def _rebuilt(plan: Plan, design: str) -> tuple[PlantModel, Controller]:
    """The nominal plant and the design rebuilt on it from its gain table."""
    nominal = PLANTS[plan.plant].build(plan.params)
    return nominal, rebuild(plan.designs[design], nominal, plan.op,
                            study_params=plan.study_params)


def cvodes_throughput(plan: Plan, design: str, *, samples: int) -> dict[str, Any]:
    """Samples ``0 .. samples - 1`` of ``design`` through :func:`reference`, timed.

    Returns
    -------
    dict
        ``path``, ``design``, ``samples``, ``seconds`` (wall) and ``samples_per_s``.
    """
    nominal, controller = _rebuilt(plan, design)
    start = time.perf_counter()
    for i in range(samples):
        reference(plan, design, i, nominal=nominal, controller=controller)
    seconds = time.perf_counter() - start
    return {"path": "cvodes", "design": design, "samples": samples, "seconds": seconds,
            "samples_per_s": samples / seconds}


def _only(plan: Plan, design: str) -> Plan:
    return dataclasses.replace(plan, designs={design: plan.designs[design]})


def _ready(seconds: float, index: int) -> int:
    """A worker's process id once it can run the campaign's tasks (unpickling this function
    imported them), after ``seconds`` [s] asleep, which keeps it from taking a second one.
    Each call has its own ``index``: Dask names a task by its function and arguments and runs
    identical ones once."""
    time.sleep(seconds)
    return os.getpid()


def timed_campaign(plan: Plan, design: str, *, samples: int, kind: str, workers: int
                   ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The batch path's campaign of ``design`` over ``samples`` samples on one executor.

    A pool's start-up ends when each of its workers has answered a :func:`_ready` task: a
    forked process starts with this process's modules, a Dask worker imports them then, so
    that the campaign's wall holds the same work on every executor (each worker's rebuild of
    the plant and the design included).

    Parameters
    ----------
    plan : Plan
        The campaign's plan (only ``design`` is flown).
    design : str
        The design's name.
    samples : int
        Samples of the campaign.
    kind : str
        Executor kind (:data:`recoilctl.base.executors.EXECUTORS`).
    workers : int
        Its workers.

    Returns
    -------
    row : dict
        ``path`` (``batch``), ``design``, ``executor``, ``workers``, ``workers_ready``
        (distinct processes that answered), ``samples``, ``seconds`` (the campaign's wall,
        from the first task submitted to the last record written), ``samples_per_s``,
        ``startup_s`` and ``shutdown_s`` (the executor's, outside ``seconds``) and ``failed``
        (samples that could not be flown).
    records : list of dict
        The campaign's records.
    """
    mine = _only(plan, design)
    with tempfile.TemporaryDirectory(prefix="recoilctl-bench-campaign-") as tmp:
        opened = time.perf_counter()
        with executor(kind, workers=workers) as (pool, used):
            ready = 1 if kind == "serial" else len(
                {f.result() for f in [pool.submit(_ready, READY_S, i) for i in range(used)]})
            start = time.perf_counter()
            records = campaign.run(mine, Path(tmp) / "campaign.jsonl", samples=samples,
                                   pool=pool)
            end = time.perf_counter()
        closed = time.perf_counter()
    row = {"path": "batch", "design": design, "executor": kind, "workers": used,
           "workers_ready": ready, "samples": samples, "seconds": end - start,
           "samples_per_s": samples / (end - start), "startup_s": start - opened,
           "shutdown_s": closed - end, "failed": sum("metrics" not in r for r in records)}
    return row, records


def _agrees(metric: str, batch: float | None, ref: float | None) -> bool:
    if batch is None or ref is None:
        return batch is None and ref is None
    rtol, atol = TOLERANCES[metric]
    return abs(batch - ref) <= max(rtol * abs(ref), atol)


def agreement(plan: Plan, design: str, *, samples: int) -> dict[str, Any]:
    """Samples ``0 .. samples - 1`` of ``design`` through both paths, metric by metric.

    The batch side is :func:`recoilctl.campaign.campaign_flights.run_task` over the samples, in
    this process; the reference side is :func:`reference`.

    Returns
    -------
    dict
        ``design``, ``samples``, ``tolerances`` (:data:`TOLERANCES`); per metric ``metrics``:
        ``max_abs_diff``, ``max_rel_diff`` (over the samples where the reference is not 0),
        ``passed`` and ``failed``; ``status_mismatches``, ``all_passed`` (samples where every
        metric agrees and the status too), ``not_flown`` (samples neither path could fly),
        ``flown_by_one_path`` (a disagreement: one path flew the sample, the other could not)
        and ``rows``: per sample flown by both its index, ``batch`` and ``cvodes`` figures.
    """
    idx = list(range(samples))
    batch = campaign.run_task(plan, design, idx)
    nominal, controller = _rebuilt(plan, design)
    refs = [reference(plan, design, i, nominal=nominal, controller=controller) for i in idx]
    rows, unflown, one_path = [], 0, 0
    for fast, ref in zip(batch, refs):
        if "metrics" not in fast or "metrics" not in ref:
            unflown += ("metrics" not in fast) and ("metrics" not in ref)
            one_path += ("metrics" in fast) != ("metrics" in ref)
            continue
        rows.append({"sample": fast["sample"],
                     "batch": {k: fast["metrics"][k] for k in ("status", *TOLERANCES)},
                     "cvodes": {k: ref["metrics"][k] for k in ("status", *TOLERANCES)}})
    metrics = {}
    for name in TOLERANCES:
        pairs = [(r["batch"][name], r["cvodes"][name]) for r in rows]
        both = [(b, c) for b, c in pairs if b is not None and c is not None]
        ok = sum(_agrees(name, b, c) for b, c in pairs)
        metrics[name] = {
            "max_abs_diff": max((abs(b - c) for b, c in both), default=None),
            "max_rel_diff": max((abs(b - c) / abs(c) for b, c in both if c != 0),
                                default=None),
            "passed": ok, "failed": len(pairs) - ok}
    status = sum(r["batch"]["status"] != r["cvodes"]["status"] for r in rows)
    whole = sum(r["batch"]["status"] == r["cvodes"]["status"]
                and all(_agrees(n, r["batch"][n], r["cvodes"][n]) for n in TOLERANCES)
                for r in rows)
    return {"design": design, "samples": samples,
            "tolerances": {k: {"rtol": v[0], "atol": v[1]} for k, v in TOLERANCES.items()},
            "metrics": metrics, "status_mismatches": status, "all_passed": whole,
            "not_flown": unflown, "flown_by_one_path": one_path, "rows": rows}


def _warm(plan: Plan, designs: Sequence[str]) -> float:
    """Fly one sample of each design in a throwaway worker (fills the compiled-function disk
    cache, leaves this process cold); its wall time [s]."""
    start = time.perf_counter()
    with executor("processes", workers=1) as (pool, _):
        for design in designs:
            pool.submit(campaign.run_task, plan, design, [0]).result()
    return time.perf_counter() - start


def _at_target(row: dict[str, Any]) -> tuple[float, bool]:
    """The row's wall time scaled to :data:`TARGET_SAMPLES`, and whether that is an
    extrapolation."""
    return row["seconds"] * TARGET_SAMPLES / row["samples"], row["samples"] != TARGET_SAMPLES


def _targets(values: dict[str, tuple[float, bool, str]]) -> list[dict[str, Any]]:
    out = []
    for target in TARGETS:
        value, extrapolated, basis = values[target["what"]]
        bound = target.get("at_most", target.get("at_least"))
        met = value <= bound if "at_most" in target else value >= bound
        out.append({"what": target["what"], "label": target["label"],
                    "target": f"{'<=' if 'at_most' in target else '>='} {bound:g} "
                              f"{target['unit']}",
                    "value": value, "unit": target["unit"], "measured_over_target":
                    value / bound, "met": met, "extrapolated": extrapolated, "basis": basis})
    return out


def run(study: Study, *, quick: bool = False, samples: int | None = None,
        mpc_samples: int | None = None, cvodes: int | None = None,
        agreement_samples: int | None = None) -> dict[str, Any]:
    """Time the CVODES and batch paths, the executors, and check the paths' agreement
    (module docstring).

    Parameters
    ----------
    study : Study
        The study (its PID as ``study-pid``, its preview MPC, its spreads and seed).
    quick : bool
        Fewer samples everywhere (the wall-time targets are then extrapolated).
    samples : int, optional
        Samples of every PID executor row (default :data:`SAMPLES`, quick
        :data:`QUICK_SAMPLES`).
    mpc_samples : int, optional
        Samples of the MPC campaign (default :data:`MPC_SAMPLES`, quick
        :data:`QUICK_MPC_SAMPLES`).
    cvodes : int, optional
        Samples of each design through the CVODES path for its throughput (default
        :data:`CVODES_SAMPLES`, quick :data:`QUICK_CVODES_SAMPLES`).
    agreement_samples : int, optional
        Samples of each design in the agreement check (default :data:`AGREEMENT`, quick
        :data:`QUICK_AGREEMENT`).

    Returns
    -------
    dict
        ``study`` (plant, designs, shots, ``t_end_s``, drawn keys, seed), ``plan_s`` and
        ``warmup_s`` [s]; ``rows``: per design its CVODES row (:func:`cvodes_throughput`) and
        batch rows (:func:`timed_campaign`; the PID's pools with ``identical_to_serial``);
        ``ratios``: ``batch_over_cvodes`` per design (serial samples/s over CVODES samples/s,
        the MPC's serial row as long as its CVODES row), ``scaling_2_over_1`` (processes
        x1 wall over x2 wall), ``dask_over_processes`` (Dask wall over processes wall, 2
        workers), ``dask_overhead_ms_per_sample`` ((Dask wall - processes wall) / samples
        [ms]), ``dask_startup_s``; ``campaign_1000_s``: per design the processes x2 wall at
        1000 samples [s] and whether it is extrapolated; ``targets`` (:data:`TARGETS`, each
        ``value``, ``measured_over_target``, ``met``, ``extrapolated``, ``basis``);
        ``agreement`` per design (:func:`agreement`); ``quick``, ``timing``, ``environment``.
    """
    n = _count("samples", samples if samples is not None else
               (QUICK_SAMPLES if quick else SAMPLES))
    n_mpc = _count("mpc_samples", mpc_samples if mpc_samples is not None else
                   (QUICK_MPC_SAMPLES if quick else MPC_SAMPLES))
    n_ref = _count("cvodes", cvodes if cvodes is not None else
                   (QUICK_CVODES_SAMPLES if quick else CVODES_SAMPLES))
    n_agree = _count("agreement_samples", agreement_samples if agreement_samples is not None
                     else (QUICK_AGREEMENT if quick else AGREEMENT))
    load_before = os.getloadavg()
    start = time.perf_counter()
    plan = campaign.plan(study, designs=[PID, MPC])
    plan_s = time.perf_counter() - start
    warmup_s = _warm(plan, (PID, MPC))

    ref = {d: cvodes_throughput(plan, d, samples=n_ref) for d in (PID, MPC)}
    batch, records = {}, {}
    for kind, workers in (("processes", 1), ("processes", WORKERS), ("dask", WORKERS)):
        # Best of ROW_REPEATS: one run of a row was seen 2.5x slower than its repeat.
        batch[kind, workers], records[kind, workers] = min(
            (timed_campaign(plan, PID, samples=n, kind=kind, workers=workers)
             for _ in range(ROW_REPEATS)), key=lambda row: row[0]["seconds"])
    mpc_row, _ = timed_campaign(plan, MPC, samples=n_mpc, kind="processes", workers=WORKERS)
    # The serial rows come after every pool (they warm this process, which a pool forks
    # from), each design rebuilt first, as the CVODES rows have it.
    serial = {}
    for design, count in ((PID, n), (MPC, n_ref)):
        campaign.run_task(plan, design, [0])
        serial[design], records[design] = timed_campaign(plan, design, samples=count,
                                                         kind="serial", workers=1)
    for key, row in batch.items():
        row["identical_to_serial"] = records[key] == records[PID]
    checks = {d: agreement(plan, d, samples=n_agree) for d in (PID, MPC)}

    one, two, dask = batch["processes", 1], batch["processes", WORKERS], batch["dask", WORKERS]
    ratios = {
        "batch_over_cvodes": {d: serial[d]["samples_per_s"] / ref[d]["samples_per_s"]
                              for d in (PID, MPC)},
        "scaling_2_over_1": one["seconds"] / two["seconds"],
        "dask_over_processes": dask["seconds"] / two["seconds"],
        "dask_overhead_ms_per_sample": (dask["seconds"] - two["seconds"]) / n * 1e3,
        "dask_startup_s": dask["startup_s"]}
    walls = {PID: _at_target(two), MPC: _at_target(mpc_row)}
    at = f"at {n} samples" + ("" if n == TARGET_SAMPLES else f" (target: {TARGET_SAMPLES})")
    targets = _targets({
        "pid_campaign_wall_s": (*walls[PID], f"processes x{WORKERS}, {n} samples"
                                + (", extrapolated" if walls[PID][1] else "")),
        "pid_batch_over_cvodes": (ratios["batch_over_cvodes"][PID], False,
                                  f"batch serial {n} samples vs CVODES {n_ref} samples, "
                                  "one process each"),
        "mpc_campaign_wall_s": (*walls[MPC], f"processes x{WORKERS}, {n_mpc} samples"
                                + (", extrapolated" if walls[MPC][1] else "")),
        "scaling_2_over_1": (ratios["scaling_2_over_1"], False, at),
        "dask_over_processes": (ratios["dask_over_processes"], False, at)})
    return {
        "study": {"plant": plan.plant, "designs": [PID, MPC], "shots": len(plan.scenario.shots),
                  "t_end_s": plan.scenario.t_end,
                  "draws": sorted(plan.distributions), "seed": plan.seed},
        "plan_s": plan_s, "warmup_s": warmup_s,
        "rows": [ref[PID], *batch.values(), serial[PID], ref[MPC], mpc_row, serial[MPC]],
        "ratios": ratios,
        "campaign_1000_s": {d: {"seconds": s, "extrapolated": e} for d, (s, e) in walls.items()},
        "targets": targets, "agreement": checks, "quick": quick,
        "timing": ("wall clock (perf_counter); CVODES: one sample after the other in this "
                   "process (world, true plant, trim, simulation, judging); batch: "
                   "campaign.run from the first task submitted to the last record written; "
                   "pool workers rebuild plant and design in their first task, the serial "
                   "rows and the CVODES rows have the design rebuilt beforehand; a warm-up "
                   "filled the compiled-function cache first; executor start-up (until every "
                   "worker has the modules imported) and shut-down timed apart; each PID "
                   f"executor row is the fastest of {ROW_REPEATS} runs"),
        "environment": {"cpu_count": os.cpu_count(),
                        "usable_cpus": len(os.sched_getaffinity(0)),
                        "loadavg_before": list(load_before), "loadavg_after":
                        list(os.getloadavg()), "compiler": compiler(),
                        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")}}


def _num(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def format_table(result: dict[str, Any]) -> str:
    """:func:`run`'s result as plain text: the rows (wall [s], samples/s, executor start-up
    [s]), the ratios, the targets with measured/target, and the agreement check."""
    st, env = result["study"], result["environment"]
    shots = f"{st['shots']} shot" + ("s" if st["shots"] != 1 else "")
    lines = [f"campaign benchmark: {st['plant']}, {shots}, t_end {st['t_end_s']:g} s,"
             f" {len(st['draws'])} drawn keys; {env['usable_cpus']} cpus, load "
             f"{env['loadavg_before'][0]:.1f} -> {env['loadavg_after'][0]:.1f}; plan "
             f"{result['plan_s']:.1f} s, warm-up {result['warmup_s']:.1f} s"]
    head = (f"{'path':<26}{'design':<11}{'samples':>8}{'wall [s]':>10}{'samples/s':>11}"
            f"{'start [s]':>10}{'stop [s]':>9}  same as serial")
    lines += ["", head, "-" * len(head)]
    for row in result["rows"]:
        if row["path"] == "cvodes":
            label, start, stop = "CVODES reference", None, None
        else:
            label = f"batch, {row['executor']}" + (
                f" x{row['workers']}" if row["executor"] != "serial" else "")
            start, stop = row["startup_s"], row["shutdown_s"]
        same = row.get("identical_to_serial")
        lines.append(f"{label:<26}{row['design']:<11}{row['samples']:>8}{row['seconds']:>10.2f}"
                     f"{row['samples_per_s']:>11.2f}{_num(start, '.2f'):>10}"
                     f"{_num(stop, '.2f'):>9}  {'-' if same is None else same}")
    r = result["ratios"]
    lines += ["", "ratios:",
              "  batch vs CVODES per sample (one process each): " + ", ".join(
                  f"{d} {v:.1f}x" for d, v in r["batch_over_cvodes"].items()),
              f"  processes, {WORKERS} workers vs 1: {r['scaling_2_over_1']:.2f}x",
              f"  Dask vs processes ({WORKERS} workers): wall {r['dask_over_processes']:.2f}x, "
              f"overhead {r['dask_overhead_ms_per_sample']:+.2f} ms per sample, cluster "
              f"start-up {r['dask_startup_s']:.1f} s (not in the wall)",
              "  campaign of 1000 samples, processes x2: " + ", ".join(
                  f"{d} {v['seconds']:.1f} s" + (" (extrapolated)" if v["extrapolated"] else "")
                  for d, v in result["campaign_1000_s"].items()),
              "", "targets (issue 9; printed, not asserted):"]
    for t in result["targets"]:
        lines.append(f"  {t['label']:<44}{t['target']:>10}{t['value']:>9.2f} {t['unit']:<2}"
                     f"  measured/target {t['measured_over_target']:.2f}  "
                     f"{'met' if t['met'] else 'NOT met'}"
                     + (" (extrapolated)" if t["extrapolated"] else ""))
        lines.append(f"      basis: {t['basis']}")
    names = {"exit_error_deg": "exit [deg]", "peak_deviation_deg": "peak dev [deg]",
             "recovery_time_s": "recovery [s]", "peak_position_excursion_m": "excursion [m]"}
    lines += ["", "agreement, batch vs CVODES: |diff| <= max(rtol |CVODES|, atol), (rtol, atol) "
                  + ", ".join(f"{names[k]} ({rtol:g}, {atol:g})"
                              for k, (rtol, atol) in TOLERANCES.items())]
    head = f"  {'design':<11}{'metric':<16}{'max |diff|':>12}{'max rel':>10}{'pass':>6}{'fail':>6}"
    lines += [head]
    for d, a in result["agreement"].items():
        for name, m in a["metrics"].items():
            lines.append(f"  {d:<11}{names[name]:<16}{_num(m['max_abs_diff'], '.2e'):>12}"
                         f"{_num(m['max_rel_diff'], '.2e'):>10}{m['passed']:>6}{m['failed']:>6}")
        lines.append(f"  {d:<11}{a['all_passed']} of {a['samples']} samples agree in every "
                     f"metric; status mismatches {a['status_mismatches']}, flown by one path "
                     f"only {a['flown_by_one_path']}, by neither {a['not_flown']}")
    lines += ["", f"timing: {result['timing']}"]
    return "\n".join(lines)
