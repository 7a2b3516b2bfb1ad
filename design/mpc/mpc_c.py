"""C for the preview MPC (:mod:`recoilctl.design.mpc.mpc_design`): the per-phase condensed QPs as
``static const`` data, the shot's phase table, the dense active-set solve, the LQR fallback.

A step does what :meth:`recoilctl.design.mpc.mpc_controller.MPCController.step` does:

1. the phase from the time relative to the trigger (below);
2. the phase's unconstrained minimiser :math:`U^\\star = M s + m`,
   :math:`s = (x - x^*, (u_{k-1} - u^*) / s_u)`; if it is inside the box
   (:math:`10^{-9}` slack) its first move is the command;
3. else the box QP by the primal-dual active-set method of :mod:`recoilctl.design.mpc.box_qp`
   (Hintermüller, Ito & Kunisch), warm-started from the previous sample's active set moved one
   sample on and, if that has not converged after ``MAX_ITERATIONS`` iterations (the method
   can cycle), once more from :math:`U^\\star`'s violated bounds, each iteration solved in the
   active space (:mod:`recoilctl.design.mpc.mpc_c_linalg`);
4. when neither start has converged, the primal active-set method, which cannot cycle, from
   the projection of the last iterate, up to ``PRIMAL_ITERATIONS`` = :math:`4 n_v`
   iterations (as :mod:`recoilctl.design.mpc.box_qp` does);
5. when that is capped too (or a pivot is not positive), the LQR fallback
   :math:`u = \\mathrm{clip}(u^* - K (x - x^*))`, counted in ``fallbacks``.

Where Python would hand a capped solve to OSQP, the C module applies the fallback at once:
the two agree whenever the caps are not reached.

**Layouts.** ``dense`` stores every phase's law :math:`(M_p, m_p)` and packed
:math:`H_p^{-1}`: :math:`n_v n_s + n_v + n_v (n_v + 1) / 2` reals a phase. ``rank`` stores
the no-shot phase's and, per phase, only its offset :math:`m_p` and which shot terms it has
(:mod:`recoilctl.design.mpc.low_rank`): a step factors its :math:`r_p \\times r_p` update
:math:`S_p` and, when the box QP runs, forms :math:`W^T = L_p^{-1} V_p^T`, so the memory
shrinks by about the number of phases and the step grows by :math:`O(r_p^2 n_v)`. The
default is ``rank`` up to :data:`RANK_LAYOUT_MAX` terms a phase (the station-keeping MPC has
6 on the default study; the aim-hold tuning's long aim window makes ~50, where ``dense``
is faster); ``recoilctl bench codegen`` measures both.

**The time input.** The module carries the phases of *one* commanded shot, the trigger
``SHOT_DELAY_S`` after a sample instant; ``t_since_trigger_or_negative`` is :math:`t - t_f`
for the trigger :math:`t_f` whose window holds the sample, i.e.
:math:`-\\mathrm{LOOKAHEAD\\_S} \\le t - t_f \\le \\mathrm{HOLD\\_S}` (negative: the trigger is
still ahead, by minus that much), and ``NO_SHOT`` (or any value outside the window) when no
trigger is that close. The phase is the sample offset
:math:`p = \\mathrm{round}(-(t - t_f + \\mathrm{SHOT\\_DELAY\\_S})\\,f_s)`, exactly the Python
controller's. Bursts work shot by shot as long as no two windows overlap (triggers at least
``LOOKAHEAD_S + HOLD_S`` plus one sample apart); a design whose shots share a horizon is
refused.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from recoilctl.design.codegen.cwrite import (CodegenError, Emitter, GeneratedCode, check_inputs,
                                             clip_function, comment_block, common_functions,
                                             header_text, limits)
from recoilctl.design.controller import Controller
from recoilctl.design.mpc.mpc_c_linalg import box_qp_function, cholesky_functions
from recoilctl.design.mpc.mpc_controller import _FEASIBILITY_TOL, MPCController, MPCSolverData
from recoilctl.design.mpc.low_rank import RankUpdates

NO_SHOT = -1.0e9
"""``t_since_trigger_or_negative`` that says no trigger is in view [s]."""
LAYOUTS = ("rank", "dense")
"""How a module holds its phases (module docstring)."""
RANK_LAYOUT_MAX = 16
"""The most shot terms a phase may have for the default layout to be ``rank``."""
STATS = ("steps", "qp_solves", "fallbacks", "iterations", "iterations_max", "phase")
"""Counters of an MPC module: steps, active-set solves, LQR fallbacks, iterations of the last
step and the most of any step, the last step's phase."""


