"""C of the dual active-set box QP of :mod:`recoilctl.design.mpc.dual_box_qp` (Goldfarb &
Idnani 1983) in the active space, the Cholesky factor of :math:`(H^{-1})_{\\mathcal A\\mathcal
A}` over the held bounds updated recursively, and a small compiled module of it for tests and
benchmarks.

:func:`dual_box_qp_function` emits ``<p>_dual_box_qp`` for :math:`n_v` variables: the same
steps, in the same order, as :func:`~recoilctl.design.mpc.dual_box_qp.solve_dual_box_qp`, so
that in double precision the two agree to rounding, iteration counts included. It reads
:math:`H^{-1}` in either layout of :data:`HINV_LAYOUTS`: ``"packed"``, the lower triangle by
rows as the dense layout of :mod:`recoilctl.design.mpc.mpc_c` stores each phase's
(``PACKED_AT``), or ``"dense"``, :math:`n_v^2` reals by rows; and :math:`U^\\star = -H^{-1} q`.
The factor is packed by rows of its lower triangle, as in
:mod:`recoilctl.design.mpc.mpc_c_linalg`, whose ``<p>_cholesky``, ``<p>_forward`` and
``<p>_backward`` it uses; it lives in the static workspace ``dws`` (not reentrant), one
:math:`n_v (n_v + 1) / 2` triangle. Appending a row is the forward substitution the step
made; deleting row and column :math:`j` moves the rows below it up in place and turns each
by the rotations of the rows above it (every access along a row,
:math:`O((n_{\\mathcal A} - j)^2)`). Bounds must be finite.

An iteration costs one forward and one backward substitution of order :math:`n_{\\mathcal A}`
and the :math:`n_v (n_{\\mathcal A} + 1)` products of the step :math:`\\dot U` (3); forming the
point (2) at the start and the end costs as much. A warm start with :math:`n_{\\mathcal A}`
bounds held appends them one by one (below :math:`n_{\\mathcal A}^3 / 3` flops).

:func:`dual_module` wraps it as a module ``<p>_solve`` (and ``<p>_solve_timed``, timed by
``CLOCK_MONOTONIC``) and :class:`CompiledDualQP` calls that through :mod:`ctypes`.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from recoilctl.design.codegen.c_harness import compile_shared
from recoilctl.design.codegen.cwrite import CodegenError, Emitter, GeneratedCode, check_names
from recoilctl.design.mpc.dual_box_qp import PIVOT_TOL, PRIMAL_TOL, DualBoxQPResult
from recoilctl.design.mpc.mpc_c_linalg import cholesky_functions

HINV_LAYOUTS = ("packed", "dense")
"""How the C reads :math:`H^{-1}` (module docstring)."""


def _columns(em: Emitter, nv: int, layout: str) -> str:
    """``<p>_dual_columns``: :math:`y \\mathrel{+}= (H^{-1})_{:S} x` over the bounds
    :math:`S` listed in ``dws.act``, and the entry macro ``<P>_DUAL_HINV``, in ``layout``."""
    p, r = em.prefix, em.real
    if layout == "dense":
        return f"""/* (H^-1)(i, j), H^-1 by rows. */
#define {p.upper()}_DUAL_HINV(h, i, j) ((h)[(i) * {nv} + (j)])

/* y += (H^-1)_:S x, S = dws.act[0..m): along the rows act[a]. */
static void {p}_dual_columns(const {r} *hinv, int m, const {r} *x, {r} *y)
{{
    int a, i;
    for (a = 0; a < m; ++a) {{
        const {r} *row = hinv + dws.act[a] * {nv}, xa = x[a];
        for (i = 0; i < {nv}; ++i) y[i] += row[i] * xa;
    }}
}}
"""
    return f"""/* (H^-1)(i, j), H^-1 packed by rows of its lower triangle. */
#define {p.upper()}_DUAL_HINV(h, i, j) PACKED_AT(h, i, j)

