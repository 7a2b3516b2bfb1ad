"""The dual active-set box QP in the active space (:mod:`recoilctl.design.mpc.dual_box_qp`)
and its C (:mod:`recoilctl.design.mpc.mpc_c_dual`): the minimiser against DAQP, the KKT
conditions and, for the problems built around a known minimiser, that minimiser; the
recursively updated factor of :math:`(H^{-1})_{AA}` against a fresh Cholesky at every
iteration; warm starts, the cap and a breakdown; the C in both layouts of :math:`H^{-1}`
against the Python, iteration counts included."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.design.mpc import dual_box_qp
from recoilctl.design.mpc.dual_box_qp import solve_dual_box_qp, unpacked
from recoilctl.design.mpc.mpc_c_dual import CompiledDualQP, dual_module, packed

daqp = pytest.importorskip("daqp")


def with_inverse(qp: dict) -> dict:
    """``qp`` with ``hinv``, :math:`H^{-1}` refined by one Newton step whose residual
    :math:`I - H X` is formed in extended precision (the inverse of the stored :math:`H` to
    rounding, so that DAQP, given :math:`H`, solves the same problem), and
    ``ustar`` :math:`= -H^{-1} q`."""
    hess = qp["hess"]
    x = np.linalg.inv(hess)
    wide = np.asarray(hess, dtype=np.longdouble)
    resid = np.eye(len(hess), dtype=np.longdouble) - wide @ np.asarray(x, dtype=np.longdouble)
    x = np.asarray(x + (np.asarray(x, dtype=np.longdouble) @ resid).astype(float))
    hinv = (x + x.T) / 2
    return {**qp, "hinv": hinv, "ustar": -hinv @ qp["q"]}


def random_qp(seed: int, n: int, cond: float) -> dict:
    """A dense box QP whose Hessian has the eigenvalues ``geomspace(1, cond, n)`` in a
    random basis and whose unconstrained minimiser lies well outside the box."""
    rng = np.random.default_rng(seed)
    basis, _ = np.linalg.qr(rng.standard_normal((n, n)))
    hess = basis @ np.diag(np.geomspace(1.0, cond, n)) @ basis.T
    hess = (hess + hess.T) / 2
    return with_inverse({"hess": hess, "q": 10.0 * rng.standard_normal(n) * np.sqrt(cond),
                         "lb": -rng.uniform(0.1, 1.0, n), "ub": rng.uniform(0.1, 1.0, n),
                         "cond": cond})


def built_qp(seed: int, n: int, *, kinds: str) -> dict:
    """A box QP built around its minimiser: coordinate ``i`` is of kind ``kinds[i % len]``,
    ``U`` on its upper bound with a positive multiplier, ``L`` on its lower one with a
    negative multiplier, ``u``/``l`` on its bound with a zero multiplier (degenerate),
    ``f`` strictly inside; :math:`q = -H U^\\star - \\lambda`."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n))
    hess = a @ a.T + 0.5 * np.eye(n)
    lb, ub = -rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    kind = np.array([kinds[i % len(kinds)] for i in range(n)])
    x = np.where(np.isin(kind, ["U", "u"]), ub, np.where(np.isin(kind, ["L", "l"]), lb,
                                                         rng.uniform(0.2, 0.8, n) * ub))
    lam = np.where(kind == "U", rng.uniform(1.0, 5.0, n),
                   np.where(kind == "L", -rng.uniform(1.0, 5.0, n), 0.0))
    return with_inverse({"hess": hess, "q": -hess @ x - lam, "lb": lb, "ub": ub, "x": x,
                         "lam": lam, "cond": float(np.linalg.cond(hess)),
                         "degenerate": bool(set(kinds) & set("ul"))})


RANDOM = [random_qp(seed, n, cond) for seed, (n, cond) in enumerate(
    [(3, 1.0), (8, 10.0), (16, 1e2), (24, 1e3), (12, 1e6), (20, 1e8), (24, 1e8)])]