def offsets(data: MPCSolverData) -> dict[int, int]:
    """Phase index of each sample offset ``p`` (commanded interval minus current sample)
    with the shot in view.

    Raises
    ------
    CodegenError
        When two shots share a horizon or the shots sit at different offsets into their
        sample intervals.
    """
    table: dict[int, int] = {}
    for index, key in enumerate(data.phase_keys):
        if not key:
            continue
        if len(key) > 1:
            raise CodegenError("two shots share the MPC's horizon; the C module previews one "
                               "shot at a time (space the triggers further apart)")
        (p, profile), = key
        if profile != 0:
            raise CodegenError("the shots are commanded at different times into their "
                               "samples; the C module holds one shot profile")
        table[p] = index
    return table


def _check(data: MPCSolverData, n_v: int, nu: int) -> tuple[np.ndarray, np.ndarray]:
    """The box (shared by every phase), after checking the controller is the dense kind."""
    for ph in data.phases:
        if not ph.dense or len(ph.rows):
            raise CodegenError("only the condensed MPC without state constraints has a C "
                               "generator (the others solve with OSQP)")
    lb, ub = data.phases[0].l_c[:n_v], data.phases[0].u_c[:n_v]
    if any(not (np.array_equal(ph.l_c[:n_v], lb) and np.array_equal(ph.u_c[:n_v], ub))
           for ph in data.phases):
        raise CodegenError("the MPC's phases have different input bounds")
    expected = np.concatenate([np.arange(nu, n_v), np.arange(n_v - nu, n_v)])
    if not np.array_equal(data.shift, expected):
        raise CodegenError("unexpected warm-start shift of the MPC")
    return lb, ub


def _packed(matrix: np.ndarray) -> np.ndarray:
    """A symmetric matrix packed by rows of its lower triangle (the upper one's values)."""
    rows, cols = np.tril_indices(matrix.shape[0])
    return matrix[cols, rows]


def layout_of(data: MPCSolverData) -> str:
    """The layout :func:`generate` writes by default: ``"rank"`` when the phases are rank
    updates of at most :data:`RANK_LAYOUT_MAX` terms, else ``"dense"``."""
    updates = data.rank_updates
    return "rank" if updates is not None and 0 < updates.rank <= RANK_LAYOUT_MAX else "dense"


def _dense_tables(em: Emitter, data: MPCSolverData) -> list[str]:
    law_m = np.stack([ph.law[0] for ph in data.phases])
    law_c = np.stack([ph.law[1] for ph in data.phases])
    hinv = np.stack([_packed(ph.hess_inv) for ph in data.phases])
    return [em.table("LAW_M", law_m, "per phase: unconstrained minimiser U* = M s + m, "
                     "s = (x - x*, (u_prev - u*) / s_u)"),
            em.table("LAW_C", law_c, "per phase: m"),
            em.table("HINV", hinv, "per phase: H^-1 packed by rows of its lower triangle")]


def _rank_tables(em: Emitter, updates: RankUpdates) -> list[str]:
    nph, width = len(updates.terms), updates.rank
    terms = np.zeros((nph, width), dtype=int)
    inverse = np.zeros((nph, width))
    for p, (idx, w) in enumerate(zip(updates.terms, updates.weights)):
        terms[p, :len(idx)] = idx
        inverse[p, :len(idx)] = 1.0 / w
    index = "unsigned char" if len(updates.rows) < 256 else "unsigned short"
    return [em.table("LAW_M0", updates.law, "the no-shot law U* = M0 s, s = (x - x*, "
                     "(u_prev - u*) / s_u)"),
            em.table("LAW_C", updates.offsets, "per phase: the offset m_p of its law"),
            em.table("HINV", _packed(updates.hess_inv), "the no-shot H0^-1 packed by rows of "
                     "its lower triangle"),
            em.table("BANK_V", updates.columns, "per shot term t: (H0^-1 g_t)' (V's columns)"),
            em.table("GRAM", _packed(updates.gram), "Z = G H0^-1 G' packed by rows of its "
                     "lower triangle"),
            em.table("FREE", updates.free, "per shot term: F = G M0 + E (its row of the law's "
                     "update)"),
            em.ints("N_TERMS", [len(t) for t in updates.terms], "unsigned char",
                    "per phase: its number of shot terms r_p"),
            em.ints("TERMS", terms.ravel(), index, f"per phase: its terms ({width} a phase, "
                    "unused ones 0)"),
            em.table("INV_WEIGHT", inverse, "per phase: 1 / P_t of its terms (S_p's diagonal "
                     "over Z)")]


