"""``recoilctl bench codegen``: the machinery on the quick problems, its JSON keys and table."""

from __future__ import annotations

import json

import pytest

from recoilctl.benchmarks import bench_codegen


@pytest.fixture(scope="module")
def result():
    return bench_codegen.run(quick=True, steps=12)


def test_keys_and_targets(result):
    json.dumps(result, allow_nan=False)
    assert {"cases", "targets", "solver_choice", "yardsticks", "timing", "environment"} <= set(
        result)
    assert [(c["problem"], c["tuning"]) for c in result["cases"]] == [
        ("planar3dof-lag", "aim"), ("planar3dof-lag", "station"), ("quad3d-lag", "aim"),
        ("quad3d-lag", "station")]
    for case in result["cases"]:
        assert set(case["layouts"]) == {"rank", "dense"} and case["layout"] in case["layouts"]
        for layout in case["layouts"].values():
            assert layout["agreement"]["max_rel_diff"] < 1e-9
        # the rank layout keeps one phase's data and a bank of shot terms: far less memory
        rank, dense = (case["layouts"][k]["static_memory"]["float32"]["total"]
                       for k in ("rank", "dense"))
        assert rank < dense / 2
        for key in ("c_step", "python_step", "c_constrained_steps"):
            assert {"median_us", "p99_us", "max_us"} <= set(case[key]) or key.startswith("c_c")
        assert {"raw_max_us", "shot_median_us"} <= set(case["c_step"])
        assert set(case["static_memory"]) == {"float64", "float32"}
        for size in case["static_memory"].values():
            assert size["total"] == size["text"] + size["data"] + size["bss"] > 0
        # a float32 module takes about half the memory of the float64 one
        memory = case["static_memory"]
        ratio = memory["float32"]["total"] / memory["float64"]["total"]
        assert 0.4 < ratio < 0.6
        assert case["agreement"]["max_rel_diff"] < 1e-9
        assert "python_over_c_median" in case["ratios"]
        if case["tuning"] == "station":  # a short loop may never leave the input box
            assert not case["solvers"] or {"box_qp", "daqp"} <= set(case["solvers"])
            continue
        # aim-hold saturates a rotor through the shot: every solver solves its QPs
        assert {"box_qp", "daqp"} <= set(case["solvers"])
        for solver in case["solvers"].values():
            assert {"solves", "median_us", "p99_us", "max_us", "iterations_median",
                    "iterations_max", "max_abs_diff"} <= set(solver)
            assert solver["max_abs_diff"] < 1e-2  # every solver found the loop's minimiser
        assert case["solvers"]["box_qp"]["max_abs_diff"] == 0.0
        assert case["solvers"]["daqp"]["max_abs_diff"] < 1e-8  # an exact active-set method
    targets = {(t["problem"], t["tuning"], t["what"]): t for t in result["targets"]}
    assert {(problem, tuning, what) for tuning in ("aim", "station")
            for problem, what in (("planar3dof-lag", "c_median_us"),
                                  ("planar3dof-lag", "c_max_us"), ("quad3d-lag", "c_median_us"),
                                  ("quad3d-lag", "c_max_us"))} <= set(targets)
    # the memory target is the default design's module; the aim-hold variant's is reported
    assert ("planar3dof-lag", "station", "static_kb_float32") in targets
    assert ("planar3dof-lag", "aim", "static_kb_float32") not in targets
    assert ("planar3dof-lag", "aim", "static_kb_float32 (reported)") in targets
    for t in result["targets"]:
        if t["met"] is False:
            assert t["why"]
    assert result["solver_choice"]["python_mpc_solver"] in ("daqp", "box_qp")


def test_table_prints_every_target(result):
    table = bench_codegen.format_table(result)
    assert "C float64 rank" in table and "C float64 dense" in table
    assert "daqp" in table and "targets:" in table
    assert table.count("x the target") == 9  # four timing targets per tuning, one memory