BUILT = [built_qp(10 + seed, n, kinds=kinds) for seed, (n, kinds) in enumerate(
    [(9, "UufLl"), (12, "uulf"), (16, "ULf"), (7, "f"), (10, "UL"), (11, "uLlU")])]
ALL = RANDOM + BUILT


def daqp_minimiser(qp: dict) -> np.ndarray:
    n = len(qp["q"])
    x, _, flag, _ = daqp.solve(qp["hess"], qp["q"], np.zeros((0, n)), qp["ub"], qp["lb"],
                               primal_tol=1e-12)
    assert flag > 0
    return np.asarray(x)


def solve(qp: dict, **kw):
    return solve_dual_box_qp(qp["hinv"], qp["ustar"], qp["lb"], qp["ub"], **kw)


def check_kkt(qp: dict, res, rtol: float = 1e-9) -> None:
    """Stationarity, complementarity and primal and dual feasibility of ``res`` with the
    Hessian itself, each relative to the problem's scale."""
    hess, q, lb, ub, u = qp["hess"], qp["q"], qp["lb"], qp["ub"], res.u
    lam = -(hess @ u + q)
    scale = np.abs(hess).sum(axis=1).max() * max(1.0, np.abs(u).max()) + np.abs(q).max()
    held = res.upper | res.lower
    assert not np.any(res.upper & res.lower)
    np.testing.assert_allclose(lam[~held], 0.0, atol=rtol * scale)  # stationarity
    np.testing.assert_array_equal(u[res.upper], ub[res.upper])  # complementarity
    np.testing.assert_array_equal(u[res.lower], lb[res.lower])
    np.testing.assert_allclose(res.multipliers, np.where(held, lam, 0.0), atol=rtol * scale)
    bound = max(1.0, np.abs(lb).max(), np.abs(ub).max())
    assert np.all(u <= ub + rtol * bound) and np.all(u >= lb - rtol * bound)  # primal
    assert np.all(lam[res.upper] >= -rtol * scale)  # dual
    assert np.all(lam[res.lower] <= rtol * scale)


def solve_watched(qp: dict, **kw):
    """The solve, and the largest difference of the maintained factor from a fresh
    Cholesky of :math:`(H^{-1})_{AA}` (in the factor's order) over every iteration,
    relative to the fresh factor's largest entry; and how many factors were seen."""
    seen = []

    def watch(order: np.ndarray, low: np.ndarray) -> None:
        if len(order) == 0:
            assert low.shape == (0, 0)
            seen.append(0.0)
            return
        fresh = np.linalg.cholesky(qp["hinv"][np.ix_(order, order)])
        seen.append(float(np.abs(low - fresh).max() / np.abs(fresh).max()))
    return solve(qp, monitor=watch, **kw), seen


def ids(qp: dict) -> str:
    return f"n{len(qp['q'])}-cond{qp['cond']:.0e}"


@pytest.mark.parametrize("qp", ALL, ids=ids)
def test_minimiser_matches_daqp_kkt_and_a_fresh_factor_every_iteration(qp):
    res, seen = solve_watched(qp)
    assert res.u is not None and res.refactorizations == 0
    check_kkt(qp, res)
    ref = daqp_minimiser(qp)
    np.testing.assert_allclose(res.u, ref, rtol=0, atol=1e-9 * max(1.0, np.abs(ref).max()))
    if "x" in qp:  # built around a known minimiser
        np.testing.assert_allclose(res.u, qp["x"], rtol=0, atol=1e-9 * np.abs(qp["x"]).max())
    assert len(seen) == res.iterations + 1  # the start and every working-set change
    assert max(seen) <= 1e-10


def test_packed_inverse_is_the_same_problem():
    qp = RANDOM[3]
    dense = solve(qp)
    tri = solve_dual_box_qp(packed(qp["hinv"]), qp["ustar"], qp["lb"], qp["ub"])
    np.testing.assert_array_equal(unpacked(packed(qp["hinv"])), qp["hinv"])
    np.testing.assert_array_equal(tri.u, dense.u)
    assert tri.iterations == dense.iterations
    with pytest.raises(ValueError, match="hinv"):
        unpacked(np.zeros(7))