def _rank_functions(em: Emitter, nv: int, ns: int, width: int) -> str:
    """The step's rank update: factor :math:`S_p`, correct :math:`U^\\star`, form :math:`W^T`."""
    p, r = em.prefix, em.real
    return f"""/* S_p = diag(1/P) + Z_TT factored into ws.schol; U* -= V_p S_p^-1 F_p s. Returns 0
 * when S_p has a non-positive pivot. */
static int {p}_update(int ph, int nt)
{{
    const {r} *inv = INV_WEIGHT[ph];
    int a, b, i, j;
    for (a = 0; a < nt; ++a) {{
        const int ta = TERMS[ph * {width} + a];
        for (b = 0; b <= a; ++b) ws.schol[a * (a + 1) / 2 + b] =
            PACKED_AT(GRAM, ta, TERMS[ph * {width} + b]);
        ws.schol[a * (a + 1) / 2 + a] += inv[a];
        {{
            {r} v = 0;
            for (j = 0; j < {ns}; ++j) v += FREE[ta][j] * ws.sv[j];
            ws.y[a] = v;
        }}
    }}
    if (!{p}_cholesky(ws.schol, nt)) return 0;
    {p}_forward(ws.schol, nt, ws.y);
    {p}_backward(ws.schol, nt, ws.y);
    for (a = 0; a < nt; ++a) {{
        const {r} *v = BANK_V[TERMS[ph * {width} + a]];
        for (i = 0; i < {nv}; ++i) ws.cand[i] -= v[i] * ws.y[a];
    }}
    return 1;
}}

/* W' = L^-1 V_p' (S_p = L L'), so that H_p^-1 = H0^-1 - W W'. */
static void {p}_columns(int ph, int nt)
{{
    int a, b, i;
    for (a = 0; a < nt; ++a) {{
        const {r} *v = BANK_V[TERMS[ph * {width} + a]];
        const {r} d = ws.schol[a * (a + 1) / 2 + a];
        for (i = 0; i < {nv}; ++i) {{
            {r} w = v[i];
            for (b = 0; b < a; ++b) w -= ws.schol[a * (a + 1) / 2 + b] * ws.wt[b][i];
            ws.wt[a][i] = w / d;
        }}
    }}
    ws.nw = nt;
}}
"""


