"""The C linear algebra of the MPC module (:mod:`recoilctl.design.mpc.mpc_c`): packed
Cholesky factorisation and solves, and the box QP by the two methods of
:mod:`recoilctl.design.mpc.box_qp`: the primal-dual active-set method (Hintermüller, Ito &
Kunisch), and the primal active-set method (Nocedal & Wright, Alg. 16.3), which cannot cycle,
for when the first has not converged. Each iteration of either is the QP with a set of bounds
held, solved in the active space.

Matrices are packed by rows of their lower triangle, :math:`(i, j)` with :math:`i \\ge j` at
:math:`i (i + 1) / 2 + j`. In the rank layout the box QP reads
:math:`H^{-1} = H_0^{-1} - W W^T` with the step's :math:`W^T` (``ws.wt``, ``ws.nw`` rows) in
the workspace (:mod:`recoilctl.design.mpc.low_rank`); in the dense layout the phase's own
:math:`H^{-1}`.
"""

from __future__ import annotations

from recoilctl.design.codegen.cwrite import Emitter


def cholesky_functions(em: Emitter) -> str:
    """``PACKED_AT``, ``<p>_cholesky`` (in place; 0 at a non-positive pivot) and the two
    triangular solves ``<p>_forward`` (:math:`L y = r`) and ``<p>_backward``
    (:math:`L^T y = r`), in place."""
    p, r = em.prefix, em.real
    return f"""/* Entry (i, j) of a symmetric matrix packed by rows of its lower triangle. */
#define PACKED_AT(h, i, j) ((i) >= (j) ? (h)[(i) * ((i) + 1) / 2 + (j)] \\
                                       : (h)[(j) * ((j) + 1) / 2 + (i)])

/* The packed lower triangle c of an n x n matrix -> its Cholesky factor L, in place.
 * Returns 0 at a non-positive pivot. */
static int {p}_cholesky({r} *c, int n)
{{
    int a, b, j;
    for (a = 0; a < n; ++a) {{
        {r} d = c[a * (a + 1) / 2 + a];
        for (b = 0; b < a; ++b) d -= c[a * (a + 1) / 2 + b] * c[a * (a + 1) / 2 + b];
        if (!(d > 0)) return 0;
        d = {p.upper()}_SQRT(d);
        c[a * (a + 1) / 2 + a] = d;
        for (j = a + 1; j < n; ++j) {{
            {r} v = c[j * (j + 1) / 2 + a];
            for (b = 0; b < a; ++b) v -= c[j * (j + 1) / 2 + b] * c[a * (a + 1) / 2 + b];
            c[j * (j + 1) / 2 + a] = v / d;
        }}
    }}
    return 1;
}}

/* L y = r, in place in r. */
static void {p}_forward(const {r} *c, int n, {r} *y)
{{
    int a, b;
    for (a = 0; a < n; ++a) {{
        {r} v = y[a];
        for (b = 0; b < a; ++b) v -= c[a * (a + 1) / 2 + b] * y[b];
        y[a] = v / c[a * (a + 1) / 2 + a];
    }}
}}

/* L^T y = r, in place in r. */
static void {p}_backward(const {r} *c, int n, {r} *y)
{{
    int a, b;
    for (a = n - 1; a >= 0; --a) {{
        {r} v = y[a];
        for (b = a + 1; b < n; ++b) v -= c[b * (b + 1) / 2 + a] * y[b];
        y[a] = v / c[a * (a + 1) / 2 + a];
    }}
}}
"""