def test_all_free_is_the_unconstrained_minimiser_in_no_iteration():
    qp = built_qp(3, 9, kinds="f")
    res = solve(qp)
    assert res.iterations == 0 and not res.upper.any() and not res.lower.any()
    np.testing.assert_array_equal(res.u, qp["ustar"])
    np.testing.assert_allclose(res.u, np.linalg.solve(qp["hess"], -qp["q"]), rtol=1e-12)


def test_one_variable_is_the_clipped_minimiser():
    """:math:`n = 1`: one full step onto the violated bound, :math:`\\lambda = -(h u + q)`."""
    for q, u_exp in ((-8.0, 1.5), (6.0, -0.5), (1.0, -0.25)):
        res = solve_dual_box_qp(np.array([[0.25]]), np.array([-q / 4.0]), np.array([-0.5]),
                                np.array([1.5]))
        assert res.u[0] == u_exp and res.iterations == int(u_exp != -0.25)
        assert res.multipliers[0] == pytest.approx(-(4.0 * u_exp + q), rel=1e-15)


def test_all_at_bounds_holds_every_bound():
    qp = built_qp(4, 10, kinds="UL")
    res, seen = solve_watched(qp)
    np.testing.assert_array_equal(res.u, qp["x"])  # held bounds are the bounds exactly
    np.testing.assert_array_equal(res.upper, qp["lam"] > 0)
    np.testing.assert_array_equal(res.lower, qp["lam"] < 0)
    np.testing.assert_allclose(res.multipliers, qp["lam"], rtol=1e-9)
    assert max(seen) <= 1e-10


@pytest.mark.parametrize("qp", ALL, ids=ids)
def test_warm_start_from_the_optimal_working_set_needs_at_most_one_iteration(qp):
    cold = solve(qp)
    warm, seen = solve_watched(qp, upper=cold.upper, lower=cold.lower)
    assert warm.iterations <= 1
    np.testing.assert_allclose(warm.u, cold.u, rtol=0,
                               atol=1e-12 * qp["cond"] * max(1.0, np.abs(cold.u).max()))
    assert max(seen) <= 1e-10


@pytest.mark.parametrize("seed", range(6))
def test_warm_start_from_a_wrong_working_set_reaches_the_minimiser(seed):
    """A random held set: the bounds of the wrong sign are dropped first (each one
    iteration), then the method runs as from the cold start."""
    qp = random_qp(20 + seed, 18, 1e3)
    rng = np.random.default_rng(seed)
    upper = rng.random(18) < 0.4
    lower = ~upper & (rng.random(18) < 0.4)
    res, seen = solve_watched(qp, upper=upper, lower=lower)
    check_kkt(qp, res)
    ref = daqp_minimiser(qp)
    np.testing.assert_allclose(res.u, ref, rtol=0, atol=1e-9 * max(1.0, np.abs(ref).max()))
    assert len(seen) == res.iterations + 1 and max(seen) <= 1e-10


def test_the_cap_returns_none_one_iteration_short():
    qp = RANDOM[3]
    full = solve(qp)
    assert full.iterations > 5
    short = solve(qp, max_iter=full.iterations - 1)
    assert short.u is None and short.iterations == full.iterations - 1
    exact = solve(qp, max_iter=full.iterations)
    np.testing.assert_array_equal(exact.u, full.u)