/* y += (H^-1)_:S x, S = dws.act[0..m), along the triangle's rows: row act[a] up to its
 * diagonal for the entries i <= act[a]; for the others row i's entries at the columns of S
 * below i, S sorted first (dws.sorted, with x in dws.xs) by a pass over the variables. */
static void {p}_dual_columns(const {r} *hinv, int m, const {r} *x, {r} *y)
{{
    int a, b, i, ns = 0;
    for (a = 0; a < m; ++a) {{
        const int j = dws.act[a];
        const {r} *row = hinv + j * (j + 1) / 2, xa = x[a];
        for (i = 0; i <= j; ++i) y[i] += row[i] * xa;
        dws.xs[j] = xa;
        dws.in_s[j] = 1;
    }}
    for (i = 0; i < {nv}; ++i)
        if (dws.in_s[i]) {{
            dws.in_s[i] = 0;
            dws.xs[ns] = dws.xs[i];
            dws.sorted[ns++] = i;
        }}
    for (i = 1; i < {nv}; ++i) {{
        const {r} *row = hinv + i * (i + 1) / 2;
        {r} v = 0;
        for (b = 0; b < ns && dws.sorted[b] < i; ++b) v += row[dws.sorted[b]] * dws.xs[b];
        y[i] += v;
    }}
}}
"""


def dual_box_qp_function(em: Emitter, nv: int, *, layout: str = "packed",
                         primal_tol: float = PRIMAL_TOL) -> str:
    """The workspace ``dws`` and ``<p>_dual_box_qp`` (module docstring) for ``nv``
    variables, :math:`H^{-1}` in ``layout``; needs ``PACKED_AT``, ``<p>_cholesky``,
    ``<p>_forward``, ``<p>_backward``
    (:func:`~recoilctl.design.mpc.mpc_c_linalg.cholesky_functions`) and ``<P>_SQRT`` before
    it."""
    if layout not in HINV_LAYOUTS:
        raise CodegenError(f"layout: {layout!r} is not one of {', '.join(HINV_LAYOUTS)}")
    p, r, n = em.prefix, em.real, em.num
    sqrt, hinv_at = f"{p.upper()}_SQRT", f"{p.upper()}_DUAL_HINV"
    sorted_ws = (f"    {r} xs[{nv}];\n    int sorted[{nv}];\n    unsigned char in_s[{nv}];\n"
                 if layout == "packed" else "")
    return f"""/* Workspace of the dual box QP (not reentrant): the factor R of (H^-1)_AA packed by rows,
 * the held bounds in its order with their multipliers lambda_A (H U + q + lambda = 0), each
 * variable's side (+1: U_i = ub_i, -1: U_i = lb_i, 0: free) and bound, the point, the step
 * and (H^-1 packed) the held bounds sorted for {p}_dual_columns. */
