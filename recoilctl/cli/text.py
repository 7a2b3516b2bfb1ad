"""The verbs' results as text for people: what each verb prints without ``--json``.

Every function takes the JSON-ready result the verb computed (:mod:`recoilctl.job.verbs`, the
run's results) and prints it; nothing here computes a number.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def _poly(coeffs: list[float]) -> str:
    return "[" + ", ".join(f"{c:.6g}" for c in coeffs) + "]"


def linearize(report: dict[str, Any], source: str) -> None:
    op = report["operating_point"]
    loop = "closed loop (" + report["controller"]["kind"] + ")" if report["closed_loop"] \
        else "open loop"
    unstable = report["closed_loop"] and any(re > 0 for re, _ in report["poles"])
    print(f"{report['plant']}: {loop}, study: {source}"
          + (" -- UNSTABLE closed loop" if unstable else ""))
    print("trim: " + ", ".join(f"{k} = {v:.6g}" for k, v in op["u"].items())
          + f" (residual {op['residual']:.2g})")
    print("states: " + ", ".join(report["states"]))
    if report.get("note"):
        print(f"note: {report['note']}")
    print("poles [1/s]: " + ", ".join(f"{re:.4g}{im:+.4g}j" if im else f"{re:.4g}"
                                      for re, im in report["poles"]))
    for tf in report["transfer_functions"]:
        if tf["full"]["num"] == [0.0]:
            continue
        print(f"\n{tf['input']} -> {tf['output']}")
        print(f"  full    num {_poly(tf['full']['num'])}")
        print(f"          den {_poly(tf['full']['den'])}")
        print(f"  minimal num {_poly(tf['minimal']['num'])}")
        print(f"          den {_poly(tf['minimal']['den'])}")
        fit = tf.get("second_order")
        if fit:
            print(f"  second order: gain {fit['gain']:.4g}, wn {fit['wn']:.4g} rad/s, "
                  f"zeta {fit['zeta']:.4g}, wd {fit['wd']:.4g} rad/s, "
                  f"fit error {fit['fit_error']:.2%}")
        elif tf.get("second_order_note"):
            print(f"  second order: {tf['second_order_note']}")


def _fmt(value: Any, spec: str) -> str:
    return format("n/a", ">" + spec.split(".")[0]) if value is None else format(value, spec)


def simulate(report: dict[str, Any], source: str) -> None:
    m = report["metrics"]
    print(f"{report['plant']} with {report['controller']['design']} at "
          f"{report['controller']['rate_hz']:g} Hz, study: {source}")
    print(f"status: {m['status']}" + (f" (diverged at {m['diverged_at_s']:.3f} s)"
                                      if m["diverged_at_s"] is not None else ""))
    if not m["per_shot"]:
        print(f"no shots: peak deviation {_fmt(m['peak_deviation_deg'], '.3f')} deg, settled "
              f"onto the aim after {_fmt(m['recovery_time_s'], '.3f')} s (inner loop "
              f"{_fmt(m['recovery_time_inner_s'], '.3f')} s), position excursion "
              f"{_fmt(m['peak_position_excursion_m'], '.4f')} m")
        return
    print(f"{'shot':>4} {'fired [s]':>9} {'exit err [deg]':>14} {'peak dev [deg]':>14} "
          f"{'recovery [s]':>12} {'inner [s]':>9} {'pos exc [m]':>11}")
    for row in m["per_shot"]:
        print(f"{row['shot']:>4} {row['fired_s']:>9.4f} {_fmt(row['exit_error_deg'], '14.4f')} "
              f"{_fmt(row['peak_deviation_deg'], '14.3f')} "
              f"{_fmt(row['recovery_time_s'], '12.3f')} "
              f"{_fmt(row['recovery_time_inner_s'], '9.3f')} "
              f"{_fmt(row['peak_position_excursion_m'], '11.4f')}")
    if m["burst"]:
        b = m["burst"]
        print(f"burst: accuracy offset {_fmt(b['accuracy_offset_deg'], '.3f')} deg, precision "
              f"{_fmt(b['precision_max_spread_deg'], '.3f')} deg (max spread), "
              f"{_fmt(b['precision_2sigma_deg'], '.3f')} deg (2 sigma); predicted CEP "
              f"{_fmt(b['cep_m'], '.4f')} m at {b['target_distance_m']:g} m")


def _table(table: list[list[Any]], stable: list[list[bool]], every: int) -> None:
    header, rows = table[0], table[1:]
    cols = list(range(1, len(header), every))
    print(f"  {header[0]}")
    print("  " + " " * 9 + "".join(f"{header[c]:>9.3g}" for c in cols))
    for i in range(0, len(rows), every):
        cells = [f"{rows[i][c]:>9.3g}" if rows[i][c] is not None
                 else f"{'-' if stable[i][c - 1] else 'unstable':>9}" for c in cols]
        print(f"  {rows[i][0]:>9.3g}" + "".join(cells))


def tune(report: dict[str, Any], source: str) -> None:
    grid = report["grid"]
    every = max(1, len(grid["kp_theta"]) // 8)
    print(f"{report['plant']}: analogy tuning on {' -> '.join(report['channel'])}, "
          f"open loops {report['open_loops'] or 'none'}, study: {source}")
    print("('-': no such fit at a stable point, e.g. no oscillation for the log decrement)")
    for name, caption in (("zeta", "Fig. 3.16"), ("wd", "Fig. 3.17")):
        for method in ("thesis", "exact"):
            print(f"\n{caption} equivalent ({method}):")
            _table(report["tables"][name][method], grid["stable"], every)
    rel = report["relationship"]
    print(f"\nrelationship ({rel['method']}, {rel['points']} points):")
    for q in ("k_eq", "c_eq", "i_eq"):
        fit = rel[q]
        print(f"  {q} = {fit['const']:.4g} {fit['per_kp_theta']:+.4g} kp_theta "
              f"{fit['per_kd_theta']:+.4g} kd_theta [{fit['units']['const']}]   "
              f"(relative residual {fit['residual']:.3g})")
    choice = report["choice"]
    print(f"\nchosen for zeta = {choice['zeta']:g}, wn = {choice['wn']:.4g} rad/s "
          f"({choice['rule']}): kp_theta = {report['gains']['kp_theta']:.4g}, "
          f"kd_theta = {report['gains']['kd_theta']:.4g}")
    conf = report["confirmation"]
    for key in ("linear_least_squares", "nonlinear_least_squares", "linear_dominant"):
        fit = conf.get(key)
        if fit:
            print(f"  confirmation, {key.replace('_', ' ')}: zeta {fit['zeta']:.3f}, "
                  f"wn {fit['wn']:.3f} rad/s")
    for note in conf["notes"]:
        print(f"  note: {note}")


def design(report: dict[str, Any]) -> None:
    print(f"{report['design']} for {report['plant']} at {report['rate_hz']:g} Hz "
          f"(study: {report['study']})")
    width = max(len(g["name"]) for g in report["gains"]) if report["gains"] else 4
    for g in report["gains"]:
        print(f"  {g['name']:<{width}} = {g['value']:>12.6g} {g['unit']:<14} "
              f"({g['multiplies']})")
    for note in report.get("extra", {}).get("notes", []):
        print(f"note: {note}")
    if "continuous_closed_loop_poles" in report:
        print("closed-loop poles of the continuous law [1/s]: " + ", ".join(
            f"{re:.4g}{im:+.4g}j" if im else f"{re:.4g}" for re, im in
            report["continuous_closed_loop_poles"]))


def run(results: dict[str, Any], out: Path) -> None:
    """The comparison table of a run (a design that failed to build has no single-shot
    figures), the OCP, the verdict as the report words it (at most three sentences; the table
    shows which designs meet the requirements), the robust one after a campaign, and where the
    report is."""
    print(f"{'design':<18} {'status':<9} {'exit [deg]':>10} {'peak [deg]':>10} "
          f"{'recovery [s]':>12} {'pos exc [m]':>11} {'gap to limit':>12} "
          f"{'station [m]':>11} {'firing [s]':>10} {'meets':>5}")
    for name, e in results["designs"].items():
        m = (e.get("single") or {}).get("metrics") or {}
        burst = e.get("burst") or {}
        firing = (e.get("firing") or {}).get("interval_s")
        meets = (burst.get("requirements") or {}).get("meets")
        print(f"{name:<18} {e['status']:<9} {_fmt(m.get('exit_error_deg'), '10.4f')} "
              f"{_fmt(m.get('peak_deviation_deg'), '10.3f')} "
              f"{_fmt(m.get('recovery_time_s'), '12.3f')} "
              f"{_fmt(m.get('peak_position_excursion_m'), '11.4f')} "
              f"{_fmt(e.get('ocp_gap'), '12.2f')} "
              f"{_fmt(burst.get('peak_station_excursion_m'), '11.3f')} "
              f"{_fmt(firing, '10.3f')} {'yes' if meets else 'no':>5}")
        if e["error"]:
            print(f"  {e['error']}")
        for note in ((e.get("gain_table") or {}).get("extra") or {}).get("notes", []):
            print(f"  note: {note}")
    ocp = results["ocp"]
    print(f"physical limit (OCP): {_fmt(ocp.get('peak_deviation_deg'), '.3f')} deg peak "
          f"deviation ({ocp['status']}); shortest firing interval "
          + (f"{ocp['firing_interval_s']:.3f} s" if ocp.get("firing_interval_s")
             else f"n/a ({ocp.get('firing_error') or 'no interval up to the range searched'})"))
    from recoilctl.report.verdict_section import verdict_sentences  # the report's own words

    print(" ".join(verdict_sentences(results, where="the table above says which meet them; "
                                                    "the report lists every miss")))
    robust = results.get("robustness")
    if robust:
        print(f"robust, {robust['samples']} sampled worlds per design: "
              f"{robust['verdict']['text']}")
        for name, why in robust["skipped"].items():
            print(f"  not in the campaign: {name} ({why})")
    print(f"report: {out / 'report.html'} (and report.md, metrics.json, gains/)")


def compare(diff: dict[str, Any]) -> None:
    """What changed between two runs (:func:`recoilctl.job.compare.compare_runs`)."""
    for key in ("added", "removed"):
        if diff[key]:
            print(f"{key}: {', '.join(diff[key])}")
    for name, diffs in diff["changed"].items():
        print(name)
        for key, d in diffs.items():
            change = f" ({d['change']:+.4g})" if "change" in d else ""
            print(f"  {key}: {d['a']} -> {d['b']}{change}")
    if not any(diff.values()):
        print("no differences")


def campaign(report: dict[str, Any], out: Path) -> None:
    """A campaign's summary per design: hit rate at exit and the main metrics' spread."""
    print(f"campaign: {report['samples']} samples (seed {report['seed']}) per design on "
          f"{report['executor']} ({report['workers']} workers), {report['seconds']:.1f} s, "
          f"{_fmt(report['samples_per_s'], '.1f')} samples/s")
    print(f"{'design':<18} {'P(exit ok)':>10} {'exit p50':>9} {'exit p95':>9} {'peak p50':>9} "
          f"{'peak p95':>9} {'exc p95 [m]':>11} {'failed':>6}")
    for name, d in report["designs"].items():
        s = d["summary"]

        def q(metric: str, key: str) -> Any:
            return (s.get(metric) or {}).get(key)

        print(f"{name:<18} {_fmt(d['p_exit_within_tol'], '10.3f')} "
              f"{_fmt(q('exit_error_deg', 'p50'), '9.4f')} "
              f"{_fmt(q('exit_error_deg', 'p95'), '9.4f')} "
              f"{_fmt(q('peak_deviation_deg', 'p50'), '9.3f')} "
              f"{_fmt(q('peak_deviation_deg', 'p95'), '9.3f')} "
              f"{_fmt(q('peak_position_excursion_m', 'p95'), '11.4f')} {d['failed']:>6}")
    print(f"exit tolerance {next(iter(report['designs'].values()))['exit_tol_deg']:g} deg; "
          f"records: {out / 'campaign.jsonl'}, summary: {out / 'summary.json'}")


def _value(value: Any) -> str:
    return format(value, ".4g") if isinstance(value, float) else str(value)


def sweep(report: dict[str, Any], out: Path) -> None:
    """A sweep's Pareto front, what could not be flown, and where the table is."""
    counts = report["counts"]
    judged = (f"{report['samples']}-sample campaign (seed {report['campaign_seed']}) per point"
              if report["samples"] else "nominal flight")
    print(f"sweep: {len(report['points'])} points ({report['mode']}), {judged}, on "
          f"{report['executor']} ({report['workers']} workers), {report['seconds']:.1f} s: "
          + ", ".join(f"{n} {status}" for status, n in counts.items()))
    keys = [p["key"] for p in report["params"]]
    short = [k.rsplit(".", 1)[-1] for k in keys]
    names = short if len(set(short)) == len(short) else keys
    heads = {"exit_error_deg": "exit [deg]", "peak_deviation_deg": "peak [deg]",
             "peak_position_excursion_m": "exc [m]", "recovery_time_s": "recovery [s]"}
    cols = [(c, heads[c.removesuffix("_p95")] + (" p95" if c.endswith("_p95") else ""))
            for c in report["objectives"]]
    if report["samples"]:
        cols.append(("p_exit_within_tol", "P(exit ok)"))
    print(f"Pareto front, {len(report['pareto'])} of {counts['ok']} points flown "
          "(every column minimised; n/a: not recovered, the worst):")
    widths = [max(len(n), 10) for n in names] + [max(len(h), 10) for _, h in cols]
    print(f"{'point':>5} " + " ".join(f"{h:>{w}}" for h, w in zip(
        names + [h for _, h in cols], widths)))
    rows = {r["index"]: r for r in report["points"]}
    for index in report["pareto"]:
        row = rows[index]
        cells = [_value(row["values"][k]) for k in keys] + [
            _fmt(row["metrics"][c], ".4g") for c, _ in cols]
        print(f"{index:>5} " + " ".join(f"{c:>{w}}" for c, w in zip(cells, widths)))
    lost = [r for r in report["points"] if r["error"]]
    for row in lost[:5]:
        print(f"point {row['index']} {row['status']}: {row['error']}")
    if len(lost) > 5:
        print(f"... and {len(lost) - 5} more (sweep.csv has every error)")
    print(f"table: {out / 'sweep.csv'}, front: {out / 'pareto.csv'}, "
          f"sweep: {out / 'sweep.json'}")