def test_a_breakdown_refactors_and_is_counted(monkeypatch):
    """With every appended pivot declared a breakdown, each bound added refactors: from the
    cold start (iterations + bounds held) / 2 bounds are added, and the minimiser is the
    same."""
    qp = RANDOM[4]
    plain = solve(qp)
    adds = (plain.iterations + int((plain.upper | plain.lower).sum())) // 2
    assert adds > 0 and adds < plain.iterations  # bounds were dropped too
    monkeypatch.setattr(dual_box_qp, "PIVOT_TOL", 2.0)
    res, seen = solve_watched(qp)
    assert res.refactorizations == adds and res.iterations == plain.iterations
    np.testing.assert_allclose(res.u, plain.u, rtol=0, atol=1e-12 * qp["cond"])
    assert max(seen) <= 1e-10


def test_a_warm_start_leaves_out_its_breakdowns_and_infinite_bounds(monkeypatch):
    """A warm-start bound whose pivot would be a breakdown, or whose value is infinite, is
    not held: with every pivot a breakdown the warm start is the cold one, iterate for
    iterate; with one bound infinite, that one is left out of an otherwise optimal start."""
    qp = RANDOM[4]
    cold = solve(qp)
    lb = qp["lb"].copy()
    i = int(np.flatnonzero(cold.lower)[0])
    lb[i] = -np.inf
    part = solve_dual_box_qp(qp["hinv"], qp["ustar"], lb, qp["ub"], upper=cold.upper,
                             lower=cold.lower)
    assert not part.lower[i] and part.u[i] < qp["lb"][i]  # the finite bound no longer binds
    monkeypatch.setattr(dual_box_qp, "PIVOT_TOL", 2.0)
    warm = solve(qp, upper=cold.upper, lower=cold.lower)
    assert warm.iterations == cold.iterations and warm.refactorizations > 0
    np.testing.assert_allclose(warm.u, cold.u, rtol=0, atol=1e-12 * qp["cond"])


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """The C module for each problem size and layout of :math:`H^{-1}`, compiled once."""
    root = tmp_path_factory.mktemp("dual_qp")
    sizes = sorted({len(qp["q"]) for qp in ALL})
    return {(n, layout): CompiledDualQP(n, root / f"{layout}{n}", layout=layout)
            for n in sizes for layout in ("packed", "dense")}


def assert_same(c_res, py_res, qp: dict) -> None:
    """The C result equals the Python one: working set, counts, multipliers and minimiser
    (to 1e-12 relative, or its conditioning's :math:`\\kappa \\cdot 10^{-15}` when larger).
    On a degenerate problem the minimiser only: a bound held with a zero multiplier ties the
    partial and the full step exactly, and rounding decides which is taken first."""
    cond = qp["cond"]
    if qp.get("degenerate"):
        check_kkt(qp, c_res)
        np.testing.assert_allclose(c_res.u, py_res.u, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(py_res.u).max()))
        return
    assert (c_res.iterations, c_res.refactorizations) == (py_res.iterations,
                                                          py_res.refactorizations)
    np.testing.assert_array_equal(c_res.upper, py_res.upper)
    np.testing.assert_array_equal(c_res.lower, py_res.lower)
    if py_res.u is None:
        assert c_res.u is None
        return
    tol = max(1e-12, 1e-15 * cond)
    np.testing.assert_allclose(c_res.u, py_res.u, rtol=0,
                               atol=tol * max(1.0, np.abs(py_res.u).max()))
    np.testing.assert_allclose(c_res.multipliers, py_res.multipliers, rtol=0,
                               atol=tol * max(1.0, np.abs(py_res.multipliers).max()))


@pytest.mark.parametrize("layout", ["packed", "dense"])
@pytest.mark.parametrize("qp", ALL, ids=ids)
def test_c_equals_python_cold_warm_and_capped(qp, layout, compiled):
    lib = compiled[len(qp["q"]), layout]
    args = (qp["hinv"], qp["ustar"], qp["lb"], qp["ub"])
    cold = solve(qp)
    assert_same(lib.solve(*args)[0], cold, qp)
    rng = np.random.default_rng(len(qp["q"]))
    upper = rng.random(len(qp["q"])) < 0.3
    lower = ~upper & (rng.random(len(qp["q"])) < 0.3)
    for start in ((cold.upper, cold.lower), (upper, lower)):
        warm = solve(qp, upper=start[0], lower=start[1])
        assert_same(lib.solve(*args, upper=start[0], lower=start[1])[0], warm, qp)
    if cold.iterations and not qp.get("degenerate"):  # a tie moves the cap
        cap = cold.iterations - 1
        assert_same(lib.solve(*args, max_iter=cap)[0], solve(qp, max_iter=cap), qp)


