"""What every generated C module shares: its value, the header's comment and declarations,
number formatting (that of the gain headers, :mod:`recoilctl.design.export.c_header`) and the
few C helpers the laws need.

A module ``<name>.{h,c}`` with prefix ``p`` declares (the contract of ``recoilctl codegen``)::

    typedef double p_real;                      /* float with --float32 */
    typedef struct { ... } p_state;             /* every internal state, caller-owned */
    void p_init(p_state *s);
    int  p_step(p_state *s, const p_real x[P_NX], p_real t_since_trigger_or_negative,
                p_real u[P_NU]);                 /* 0: the law / QP, 1: the fallback */
    void p_get_internal(const p_state *s, p_real z[]);  /* the design's internal state */
    void p_set_internal(p_state *s, const p_real z[]);
    void p_stats(const p_state *s, unsigned long out[P_N_STATS]);
    unsigned long p_state_size(void);            /* sizeof(p_state) */

No function allocates memory; the only library calls are ``sqrt`` and ``fabs`` (``sqrtf``,
``fabsf`` in single precision); every loop has a bound fixed at generation time.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.base.io import write_atomic
from recoilctl.ocp.plants.model import PlantModel

PRECISIONS = {"float64": "double", "float32": "float"}
"""Element type of each precision."""
STATS_CLOSED_FORM = ("steps",)
"""What :c:func:`p_stats` reports for a closed-form law."""


def _export() -> Any:
    """The gain headers' module (imported late: :mod:`recoilctl.design.export` imports the
    registry, which imports the kinds and so this module)."""
    from recoilctl.design.export import c_header
    return c_header


def _c_comment(text: str) -> str:
    return _export()._c_comment(text)


def c_identifier(name: str) -> str:
    """``name`` as a C identifier, as the gain headers make it."""
    return _export().c_identifier(name)


class CodegenError(ValueError):
    """A design cannot be generated as C with these settings."""


@dataclass(frozen=True)
class GeneratedCode:
    """One generated C99 module: its header and source texts and what a caller needs to know.

    Parameters
    ----------
    name : str
        File stem (``<name>.h``, ``<name>.c``).
    prefix : str
        Prefix of every C identifier (``<prefix>_step``); macros upper-cased.
    kind : str
        The design's kind.
    precision : str
        ``"float64"`` or ``"float32"``.
    header, source : str
        The texts.
    stats : tuple of str
        Names of the counters :c:func:`<prefix>_stats` reports, in order.
    max_iterations : int
        Worst-case iterations of one step (0 for a closed-form law).
    meta : Mapping
        Kind-specific facts (an MPC's shot window) as plain data.
    """

    name: str
    prefix: str
    kind: str
    precision: str
    header: str
    source: str
    stats: tuple[str, ...] = STATS_CLOSED_FORM
    max_iterations: int = 0
    meta: Mapping[str, Any] = field(default_factory=dict)

    @property
    def ctype(self) -> str:
        """``"double"`` or ``"float"``."""
        return PRECISIONS[self.precision]

    def write(self, directory: str | Path) -> dict[str, Path]:
        """Write ``<name>.h`` and ``<name>.c`` atomically into ``directory`` (created)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        return {"h": write_atomic(directory / f"{self.name}.h", self.header),
                "c": write_atomic(directory / f"{self.name}.c", self.source)}


def check_inputs(controller: Controller, design: type, *, generator: str, name: str,
                 prefix: str, precision: str) -> None:
    """Refuse a controller of another class than ``design`` (the class ``generator`` writes),
    and a file stem, prefix or precision the module cannot be written with."""
    check_names(name, prefix, precision)
    if not isinstance(controller, design):
        article = "an" if design.__name__[0] in "AEIOU" else "a"
        raise CodegenError(f"the {generator} generator takes {article} {design.__name__}, not "
                           f"{type(controller).__name__}")


def check_names(name: str, prefix: str, precision: str) -> None:
    """Refuse a file stem, prefix or precision the module cannot be written with."""
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*", name):
        raise CodegenError(f"name must be a plain file stem (got {name!r})")
    if not _export()._C_IDENTIFIER.fullmatch(prefix):
        raise CodegenError(f"prefix must be a C identifier (got {prefix!r})")
    if precision not in PRECISIONS:
        raise CodegenError(f"precision must be one of {', '.join(PRECISIONS)} "
                           f"(got {precision!r})")


class Emitter:
    """Numbers, arrays and names of one module, formatted as the gain headers format them."""

    def __init__(self, prefix: str, precision: str):
        self.prefix = prefix
        self.ctype = PRECISIONS[precision]
        self.real = f"{prefix}_real"
        self._w = _export()._CWriter(prefix, self.ctype)

    def macro(self, base: str) -> str:
        """``<PREFIX>_<BASE>``."""
        return f"{self.prefix}_{base}".upper()

    def num(self, value: float) -> str:
        """A real literal (``f`` suffix in single precision)."""
        if not np.isfinite(value):
            raise CodegenError(f"C code: a non-finite number {value!r} in the design")
        return self._w.number(float(value), self.ctype)

    def array(self, values: Any) -> str:
        """A (nested) initializer of reals."""
        arr = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise CodegenError("C code: non-finite numbers in the design's data")
        return self._w.array(arr.tolist(), self.ctype)

    def table(self, ident: str, values: Any, comment: str = "") -> str:
        """``static const <real> ident[..] = {...};`` with its comment."""
        arr = np.asarray(values, dtype=float)
        dims = "".join(f"[{n}]" for n in arr.shape)
        head = f"/* {_c_comment(comment)} */\n" if comment else ""
        return f"{head}static const {self.real} {ident}{dims} = {self.array(arr)};"

    def ints(self, ident: str, values: Sequence[int], ctype: str, comment: str = "") -> str:
        """``static const <ctype> ident[n] = {...};``."""
        head = f"/* {_c_comment(comment)} */\n" if comment else ""
        body = ", ".join(str(int(v)) for v in values)
        return f"{head}static const {ctype} {ident}[{len(values)}] = {{{body}}};"


def signal_lines(title: str, signals: Sequence[Any]) -> list[str]:
    """`` * title:`` and one line per signal: index, name [unit], description."""
    if not signals:
        return [f" * {title}: none"]
    return [f" * {title}:"] + [f" *   [{i}] {_c_comment(s.name)} [{_c_comment(s.unit)}]: "
                               f"{_c_comment(s.description)}" for i, s in enumerate(signals)]


def comment_block(controller: Controller, model: PlantModel, *, study_params: Mapping[str, Any],
                  title: str, body: Sequence[str]) -> str:
    """The header's opening comment: what the module is, its signals with units, the gains
    and the study's parameters (as the gain tables record them)."""
    from recoilctl.design.export.gain_document import document, flatten

    table = controller.gain_table()
    doc = document(table, study_params)
    study: list[tuple[str, Any]] = []
    flatten("study", doc["study"], study)
    op = doc["operating_point"]
    lines = [f"/* {_c_comment(title)}", f" * Generated by {doc['generator']} from a "
             f"{_c_comment(json.dumps(table.kind))} design at {table.rate_hz!r} Hz for the "
             f"{_c_comment(model.name)} plant.", " *"]
    lines += [f" * {_c_comment(line)}" if line else " *" for line in body]
    lines += [" *"] + signal_lines("x (measured states, in this order)", model.states)
    lines += signal_lines("u (commands, clipped to the actuator limits)", model.controls)
    lines += signal_lines("internal state (p_get_internal)", controller.internal_states)
    lines += [" *", f" * actuator limits: u_min = {json.dumps(np.asarray(model.u_min).tolist())}"
              f", u_max = {json.dumps(np.asarray(model.u_max).tolist())}",
              f" * operating point: {_c_comment(json.dumps(op.get('x')))}",
              f" *   trim command: {_c_comment(json.dumps(op.get('u')))}"]
    scalars = [g for g in table.gains][:64]
    if scalars:
        lines += [" * gains (the gain table's, first 64):"]
        lines += [f" *   {_c_comment(g.name)} = {g.value!r} [{_c_comment(g.unit)}]: "
                  f"{_c_comment(g.multiplies)}" for g in scalars]
    lines += [f" * {_c_comment(k)} = {_c_comment(json.dumps(v))}" for k, v in study]
    lines.append(" */")
    return "\n".join(lines)


def header_text(em: Emitter, *, name: str, comment: str, nx: int, nu: int, nz: int,
                rate_hz: float, state_fields: Sequence[str], stats: Sequence[str],
                macros: Sequence[tuple[str, str, str]] = ()) -> str:
    """The module's ``.h``: include guard, sizes, the real type, the state struct and the
    public functions (module docstring)."""
    p, P = em.prefix, em.prefix.upper()
    guard = f"RECOILCTL_CODE_{c_identifier(name).upper()}_H"
    lines = [comment, f"#ifndef {guard}", f"#define {guard}", "",
             f"#define {P}_NX {nx}", f"#define {P}_NU {nu}",
             "/* number of internal states (p_get_internal / p_set_internal) */",
             f"#define {P}_NZ {nz}", f"#define {P}_SAMPLE_RATE_HZ {em.num(rate_hz)}",
             f"#define {P}_N_STATS {len(stats)}"]
    for macro, value, doc in macros:
        lines += [f"/* {_c_comment(doc)} */", f"#define {P}_{macro} {value}"]
    lines += ["", f"typedef {em.ctype} {p}_real;", "",
              "/* Everything the controller remembers between samples; owned by the caller. */",
              "typedef struct {"]
    lines += [f"    {f}" for f in state_fields]
    lines += [f"}} {p}_state;", "",
              "/* Start (or restart) the controller: internal state at its initial value. */",
              f"void {p}_init({p}_state *s);",
              "/* One sample: the command u [control units, see above] from the measured state",
              " * x; t_since_trigger_or_negative [s] as documented above. Returns 0, or 1 when",
              " * the step fell back to its safe law. */",
              f"int {p}_step({p}_state *s, const {p}_real x[{P}_NX],",
              f"    {p}_real t_since_trigger_or_negative, {p}_real u[{P}_NU]);",
              f"/* The internal state z ({P}_NZ values, names above). */",
              f"void {p}_get_internal(const {p}_state *s, {p}_real *z);",
              f"void {p}_set_internal({p}_state *s, const {p}_real *z);",
              f"/* Counters since p_init: {', '.join(stats)}. */",
              f"void {p}_stats(const {p}_state *s, unsigned long out[{P}_N_STATS]);",
              f"/* sizeof({p}_state) [bytes]. */",
              f"unsigned long {p}_state_size(void);", "", f"#endif /* {guard} */", ""]
    return "\n".join(lines)


def common_functions(em: Emitter, *, nz: int, stats: Sequence[str]) -> str:
    """``p_get_internal``, ``p_set_internal``, ``p_stats``, ``p_state_size``; the struct
    holds ``z`` and the counters named in ``stats``."""
    p = em.prefix
    z_loop = "    int i;\n    for (i = 0; i < {n}; ++i) {body}\n".format
    get = z_loop(n=nz, body="z[i] = s->z[i];") if nz else "    (void)s;\n    (void)z;\n"
    put = z_loop(n=nz, body="s->z[i] = z[i];") if nz else "    (void)s;\n    (void)z;\n"
    counts = "".join(f"    out[{i}] = s->{name};\n" for i, name in enumerate(stats))
    return (f"void {p}_get_internal(const {p}_state *s, {p}_real *z)\n{{\n{get}}}\n\n"
            f"void {p}_set_internal({p}_state *s, const {p}_real *z)\n{{\n{put}}}\n\n"
            f"void {p}_stats(const {p}_state *s, unsigned long out[{p.upper()}_N_STATS])\n"
            f"{{\n{counts}}}\n\n"
            f"unsigned long {p}_state_size(void)\n{{\n    return (unsigned long)sizeof({p}_state);"
            f"\n}}\n")


def feedback_source(em: Emitter, *, name: str, tables: Sequence[str], body: Sequence[str],
                    nz: int, helpers: Sequence[str] = ()) -> str:
    """The ``.c`` text of a feedback law's module (PID, PD, state feedback): its ``tables``
    (actuator limits, gains), the clip helper and ``helpers``, ``init`` zeroing the internal
    state ``z`` and the step counter, ``step`` with ``body``, and :func:`common_functions`."""
    p, r = em.prefix, em.real
    return "\n".join([
        f"/* {name}.c: see {name}.h. */", f'#include "{name}.h"', "", *tables, "",
        clip_function(em), *helpers,
        f"void {p}_init({p}_state *s)\n{{\n    int i;\n    for (i = 0; i < {max(nz, 1)}; ++i) "
        f"s->z[i] = 0;\n    s->steps = 0;\n}}\n",
        f"int {p}_step({p}_state *s, const {r} x[{p.upper()}_NX], "
        f"{r} t_since_trigger_or_negative,\n    {r} u[{p.upper()}_NU])\n{{",
        *body, "}", "", common_functions(em, nz=nz, stats=("steps",))])


def clip_function(em: Emitter) -> str:
    """``p_clip(v, lo, hi)``: ``numpy.clip`` of one value."""
    r = em.real
    return (f"static {r} {em.prefix}_clip({r} v, {r} lo, {r} hi)\n{{\n"
            f"    return v < lo ? lo : (v > hi ? hi : v);\n}}\n")


def limits(em: Emitter, model: PlantModel) -> str:
    """The actuator limits as ``U_MIN``, ``U_MAX`` tables."""
    return "\n".join([em.table("U_MIN", model.u_min, "actuator limits [control units]"),
                      em.table("U_MAX", model.u_max)])


def sincos_function(em: Emitter) -> str:
    """``p_sincos(a, &s, &c)``: sine and cosine without libm.

    Reduction to :math:`|r| \\le \\pi/4` by the nearest multiple of :math:`\\pi/2` (the
    constant split in two, Cody & Waite), then the Taylor series to :math:`r^{17}`
    (:math:`r^{18}`), whose truncation error is below :math:`10^{-19}`: the angles' full
    double precision for :math:`|a| < 10^6` rad.
    """
    r = em.real
    n = em.num
    sin_terms = [(-1) ** k / float(np.prod(np.arange(1, 2 * k + 2))) for k in range(9)]
    cos_terms = [(-1) ** k / float(np.prod(np.arange(1, 2 * k + 1))) for k in range(10)]

    def horner(coefs: list[float]) -> str:
        out = n(coefs[-1])
        for c in reversed(coefs[:-1]):
            out = f"({n(c)} + r2 * {out})"
        return out
    return (f"static void {em.prefix}_sincos({r} a, {r} *s_out, {r} *c_out)\n{{\n"
            f"    if (!(a > -1.0e9 && a < 1.0e9)) {{  /* not an angle: NaN or 0 out */\n"
            f"        *s_out = a - a;\n        *c_out = a - a;\n        return;\n    }}\n"
            f"    {{\n"
            f"    const double k = (double)(long)(a * 0.63661977236758134 + "
            f"(a < 0 ? -0.5 : 0.5));\n"
            f"    const double rr = ((double)a - k * 1.57079632673412561417e+00)"
            f" - k * 6.07710050650619224932e-11;\n"
            f"    const {r} r = ({r})rr;\n"
            f"    const {r} r2 = r * r;\n"
            f"    const {r} s = r * {horner(sin_terms)};\n"
            f"    const {r} c = {horner(cos_terms)};\n"
            f"    const long q = ((long)k % 4 + 4) % 4;\n"
            f"    *s_out = q == 0 ? s : (q == 1 ? c : (q == 2 ? -s : -c));\n"
            f"    *c_out = q == 0 ? c : (q == 1 ? -s : (q == 2 ? -c : s));\n    }}\n}}\n")


def allclose_expr(em: Emitter, a: str, b: str) -> str:
    """C condition for ``numpy.allclose``'s element test ``|a - b| <= 1e-8 + 1e-5 |b|``
    (without fabs, so that the closed-form laws need no libm)."""
    d = f"({a} - {b})"
    mag = f"({b} < 0 ? -({b}) : ({b}))"
    return (f"(({d} < 0 ? -{d} : {d}) <= {em.num(1e-8)} + {em.num(1e-5)} * {mag})")