static struct {{
    {r} chol[{nv * (nv + 1) // 2}];
    int act[{nv}];
    int na;
    signed char side[{nv}];
    {r} bound[{nv}];
    {r} u[{nv}];
    {r} lam[{nv}];
    {r} w[{nv}];
    {r} v[{nv}];
    {r} du[{nv}];
    {r} x[{nv}];
{sorted_ws}    {r} cs[{nv}];
    {r} sn[{nv}];
    unsigned long refactorizations;
}} dws;

""" + _columns(em, nv, layout) + f"""
/* The bound at factor position j leaves: row j deleted, each row below moved up one place
 * and column j's entry turned into its later columns by the rotations of the rows above it
 * (whose cosines and sines dws.cs, dws.sn its own diagonal then extends). */
static void {p}_dual_delete(int j)
{{
    {r} *c = dws.chol;
    int a, b, k;
    for (a = j + 1; a < dws.na; ++a) {{
        {r} *row = c + (a - 1) * a / 2;
        const {r} *from = c + a * (a + 1) / 2;
        {r} x = from[j], d, rr;
        for (b = 0; b < j; ++b) row[b] = from[b];
        for (b = j + 1; b <= a; ++b) row[b - 1] = from[b];
        dws.act[a - 1] = dws.act[a];
        dws.lam[a - 1] = dws.lam[a];
        for (k = j; k < a - 1; ++k) {{
            const {r} l = row[k];
            row[k] = dws.cs[k] * l + dws.sn[k] * x;
            x = dws.cs[k] * x - dws.sn[k] * l;
        }}
        d = row[a - 1];
        rr = {sqrt}(d * d + x * x);
        dws.cs[a - 1] = d / rr;
        dws.sn[a - 1] = x / rr;
        row[a - 1] = rr;
    }}
    dws.na -= 1;
}}

/* w = R^-1 (H^-1)_A,var in dws.w; returns the Schur complement (H^-1)_var,var - w'w. */
static {r} {p}_dual_schur(const {r} *hinv, int var)
{{
    {r} c = {hinv_at}(hinv, var, var);
    int a;
    for (a = 0; a < dws.na; ++a) dws.w[a] = {hinv_at}(hinv, var, dws.act[a]);
    {p}_forward(dws.chol, dws.na, dws.w);
    for (a = 0; a < dws.na; ++a) c -= dws.w[a] * dws.w[a];
    return c;
}}

/* Bound var joins the factor, last, with multiplier lam: the row [w', sqrt(c)] (w, c from
 * {p}_dual_schur). A pivot c below PIVOT_TOL (H^-1)_var,var is a breakdown: the factor is
 * computed afresh when refactor (counted). Returns 0 when var is not appended. */
static int {p}_dual_append(const {r} *hinv, int var, {r} c, {r} lam, int refactor)
{{
    const int m = dws.na;
    int a, b;
    dws.act[m] = var;
    dws.lam[m] = lam;
    if (c > {n(PIVOT_TOL)} * {hinv_at}(hinv, var, var)) {{
        for (a = 0; a < m; ++a) dws.chol[m * (m + 1) / 2 + a] = dws.w[a];
        dws.chol[m * (m + 1) / 2 + m] = {sqrt}(c);
        dws.na = m + 1;
        return 1;
    }}
    if (!refactor) return 0;
    dws.refactorizations += 1;
    for (a = 0; a <= m; ++a)
        for (b = 0; b <= a; ++b)
            dws.chol[a * (a + 1) / 2 + b] = {hinv_at}(hinv, dws.act[a], dws.act[b]);
    if (!{p}_cholesky(dws.chol, m + 1)) return 0;
    dws.na = m + 1;
    return 1;
}}

/* The working set's point: R R' lambda_A = U*_A - b_A, U = U* - (H^-1)_:A lambda_A,
 * U_A = b_A. */
static void {p}_dual_point(const {r} *hinv, const {r} *ustar)
{{
    int a, i;
    for (a = 0; a < dws.na; ++a) dws.lam[a] = ustar[dws.act[a]] - dws.bound[dws.act[a]];
    {p}_forward(dws.chol, dws.na, dws.lam);
    {p}_backward(dws.chol, dws.na, dws.lam);
    for (i = 0; i < {nv}; ++i) dws.u[i] = ustar[i];
    for (a = 0; a < dws.na; ++a) dws.v[a] = -dws.lam[a];
    {p}_dual_columns(hinv, dws.na, dws.v, dws.u);
    for (a = 0; a < dws.na; ++a) dws.u[dws.act[a]] = dws.bound[dws.act[a]];
}}

/* Box QP min 1/2 U'HU + q'U, lb <= U <= ub, H > 0, from H^-1 and U* = -H^-1 q, by the dual
 * active-set method of Goldfarb & Idnani in the active space: from the cold start
 * (warm = 0) or the working set (upper, lower), each iteration adds the most violated bound
 * or, on a partial step, drops the held bound whose multiplier reaches zero. Returns 1 with
 * the minimiser in dws.u, 0 after max_iter working-set changes (or a factor beyond repair);
 * the working set at the end in (upper, lower), the changes in *iterations. */
static int {p}_dual_box_qp(const {r} *hinv, const {r} *ustar, const {r} *lb, const {r} *ub,
                           unsigned char *upper, unsigned char *lower, int warm, int max_iter,
                           unsigned long *iterations)
{{
    int i, a, it = 0, ok = 0;
    dws.na = 0;
    dws.refactorizations = 0;
    for (i = 0; i < {nv}; ++i) {{
        dws.side[i] = (signed char)(!warm ? 0 : upper[i] ? 1 : lower[i] ? -1 : 0);
        dws.bound[i] = dws.side[i] > 0 ? ub[i] : dws.side[i] < 0 ? lb[i] : 0;
        if (dws.side[i] && !{p}_dual_append(hinv, i, {p}_dual_schur(hinv, i), 0, 0))
            dws.side[i] = 0;
    }}
    {p}_dual_point(hinv, ustar);
    for (;;) {{
        /* a dual feasible start: drop the most negative held multiplier */
        {r} most = 0;
        int k = -1;
        for (a = 0; a < dws.na; ++a)
            if (dws.side[dws.act[a]] * dws.lam[a] < most) {{
                most = dws.side[dws.act[a]] * dws.lam[a];
                k = a;
            }}
        if (k < 0) break;
        if (it == max_iter) goto done;
        ++it;
        dws.side[dws.act[k]] = 0;
        {p}_dual_delete(k);
        {p}_dual_point(hinv, ustar);
    }}
    for (;;) {{
        {r} worst = {n(primal_tol)}, bp, tp = 0;
        int p = -1, sp;
        for (i = 0; i < {nv}; ++i) {{
            {r} v;
            if (dws.side[i]) continue;
            v = dws.u[i] - ub[i];
            if (lb[i] - dws.u[i] > v) v = lb[i] - dws.u[i];
            if (v > worst) {{
                worst = v;
                p = i;
            }}
        }}
        if (p < 0) {{
            {p}_dual_point(hinv, ustar);
            ok = 1;
            goto done;
        }}
        sp = dws.u[p] > ub[p] ? 1 : -1;
        bp = sp > 0 ? ub[p] : lb[p];
        for (;;) {{
            const {r} c = {p}_dual_schur(hinv, p);
            {r} tmin = 0, t;
            int k = -1;
            /* v = R^-T w; dU/dt = -sp ((H^-1)_:p - (H^-1)_:A v), dlambda_A/dt = -sp v */
            for (a = 0; a < dws.na; ++a) dws.v[a] = dws.w[a];
            {p}_backward(dws.chol, dws.na, dws.v);
            for (i = 0; i < {nv}; ++i) dws.du[i] = 0;
            for (a = 0; a < dws.na; ++a) dws.x[a] = sp * dws.v[a];
            dws.act[dws.na] = p;
            dws.x[dws.na] = -sp;
            {p}_dual_columns(hinv, dws.na + 1, dws.x, dws.du);
            /* the partial step's blocking bound: mu = side lambda falling to zero */
            for (a = 0; a < dws.na; ++a) {{
                const int s = dws.side[dws.act[a]];
                const {r} dmu = -sp * s * dws.v[a], mu = s * dws.lam[a];
                if (dmu < 0) {{
                    const {r} ratio = (mu > 0 ? mu : 0) / -dmu;
                    if (k < 0 || ratio < tmin) {{
                        tmin = ratio;
                        k = a;
                    }}
                }}
            }}
            t = sp * (dws.u[p] - bp) / c;
            if (it == max_iter) goto done;
            ++it;
            if (k >= 0 && tmin < t) t = tmin;
            else k = -1;
            for (i = 0; i < {nv}; ++i)
                if (!dws.side[i]) dws.u[i] += t * dws.du[i];
            for (a = 0; a < dws.na; ++a) dws.lam[a] -= t * sp * dws.v[a];
            tp += t;
            if (k >= 0) {{
                dws.side[dws.act[k]] = 0;
                {p}_dual_delete(k);
                continue;
            }}
            dws.u[p] = bp;
            dws.side[p] = (signed char)sp;
            dws.bound[p] = bp;
            if (!{p}_dual_append(hinv, p, c, sp * tp, 1)) {{
                dws.side[p] = 0;
                goto done;
            }}
            break;
        }}
    }}
done:
    for (i = 0; i < {nv}; ++i) {{
        upper[i] = dws.side[i] > 0;
        lower[i] = dws.side[i] < 0;
    }}
    *iterations = (unsigned long)it;
    return ok;
}}
"""


def dual_module(nv: int, *, name: str = "dual_qp", prefix: str = "dqp",
                precision: str = "float64", layout: str = "packed",
                primal_tol: float = PRIMAL_TOL) -> GeneratedCode:
    """A module of :func:`dual_box_qp_function` alone for ``nv`` variables, exporting