def test_c_float32_builds_and_solves_to_single_precision(tmp_path):
    qp = BUILT[0]
    lib = CompiledDualQP(len(qp["q"]), tmp_path, precision="float32")
    res, ns = lib.solve(qp["hinv"], qp["ustar"], qp["lb"], qp["ub"], repeats=3)
    np.testing.assert_allclose(res.u, qp["x"], rtol=0, atol=1e-4 * np.abs(qp["x"]).max())
    assert len(ns) == 3 and np.all(ns > 0)


def test_c_is_clean_under_the_sanitizers(tmp_path):
    """The module built with AddressSanitizer and UndefinedBehaviorSanitizer as a program
    that solves one QP cold, warm from a wrong set and capped, printing each result: no
    report, and the results the Python's."""
    import subprocess

    from recoilctl.design.codegen.c_harness import SANITIZE_FLAGS, STRICT_FLAGS, compiler
    from recoilctl.design.codegen.cwrite import Emitter

    qp = RANDOM[3]
    n = len(qp["q"])
    rng = np.random.default_rng(7)
    upper = rng.random(n) < 0.3
    lower = ~upper & (rng.random(n) < 0.3)
    cold = solve(qp)
    cap = cold.iterations - 1
    code = dual_module(n)
    code.write(tmp_path)
    em = Emitter("dqp", "float64")
    masks = "\n".join(em.ints(name, m.astype(int).tolist(), "unsigned char")
                      for name, m in (("UP", upper), ("LO", lower)))
    main = "\n".join([
        "#include <stdio.h>", '#include "dual_qp.h"',
        em.table("HINV", packed(qp["hinv"])), em.table("US", qp["ustar"]),
        em.table("LB", qp["lb"]), em.table("UB", qp["ub"]), masks,
        f"""int main(void)
{{
    dqp_real u[{n}], lam[{n}];
    unsigned char up[{n}], lo[{n}];
    unsigned long counts[2];
    int run, i, ok;
    for (run = 0; run < 3; ++run) {{
        for (i = 0; i < {n}; ++i) {{
            up[i] = run == 1 ? UP[i] : 0;
            lo[i] = run == 1 ? LO[i] : 0;
        }}
        ok = dqp_solve(HINV, US, LB, UB, up, lo, run == 1, run == 2 ? {cap} : 100, u, lam,
                       counts);
        printf("%d %lu", ok, counts[0]);
        for (i = 0; i < {n}; ++i) printf(" %.17g", u[i]);
        printf("\\n");
    }}
    return 0;
}}
"""])
    (tmp_path / "main.c").write_text(main, encoding="utf-8")
    flags = [f for f in STRICT_FLAGS if f != "-O2"] + ["-O1", *SANITIZE_FLAGS]
    exe = tmp_path / "main"
    subprocess.run([compiler(), *flags, "-o", str(exe), str(tmp_path / "dual_qp.c"),
                    str(tmp_path / "main.c"), "-lm"], check=True, capture_output=True)
    done = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
    assert done.returncode == 0 and not done.stderr.strip(), done.stderr
    rows = [line.split() for line in done.stdout.splitlines()]
    warm = solve(qp, upper=upper, lower=lower)
    for row, ref in zip(rows, (cold, warm)):
        assert (int(row[0]), int(row[1])) == (1, ref.iterations)
        np.testing.assert_allclose(np.array(row[2:], dtype=float), ref.u, rtol=0, atol=1e-12)
    assert (int(rows[2][0]), int(rows[2][1])) == (0, cap)