def codegen(report: dict[str, Any]) -> None:
    """``recoilctl codegen``: the files written."""
    files = report["files"]
    print(f"code: {files['h']}, {files['c']} ({report['kind']}, {report['precision']}, prefix "
          f"{report['prefix']}_, at most {report['max_iterations']} iterations a step)")


def exported(report: dict[str, Any], contents: dict[str, str]) -> None:
    """``recoilctl export``: the parameter file itself (no ``--out``; its header says which
    values are outside their documented range) or what was written and those warnings."""
    if not report["files"]:
        sys.stdout.write(next(iter(contents.values())))
        return
    how = ("exact" if report["exact"]
           else "mapped with a residual: " + json.dumps(report["residual"]))
    print(f"{report['autopilot']}: {', '.join(report['files'])} "
          f"({len(report['values'])} parameters, {how})")
    for warning in report["warnings"]:
        print(f"warning: {warning}")


IGNORED_SHOWN = 8
"""How many of the unused parameters ``recoilctl import`` names without ``--json``."""


def _why(report: dict[str, Any]) -> str:
    """Why an imported cascade is unstable on the study's plant: its unstable closed-loop
    poles and, where the hover throttles disagree, that the plant is not the file's vehicle."""
    poles = sorted({(round(re, 3), round(abs(im), 3)) for re, im in
                    report["continuous_closed_loop_poles"] if re > 0}, reverse=True)
    text = "poles " + ", ".join(f"{re:g} ± {im:g}j" if im else f"{re:g}"
                                for re, im in poles[:3]) + " 1/s"
    hover = report["hover"]
    if hover is not None and not hover["agrees"]:
        text += (f"; the plant is not the vehicle the file was tuned on (hover throttle "
                 f"{hover['implied']:.3g} against the file's {hover['file_value']:.3g}): give "
                 "its mass, arm and thrust constants in a study")
    return text


def imported(report: dict[str, Any], autopilot: str) -> None:
    """``recoilctl import``: the cascade read back, the file's values outside their documented
    range, its hover throttle against the plant's, the first of the parameters not used, and
    the study settings."""
    print(f"{report['file']}: {autopilot} cascade on {report['plant']} "
          + ("(stable at trim)" if report["stable"] else f"(UNSTABLE at trim: {_why(report)})"))
    for warning in report["warnings"]:
        print(f"warning: {warning}")
    if report["hover"] is not None:
        print(f"hover: {report['hover']['line']}")
    if report["loop_rate"] is not None:
        print(f"loop rate: {report['loop_rate']['line']}")
    ignored = report["ignored"]
    if ignored:
        more = len(ignored) - IGNORED_SHOWN
        print(f"{len(ignored)} parameter{'s' * (len(ignored) != 1)} not used: "
              f"{', '.join(ignored[:IGNORED_SHOWN])}"
              + (f", and {more} more (--json lists them)" if more > 0 else ""))
    for g in report["design"]["gains"]:
        print(f"  {g['name']:<18} {g['value']:<12.6g} {g['unit']:<12} {g['multiplies']}")
    print("as a study's baseline:\n" + report["study_controller"], end="")