    ``int <p>_solve(hinv, ustar, lb, ub, upper, lower, warm, max_iter, u, lam, counts)``:
    the solve (:math:`H^{-1}` in ``layout``), its minimiser in ``u``, the signed multipliers
    :math:`\\lambda` in ``lam``, ``counts = (iterations, refactorizations)``; and
    ``<p>_solve_timed`` (the same and ``repeats``, ``ns``): ``repeats`` solves from the same
    start, each timed [ns]."""
    check_names(name, prefix, precision)
    em = Emitter(prefix, precision)
    p, r, P = prefix, em.real, prefix.upper()
    args = (f"const {r} *hinv, const {r} *ustar, const {r} *lb, const {r} *ub,\n"
            f"    unsigned char *upper, unsigned char *lower, int warm, int max_iter, {r} *u,\n"
            f"    {r} *lam, unsigned long counts[2]")
    guard = f"RECOILCTL_{P}_DUAL_H"
    header = "\n".join([
        f"/* {name}: the dual active-set box QP (recoilctl.design.mpc.mpc_c_dual) for "
        f"{nv} variables, H^-1 {layout}. */", f"#ifndef {guard}", f"#define {guard}",
        f"typedef {em.ctype} {r};", f"#define {P}_NV {nv}",
        f"int {p}_solve({args});",
        f"int {p}_solve_timed({args}, long repeats, double *ns);", "#endif", ""])
    sqrt = "sqrt" if precision == "float64" else "sqrtf"
    source = "\n".join([
        "#define _POSIX_C_SOURCE 199309L", "#include <math.h>", "#include <time.h>",
        f'#include "{name}.h"', f"#define {P}_SQRT {sqrt}", "",
        cholesky_functions(em),
        dual_box_qp_function(em, nv, layout=layout, primal_tol=primal_tol),
        f"""int {p}_solve({args})
{{
    int i, a, ok;
    unsigned long it = 0;
    ok = {p}_dual_box_qp(hinv, ustar, lb, ub, upper, lower, warm, max_iter, &it);
    for (i = 0; i < {nv}; ++i) {{
        u[i] = dws.u[i];
        lam[i] = 0;
    }}
    for (a = 0; a < dws.na; ++a) lam[dws.act[a]] = dws.lam[a];
    counts[0] = it;
    counts[1] = dws.refactorizations;
    return ok;
}}

int {p}_solve_timed({args}, long repeats, double *ns)
{{
    unsigned char up[{nv}], lo[{nv}];
    long k;
    int i, ok = 0;
    for (k = 0; k < repeats; ++k) {{
        struct timespec a, b;
        for (i = 0; i < {nv}; ++i) {{
            up[i] = upper[i];
            lo[i] = lower[i];
        }}
        clock_gettime(CLOCK_MONOTONIC, &a);
        ok = {p}_solve(hinv, ustar, lb, ub, up, lo, warm, max_iter, u, lam, counts);
        clock_gettime(CLOCK_MONOTONIC, &b);
        ns[k] = (double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec);
    }}
    for (i = 0; i < {nv}; ++i) {{
        upper[i] = up[i];
        lower[i] = lo[i];
    }}
    return ok;
}}
"""])
    return GeneratedCode(name=name, prefix=prefix, kind="dual-box-qp", precision=precision,
                         header=header, source=source, stats=(),
                         meta={"inputs": nv, "layout": layout})


def packed(matrix: np.ndarray) -> np.ndarray:
    """The lower triangle of ``matrix`` by rows (``PACKED_AT``'s layout)."""
    return np.asarray(matrix, dtype=float)[np.tril_indices(len(matrix))]


class CompiledDualQP:
    """:func:`dual_module` compiled (``-O2`` and the strict flags) and called by ctypes.

    Parameters
    ----------
    nv : int
        Variables.
    directory : str or pathlib.Path
        Where to build.
    precision : str
        ``"float64"`` or ``"float32"``.
    layout : str
        How the C reads :math:`H^{-1}` (:data:`HINV_LAYOUTS`).
    """

    def __init__(self, nv: int, directory: str | Path, *, precision: str = "float64",
                 layout: str = "packed"):
        self.nv, self.layout = nv, layout
        self.code = dual_module(nv, precision=precision, layout=layout)
        self.dll = ctypes.CDLL(str(compile_shared(self.code, directory)))
        self.dtype = np.float64 if precision == "float64" else np.float32
        self._real = ctypes.c_double if precision == "float64" else ctypes.c_float
        real, flags = ctypes.POINTER(self._real), ctypes.POINTER(ctypes.c_ubyte)
        args = [real, real, real, real, flags, flags, ctypes.c_int, ctypes.c_int, real, real,
                ctypes.POINTER(ctypes.c_ulong)]
        self.dll.dqp_solve.argtypes = args
        self.dll.dqp_solve_timed.argtypes = [*args, ctypes.c_long,
                                             ctypes.POINTER(ctypes.c_double)]

    def solve(self, hinv: np.ndarray, ustar: np.ndarray, lb: np.ndarray, ub: np.ndarray, *,
              upper: np.ndarray | None = None, lower: np.ndarray | None = None,
              max_iter: int = 100, repeats: int = 0) -> tuple[DualBoxQPResult, np.ndarray]:
        """The C solve of the box QP as :func:`~recoilctl.design.mpc.dual_box_qp.
        solve_dual_box_qp` takes it (``hinv`` square), and, when ``repeats`` > 0, the times
        [ns] of that many solves from the same start."""
        def real(v: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(v, dtype=self.dtype)
        h = real(packed(hinv) if self.layout == "packed" else hinv)
        us, lo_b, up_b = real(ustar), real(lb), real(ub)
        warm = upper is not None and lower is not None
        up = np.ascontiguousarray(upper if warm else np.zeros(self.nv), dtype=np.uint8)
        lo = np.ascontiguousarray(lower if warm else np.zeros(self.nv), dtype=np.uint8)
        u, lam = np.zeros(self.nv, self.dtype), np.zeros(self.nv, self.dtype)
        counts = np.zeros(2, dtype=np.uint64)
        ns = np.zeros(max(repeats, 1))

        def ptr(a: np.ndarray, kind: type) -> object:
            return a.ctypes.data_as(ctypes.POINTER(kind))
        rt = self._real
        call = [ptr(h, rt), ptr(us, rt), ptr(lo_b, rt), ptr(up_b, rt), ptr(up, ctypes.c_ubyte),
                ptr(lo, ctypes.c_ubyte), int(warm), int(max_iter), ptr(u, rt), ptr(lam, rt),
                ptr(counts, ctypes.c_ulong)]
        if repeats > 0:
            ok = self.dll.dqp_solve_timed(*call, repeats, ptr(ns, ctypes.c_double))
        else:
            ok = self.dll.dqp_solve(*call)
        result = DualBoxQPResult(u.astype(float) if ok else None, int(counts[0]),
                                 up.astype(bool), lo.astype(bool), lam.astype(float),
                                 int(counts[1]))
        return result, ns