def box_qp_function(em: Emitter, nv: int, *, rank: bool) -> str:
    """``<p>_box_qp``: the box QP from a guess of the active bounds (module docstring)."""
    p, r = em.prefix, em.real
    entry = "PACKED_AT(hinv, i, j)"
    helper = ""
    if rank:
        entry = f"(PACKED_AT(hinv, i, j) - {p}_wdot((i), (j)))"
        helper = f"""/* (W W^T)(i, j) of the step's rank update. */
static {r} {p}_wdot(int i, int j)
{{
    int t;
    {r} v = 0;
    for (t = 0; t < ws.nw; ++t) v += ws.wt[t][i] * ws.wt[t][j];
    return v;
}}

"""
    correction = f"""            for (t = 0; t < ws.nw; ++t) {{
                {r} c = 0;
                for (a = 0; a < na; ++a) c += ws.wt[t][ws.idx[a]] * ws.rhs[a];
                for (i = 0; i < {nv}; ++i) ws.u[i] += ws.wt[t][i] * c;
            }}
""" if rank else ""
    declare = "int i, a, t, na = 0;" if rank else "int i, a, na = 0;"
    return f"""{helper}/* (H^-1)(i, j) of the step's phase. */
#define HINV_ENTRY(i, j) {entry}

/* The QP min 1/2 U'HU + q'U with the bounds (upper, lower) held, U* = -H^-1 q given: the
 * minimiser in ws.u and the bounds' multipliers in ws.lam (H U + q + lambda = 0). Returns 0
 * on a non-positive pivot. */
static int {p}_held(const {r} *hinv, const {r} *ustar, const unsigned char *upper,
                    const unsigned char *lower)
{{
    {declare}
    for (i = 0; i < {nv}; ++i) {{
        ws.u[i] = ustar[i];
        ws.lam[i] = 0;
        if (upper[i] || lower[i]) ws.idx[na++] = i;
    }}
    if (na == 0) return 1;
    /* (H^-1)_AA mu = U*_A - b_A by Cholesky (packed lower triangle). */
    for (a = 0; a < na; ++a) {{
        const int ia = ws.idx[a];
        int b;
        ws.rhs[a] = ustar[ia] - (upper[ia] ? UB[ia] : LB[ia]);
        for (b = 0; b <= a; ++b) ws.chol[a * (a + 1) / 2 + b] = HINV_ENTRY(ia, ws.idx[b]);
    }}
    if (!{p}_cholesky(ws.chol, na)) return 0;
    {p}_forward(ws.chol, na, ws.rhs);
    {p}_backward(ws.chol, na, ws.rhs);
    /* U = U* - (H^-1)_:A mu, U_A = b_A, lambda_A = mu. */
    for (i = 0; i < {nv}; ++i) {{
        {r} v = 0;
        for (a = 0; a < na; ++a) v += PACKED_AT(hinv, i, ws.idx[a]) * ws.rhs[a];
        ws.u[i] = ustar[i] - v;
    }}
{correction}    for (a = 0; a < na; ++a) {{
        const int ia = ws.idx[a];
        ws.u[ia] = upper[ia] ? UB[ia] : LB[ia];
        ws.lam[ia] = ws.rhs[a];
    }}
    return 1;
}}

/* Box QP min 1/2 U'HU + q'U, lb <= U <= ub, from the guess (upper, lower) of active bounds
 * by the primal-dual active-set method. Returns 1 with the minimiser in ws.u and the final
 * active set in (upper, lower), or 0 after max_iter iterations (or a non-positive pivot). */
static int {p}_box_qp(const {r} *hinv, const {r} *ustar, unsigned char *upper,
                      unsigned char *lower, int max_iter, unsigned long *iterations)
{{
    int it, i;
    for (it = 1; it <= max_iter; ++it) {{
        int same = 1;
        if (!{p}_held(hinv, ustar, upper, lower)) {{
            *iterations = (unsigned long)it;
            return 0;
        }}
        for (i = 0; i < {nv}; ++i) {{
            const unsigned char up = ws.lam[i] + (ws.u[i] - UB[i]) > 0;
            const unsigned char lo = ws.lam[i] + (ws.u[i] - LB[i]) < 0;
            if (up != upper[i] || lo != lower[i]) same = 0;
            ws.up[i] = up;
            ws.lo[i] = lo;
        }}
        if (same) {{
            *iterations = (unsigned long)it;
            return 1;
        }}
        for (i = 0; i < {nv}; ++i) {{
            upper[i] = ws.up[i];
            lower[i] = ws.lo[i];
        }}
    }}
    *iterations = (unsigned long)max_iter;
    return 0;
}}

/* The same box QP by the primal active-set method from the projection of ws.u onto the box:
 * each iteration moves from the feasible ws.x toward the minimiser with the held bounds
 * until a bound blocks it (then held too); at that minimiser it frees the held bound whose
 * multiplier has the wrong sign the most, or stops. Returns 1 with the minimiser in ws.u
 * and the active set in (upper, lower), or 0 after max_iter iterations. */
static int {p}_primal_qp(const {r} *hinv, const {r} *ustar, unsigned char *upper,
                         unsigned char *lower, int max_iter, unsigned long *iterations)
{{
    int it, i;
    for (i = 0; i < {nv}; ++i) {{
        ws.x[i] = ws.u[i] > UB[i] ? UB[i] : ws.u[i] < LB[i] ? LB[i] : ws.u[i];
        upper[i] = ws.x[i] >= UB[i];
        lower[i] = !upper[i] && ws.x[i] <= LB[i];
    }}
    for (it = 1; it <= max_iter; ++it) {{
        {r} alpha = 1, most = 0;
        int block = -1, worst = -1;
        if (!{p}_held(hinv, ustar, upper, lower)) break;
        for (i = 0; i < {nv}; ++i) {{
            const {r} d = ws.u[i] - ws.x[i];
            if (upper[i] || lower[i]) continue;
            if (ws.u[i] > UB[i] && (UB[i] - ws.x[i]) < alpha * d) {{
                alpha = (UB[i] - ws.x[i]) / d;
                block = i;
            }} else if (ws.u[i] < LB[i] && (LB[i] - ws.x[i]) > alpha * d) {{
                alpha = (LB[i] - ws.x[i]) / d;
                block = i;
            }}
        }}
        for (i = 0; i < {nv}; ++i) ws.x[i] += alpha * (ws.u[i] - ws.x[i]);
        if (block >= 0) {{
            upper[block] = ws.u[block] > UB[block];
            lower[block] = !upper[block];
            ws.x[block] = upper[block] ? UB[block] : LB[block];
            continue;
        }}
        /* ws.x = ws.u: the minimiser with these bounds held; lambda >= 0 at an upper bound,
         * <= 0 at a lower one */
        for (i = 0; i < {nv}; ++i) {{
            const {r} wrong = upper[i] ? -ws.lam[i] : lower[i] ? ws.lam[i] : 0;
            if (wrong > most) {{
                most = wrong;
                worst = i;
            }}
        }}
        if (worst < 0) {{
            *iterations = (unsigned long)it;
            return 1;
        }}
        upper[worst] = lower[worst] = 0;
    }}
    *iterations = (unsigned long)(it > max_iter ? max_iter : it);
    return 0;
}}
"""