def generate(controller: Controller, model: Any, *, name: str, prefix: str,
             precision: str = "float64", study_params: Mapping[str, Any],
             max_iterations: int | None = None, primal_iterations: int | None = None,
             layout: str | None = None) -> GeneratedCode:
    """The C module of an :class:`~recoilctl.design.mpc.mpc_controller.MPCController` (module
    docstring).

    Parameters
    ----------
    max_iterations : int, optional
        Cap of the primal-dual active-set iterations per start; default the controller's own.
    primal_iterations : int, optional
        Cap of the primal active-set iterations after them; default :math:`4 n_v`.
    layout : str, optional
        ``"rank"`` or ``"dense"`` (module docstring); default :func:`layout_of`.

    Raises
    ------
    CodegenError
        For another controller, an MPC with state constraints or the sparse formulation,
        shots that share a horizon or sit at different offsets into their samples, a layout
        the phases do not have, or bad names.
    """
    check_inputs(controller, MPCController, generator="mpc", name=name, prefix=prefix,
                 precision=precision)
    data = controller.solver_data()
    cap = data.active_set_iterations if max_iterations is None else int(max_iterations)
    if cap < 0:
        raise CodegenError(f"max_iterations must be >= 0 (got {max_iterations!r})")
    nv = data.phases[0].n_inputs
    primal = 4 * nv if primal_iterations is None else int(primal_iterations)
    if primal < 0:
        raise CodegenError(f"primal_iterations must be >= 0 (got {primal_iterations!r})")
    layout = layout_of(data) if layout is None else layout
    if layout not in LAYOUTS:
        raise CodegenError(f"layout must be one of {', '.join(LAYOUTS)} (got {layout!r})")
    em = Emitter(prefix, precision)
    p, P, r, n = prefix, prefix.upper(), em.real, em.num
    nx, nu = model.nx, model.nu
    ns, nph, horizon = nx + nu, len(data.phases), nv // nu
    lb, ub = _check(data, nv, nu)
    updates = data.rank_updates
    rank = layout == "rank"
    if rank and (updates is None or updates.rank == 0):
        raise CodegenError("the rank layout needs shots in view (an MPC without them has one "
                           "phase)")
    width = updates.rank if rank else 0
    table = offsets(data)
    delay = data.shot_delays[0] if table else 0.0
    dt = 1.0 / controller.rate_hz
    p_min, p_max = (min(table), max(table)) if table else (0, -1)
    lookahead, hold = (p_max * dt + delay, -p_min * dt - delay) if table else (0.0, 0.0)

    parts = [limits(em, model),
             em.table("X_TRIM", data.x_trim, "trim state x* [state units]"),
             em.table("U_TRIM", data.u_trim, "trim command u* [control units]"),
             em.table("SCALE_U", data.scale_u, "input scale s_u: the QP's inputs are "
                      "(u - u*) / s_u [control units]"),
             em.table("LB", lb, "the box on the scaled inputs U = (u_0 .. u_N-1)"),
             em.table("UB", ub),
             em.table("K_FB", data.fallback, "LQR fallback gain K [control unit / state "
                      "unit], u = clip(u* - K (x - x*), CMD_LO, CMD_HI)"),
             em.table("CMD_LO", data.u_lb, "the MPC's command bounds [control units]"),
             em.table("CMD_HI", data.u_ub)]
    if table:
        index = [table.get(k, 0) for k in range(p_min, p_max + 1)]
        parts.append(em.ints("PHASE_BY_OFFSET", index, "short",
                             f"phase of each sample offset p = {p_min} .. {p_max} (samples "
                             "from now to the trigger's interval)"))
    parts += _rank_tables(em, updates) if rank else _dense_tables(em, data)

    if table:
        phase_fn = (f"static int {p}_phase({r} t_rel)\n{{\n"
                    f"    const {r} v = -(t_rel + {P}_SHOT_DELAY_S) * {n(controller.rate_hz)};\n"
                    f"    long k;\n"
                    f"    if (!(v > {n(p_min - 0.5)} && v < {n(p_max + 0.5)})) return 0;\n"
                    f"    k = v < 0 ? -(long)(-v + {n(0.5)}) : (long)(v + {n(0.5)});\n"
                    f"    return PHASE_BY_OFFSET[k - ({p_min})];\n}}\n")
    else:
        phase_fn = (f"static int {p}_phase({r} t_rel)\n{{\n    (void)t_rel;\n"
                    "    return 0;  /* no shot previewed: one phase */\n}\n")
    sqrt = "sqrt" if precision == "float64" else "sqrtf"
    rank_ws = (f"    {r} schol[{width * (width + 1) // 2}];\n    {r} y[{width}];\n"
               f"    {r} wt[{width}][{nv}];\n    int nw;\n") if rank else ""
    workspace = (f"/* Workspace of the step (not reentrant: one step at a time). */\n"
                 f"static struct {{\n    {r} sv[{ns}];\n    {r} cand[{nv}];\n"
                 f"    {r} u[{nv}];\n    {r} lam[{nv}];\n    {r} rhs[{nv}];\n"
                 f"    {r} chol[{nv * (nv + 1) // 2}];\n    int idx[{nv}];\n"
                 f"    {r} x[{nv}];\n"
                 f"    unsigned char up[{nv}];\n    unsigned char lo[{nv}];\n{rank_ws}}} ws;\n")
    if rank:
        decl = f"    const int nt = N_TERMS[ph];\n    const {r} *hinv = HINV;\n"
        row = "LAW_M0[i][j]"
        update = f"    ws.nw = 0;\n    if (nt > 0 && !{p}_update(ph, nt)) fell = 1;\n"
        prepare = f"        if (nt > 0) {p}_columns(ph, nt);\n"
    else:
        decl = f"    const {r} *m = &LAW_M[ph][0][0];\n    const {r} *hinv = HINV[ph];\n"
        row, update, prepare = f"m[i * {ns} + j]", "", ""
    law = f"""{decl}    int i, j, inside = 1, fell = 0;
    {r} cmd[{nu}];
    for (i = 0; i < {nx}; ++i) ws.sv[i] = x[i] - X_TRIM[i];
    for (i = 0; i < {nu}; ++i) ws.sv[{nx} + i] = (s->z[i] - U_TRIM[i]) / SCALE_U[i];
    for (i = 0; i < {nv}; ++i) {{
        {r} v = 0;
        for (j = 0; j < {ns}; ++j) v += {row} * ws.sv[j];
        ws.cand[i] = v + LAW_C[ph][i];
    }}
{update}"""
    step = f"""int {p}_step({p}_state *s, const {r} x[{P}_NX], {r} t_since_trigger_or_negative,
    {r} u[{P}_NU])
{{
    const int ph = {p}_phase(t_since_trigger_or_negative);
{law}    for (i = 0; i < {nv}; ++i)
        if (!(ws.cand[i] >= LB[i] - {n(_FEASIBILITY_TOL)}
              && ws.cand[i] <= UB[i] + {n(_FEASIBILITY_TOL)})) inside = 0;
    s->steps += 1;
    s->phase = (unsigned long)ph;
    s->iterations = 0;
    if (fell) {{
        s->warm = 0;
    }} else if (inside) {{
        s->warm = 0;
        for (i = 0; i < {nu}; ++i) cmd[i] = U_TRIM[i] + SCALE_U[i] * ws.cand[i];
    }} else if ({P}_MAX_ITERATIONS > 0) {{
        int solved = 0;
        unsigned long more = 0;
{prepare}        if (s->warm) {{
            /* the previous active set, one sample on (the last sample's repeated) */
            for (i = 0; i < {nv - nu}; ++i) {{
                s->upper[i] = s->upper[i + {nu}];
                s->lower[i] = s->lower[i + {nu}];
            }}
            solved = {p}_box_qp(hinv, ws.cand, s->upper, s->lower, {P}_MAX_ITERATIONS,
                                &s->iterations);
        }}
        if (!solved) {{
            /* cold: the bounds U* violates (the method can cycle from a warm guess) */
            for (i = 0; i < {nv}; ++i) {{
                s->upper[i] = ws.cand[i] > UB[i];
                s->lower[i] = ws.cand[i] < LB[i];
            }}
            solved = {p}_box_qp(hinv, ws.cand, s->upper, s->lower, {P}_MAX_ITERATIONS,
                                &more);
            s->iterations += more;
        }}
        if (!solved) {{
            /* the primal method from the last iterate: it cannot cycle */
            solved = {p}_primal_qp(hinv, ws.cand, s->upper, s->lower, {P}_PRIMAL_ITERATIONS,
                                   &more);
            s->iterations += more;
        }}
        s->qp_solves += 1;
        if (solved) {{
            s->warm = 1;
            for (i = 0; i < {nu}; ++i) cmd[i] = U_TRIM[i] + SCALE_U[i] * ws.u[i];
        }} else {{
            s->warm = 0;
            fell = 1;
        }}
        if (s->iterations > s->iterations_max) s->iterations_max = s->iterations;
    }} else {{
        fell = 1;
    }}
    if (fell) {{
        s->fallbacks += 1;
        for (i = 0; i < {nu}; ++i) {{
            {r} v = 0;
            for (j = 0; j < {nx}; ++j) v += K_FB[i][j] * ws.sv[j];
            cmd[i] = {p}_clip(U_TRIM[i] - v, CMD_LO[i], CMD_HI[i]);
        }}
    }}
    for (i = 0; i < {nu}; ++i) {{
        s->z[i] = cmd[i];
        u[i] = {p}_clip(cmd[i], U_MIN[i], U_MAX[i]);
    }}
    return fell;
}}
"""
    init = (f"void {p}_init({p}_state *s)\n{{\n    int i;\n"
            f"    for (i = 0; i < {nu}; ++i) s->z[i] = U_TRIM[i];\n"
            f"    for (i = 0; i < {nv}; ++i) {{\n        s->upper[i] = 0;\n"
            f"        s->lower[i] = 0;\n    }}\n    s->warm = 0;\n"
            + "".join(f"    s->{c} = 0;\n" for c in STATS) + "}\n")
    flops = nv ** 3 // 6 + 2 * nv * nv + 4 * nv + (nv * nv * width // 2 if rank else 0)
    if rank:
        data_doc = [f"condensed QPs over N = {horizon} samples ({nv} scaled inputs), {nph} "
                    "phases, each",
                    f"the no-shot QP plus at most {width} rank-one shot terms (Woodbury: "
                    "H_p^-1 =",
                    "H0^-1 - V_p S_p^-1 V_p', U* = M0 s + m_p - V_p S_p^-1 F_p s, one bank of "
                    "terms",
                    "for every phase); a step picks the phase, factors its r_p x r_p S_p,"]
        update_doc = [f"The rank update costs < {width ** 3 // 6 + width * (nv + ns)} flops a "
                      f"step, and W = V_p L^-T < {nv * width * width // 2}",
                      "more when the box QP runs."]
    else:
        data_doc = [f"condensed QPs over N = {horizon} samples ({nv} scaled inputs), {nph} "
                    "phases,",
                    "each with its unconstrained law U* = M s + m and H^-1; a step picks the "
                    "phase,"]
        update_doc = []
    doc = ["Preview MPC with exact recoil preview (recoilctl.design.mpc.mpc_design), as C99: "
           "per-phase",
           *data_doc,
           "takes U*'s first move when U* is inside the input box, else solves the box QP by",
           "the primal-dual active-set method warm-started from the last sample's active set,",
           "then, should that cycle, by the primal active-set method, and applies the LQR",
           "fallback (counted) when neither has converged.",
           "",
           "t_since_trigger_or_negative [s]: t - t_trigger for the commanded trigger whose",
           f"window holds this sample, -LOOKAHEAD_S = {-lookahead!r} <= t - t_trigger <= "
           f"HOLD_S = {hold!r}",
           "(negative while the trigger is ahead); NO_SHOT (or any value outside the window)",
           "when no trigger is that close. The trigger is commanded SHOT_DELAY_S after a",
           "sample instant. Triggers closer than LOOKAHEAD_S + HOLD_S + one sample would",
           "share a horizon, which this module does not preview.",
           "",
           f"Worst case: 2 x MAX_ITERATIONS + PRIMAL_ITERATIONS = {2 * cap + primal} "
           "active-set",
           "iterations a step (warm start, then once cold, then the primal method), each one",
           f"Cholesky of at most {nv} x {nv} and two products (< {flops} flops), then the",
           f"fallback; the unconstrained step is one product of {nv} x {ns}.",
           *update_doc,
           "Memory: static const data only, a static workspace (not reentrant: one step at",
           "a time), the caller's state; no malloc; libm: sqrt."]
    comment = comment_block(controller, model, study_params=study_params,
                            title=f"{name}: preview MPC as C99", body=doc)
    fields = [f"{r} z[{nu}];  /* previous command u_(k-1) [control units] */",
              f"unsigned char upper[{nv}];  /* warm start: bounds active at the last QP */",
              f"unsigned char lower[{nv}];",
              "int warm;  /* whether upper/lower hold the last active set */",
              *(f"unsigned long {c};" for c in STATS)]
    macros = [("NO_SHOT", n(NO_SHOT), "t_since_trigger_or_negative when no trigger is in view"),
              ("LOOKAHEAD_S", n(lookahead), "how long before its trigger a shot comes into "
               "view [s]"),
              ("HOLD_S", n(hold), "how long after its trigger a shot stays in view [s]"),
              ("SHOT_DELAY_S", n(delay), "commanded trigger time after its sample instant [s]"),
              ("MAX_ITERATIONS", str(cap), "primal-dual active-set iterations per start (warm, "
               "then cold)"),
              ("PRIMAL_ITERATIONS", str(primal), "primal active-set iterations after them, "
               "before the fallback"),
              ("HORIZON", str(horizon), "prediction horizon [samples]"),
              ("N_PHASES", str(nph), "precomputed QPs"),
              ("SQRT", sqrt, "the one libm function used")]
    header = header_text(em, name=name, comment=comment, nx=nx, nu=nu, nz=nu,
                         rate_hz=controller.rate_hz, state_fields=fields, stats=STATS,
                         macros=macros)
    source = "\n".join([
        f"/* {name}.c: see {name}.h. */", f'#include "{name}.h"', "#include <math.h>", "",
        *parts, "", workspace, clip_function(em), phase_fn, cholesky_functions(em),
        *([_rank_functions(em, nv, ns, width)] if rank else []),
        box_qp_function(em, nv, rank=rank), init, step,
        common_functions(em, nz=nu, stats=STATS)])
    meta = {"p_min": p_min, "p_max": p_max, "shot_delay_s": delay, "lookahead_s": lookahead,
            "hold_s": hold, "no_shot": NO_SHOT, "phases": nph, "horizon": horizon,
            "inputs": nv, "previews": bool(table), "layout": layout, "rank": width,
            "terms": len(updates.rows) if rank else 0}
    return GeneratedCode(name=name, prefix=prefix, kind=controller.kind, precision=precision,
                         header=header, source=source, stats=STATS,
                         max_iterations=2 * cap + primal,
                         meta=meta)
