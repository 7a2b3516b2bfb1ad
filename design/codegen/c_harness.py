"""Generated C compiled by the system C compiler and driven from Python.

:func:`compile_shared` builds a module (with the strict flags of :data:`STRICT_FLAGS`) into a
shared library; :class:`CompiledController` calls it through :mod:`ctypes` as a
:class:`~recoilctl.design.controller.Controller` of the common interface, so the nonlinear
simulation, the metrics and the reports run the C code unchanged. :func:`replay_source` is a
C harness that steps a module through a recorded sequence of states, timed with the monotonic
clock (the benchmark) or as a program reading and writing binary files (the sanitizer run).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from recoilctl.design.codegen.cwrite import CodegenError, GeneratedCode
from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable
from recoilctl.base.native import compiler as system_compiler

STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")
"""What every generated module must compile cleanly with."""
SANITIZE_FLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g")
"""The sanitizer build (a program, not a library: the runtime must come first)."""


def compiler() -> str:
    """The C compiler (:func:`recoilctl.base.native.compiler`: ``$CC`` or ``gcc``).

    Raises
    ------
    CodegenError
        When there is none.
    """
    found = system_compiler()
    if found is None:
        raise CodegenError(f"no C compiler {os.environ.get('CC', 'gcc')!r} on PATH (set CC)")
    return found


def _run(cmd: list[str]) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise CodegenError(f"{' '.join(cmd[:1])} failed ({done.returncode}):\n"
                           f"{(done.stderr or done.stdout).strip()[:4000]}")


def compile_shared(code: GeneratedCode, directory: str | Path, *,
                   flags: Sequence[str] = STRICT_FLAGS, extra: Sequence[tuple[str, str]] = ()
                   ) -> Path:
    """Write ``code`` (and ``extra`` ``(file name, text)`` sources) into ``directory`` and
    build ``lib<name>.so`` from them.

    Raises
    ------
    CodegenError
        When the compiler fails (with its messages).
    """
    directory = Path(directory)
    files = code.write(directory)
    sources = [str(files["c"])]
    for fname, text in extra:
        (directory / fname).write_text(text, encoding="utf-8")
        sources.append(str(directory / fname))
    out = directory / f"lib{code.name}.so"
    _run([compiler(), *flags, "-fPIC", "-shared", "-o", str(out), *sources, "-lm"])
    return out


def compile_object(code: GeneratedCode, directory: str | Path, *,
                   flags: Sequence[str] = STRICT_FLAGS) -> Path:
    """The module alone as an object file (for ``size``)."""
    directory = Path(directory)
    files = code.write(directory)
    out = directory / f"{code.name}.o"
    _run([compiler(), *flags, "-c", "-o", str(out), str(files["c"])])
    return out


def static_memory(obj: str | Path) -> dict[str, int]:
    """``text``, ``data``, ``bss`` [bytes] of an object file, by ``size`` (Berkeley format).

    Raises
    ------
    CodegenError
        When ``size`` is missing or fails.
    """
    if shutil.which("size") is None:
        raise CodegenError("no 'size' program on PATH (binutils)")
    done = subprocess.run(["size", str(obj)], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise CodegenError(f"size failed: {done.stderr.strip()}")
    text, data, bss = (int(v) for v in done.stdout.splitlines()[1].split()[:3])
    return {"text": text, "data": data, "bss": bss, "total": text + data + bss}


def replay_source(code: GeneratedCode) -> str:
    """A C harness for ``code``: ``<prefix>_replay`` steps the module through ``n`` recorded
    states ``repeats`` times from :c:func:`init`, each step timed by ``CLOCK_MONOTONIC`` [ns];
    compiled with ``-DREPLAY_MAIN`` it is a program ``replay IN OUT`` that reads
    ``n, x[n][NX], t[n]`` and writes ``u[n][NU]`` (binary, the module's real type)."""
    p, P = code.prefix, code.prefix.upper()
    return f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{code.name}.h"

int {p}_replay(long n, const {p}_real *xs, const {p}_real *ts, long repeats,
               {p}_real *us, double *ns);

int {p}_replay(long n, const {p}_real *xs, const {p}_real *ts, long repeats,
               {p}_real *us, double *ns)
{{
    static {p}_state s;
    long r, k;
    for (r = 0; r < repeats; ++r) {{
        {p}_init(&s);
        for (k = 0; k < n; ++k) {{
            struct timespec a, b;
            clock_gettime(CLOCK_MONOTONIC, &a);
            {p}_step(&s, xs + k * {P}_NX, ts[k], us + k * {P}_NU);
            clock_gettime(CLOCK_MONOTONIC, &b);
            if (ns) ns[r * n + k] = (double)(b.tv_sec - a.tv_sec) * 1e9
                                    + (double)(b.tv_nsec - a.tv_nsec);
        }}
    }}
    return 0;
}}

#ifdef REPLAY_MAIN
int main(int argc, char **argv)
{{
    FILE *in, *out;
    long n;
    {p}_real *xs, *ts, *us;
    if (argc != 3 || !(in = fopen(argv[1], "rb"))) return 2;
    if (fread(&n, sizeof n, 1, in) != 1 || n < 1) return 2;
    xs = malloc(sizeof *xs * (size_t)n * {P}_NX);
    ts = malloc(sizeof *ts * (size_t)n);
    us = malloc(sizeof *us * (size_t)n * {P}_NU);
    if (!xs || !ts || !us) return 3;
    if (fread(xs, sizeof *xs, (size_t)n * {P}_NX, in) != (size_t)n * {P}_NX) return 2;
    if (fread(ts, sizeof *ts, (size_t)n, in) != (size_t)n) return 2;
    fclose(in);
    {p}_replay(n, xs, ts, 1, us, NULL);
    if (!(out = fopen(argv[2], "wb"))) return 2;
    fwrite(us, sizeof *us, (size_t)n * {P}_NU, out);
    fclose(out);
    free(xs);
    free(ts);
    free(us);
    return 0;
}}
#endif
"""


def run_sanitized(code: GeneratedCode, xs: np.ndarray, ts: np.ndarray, directory: str | Path
                  ) -> np.ndarray:
    """Build the replay program under :data:`SANITIZE_FLAGS` (and :data:`STRICT_FLAGS`), run
    it on ``xs`` ``(n, NX)`` and ``ts`` ``(n,)`` and return its commands ``(n, NU)``.

    Raises
    ------
    CodegenError
        When the build fails, or the program reports an error (a sanitizer's included).
    """
    directory = Path(directory)
    files = code.write(directory)
    harness = directory / f"{code.name}_replay.c"
    harness.write_text(replay_source(code), encoding="utf-8")
    exe = directory / f"{code.name}_replay"
    flags = [f for f in STRICT_FLAGS if f != "-O2"] + ["-O1", *SANITIZE_FLAGS]
    _run([compiler(), *flags, "-DREPLAY_MAIN", "-o", str(exe), str(files["c"]), str(harness),
          "-lm"])
    dtype = np.float64 if code.precision == "float64" else np.float32
    n = len(ts)
    with open(directory / "in.bin", "wb") as f:
        f.write(np.int64(n).tobytes())
        f.write(np.ascontiguousarray(xs, dtype=dtype).tobytes())
        f.write(np.ascontiguousarray(ts, dtype=dtype).tobytes())
    done = subprocess.run([str(exe), str(directory / "in.bin"), str(directory / "out.bin")],
                          capture_output=True, text=True, check=False,
                          env=dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0",
                                   UBSAN_OPTIONS="print_stacktrace=1"))
    if done.returncode != 0 or done.stderr.strip():
        raise CodegenError(f"sanitized replay failed ({done.returncode}):\n"
                           f"{done.stderr.strip()[:4000]}")
    return np.fromfile(directory / "out.bin", dtype=dtype).reshape(n, -1).astype(float)


def trigger_time(code: GeneratedCode, shots: Sequence[float], t: float, *, rate_hz: float
                 ) -> float:
    """``t_since_trigger_or_negative`` of the sample at ``t`` [s] for commanded triggers
    ``shots`` [s], as a flight controller computes it (:mod:`recoilctl.design.mpc.mpc_c`):
    ``t - t_f`` for the trigger in view, else ``NO_SHOT``.

    Raises
    ------
    CodegenError
        When two commanded shots are in view at once.
    """
    meta = code.meta
    if not meta.get("previews"):
        return float(meta.get("no_shot", -1.0e9))
    near = []
    for ts in shots:
        v = -((t - ts) + meta["shot_delay_s"]) * rate_hz
        if meta["p_min"] - 0.5 < v < meta["p_max"] + 0.5:
            near.append(t - ts)
    if len(near) > 1:
        raise CodegenError(f"two triggers in view at t = {t:.6g} s; the C module previews "
                           "one shot at a time")
    return near[0] if near else float(meta["no_shot"])


class Library:
    """A compiled module loaded by :mod:`ctypes`, with its functions typed."""

    def __init__(self, code: GeneratedCode, path: str | Path):
        self.code = code
        self.path = Path(path)
        self.dll = ctypes.CDLL(str(self.path))
        real = ctypes.c_double if code.precision == "float64" else ctypes.c_float
        self.real = real
        self.dtype = np.float64 if code.precision == "float64" else np.float32
        p = code.prefix
        preal = ctypes.POINTER(real)
        self.state_size = getattr(self.dll, f"{p}_state_size")
        self.state_size.restype = ctypes.c_ulong
        self.init = getattr(self.dll, f"{p}_init")
        self.init.argtypes = [ctypes.c_void_p]
        self.step = getattr(self.dll, f"{p}_step")
        self.step.argtypes = [ctypes.c_void_p, preal, real, preal]
        self.step.restype = ctypes.c_int
        self.get_internal = getattr(self.dll, f"{p}_get_internal")
        self.get_internal.argtypes = [ctypes.c_void_p, preal]
        self.set_internal = getattr(self.dll, f"{p}_set_internal")
        self.set_internal.argtypes = [ctypes.c_void_p, preal]
        self.stats = getattr(self.dll, f"{p}_stats")
        self.stats.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_ulong)]
        replay = getattr(self.dll, f"{p}_replay", None)
        if replay is not None:
            replay.argtypes = [ctypes.c_long, preal, preal, ctypes.c_long, preal,
                               ctypes.POINTER(ctypes.c_double)]
        self.replay = replay

    def pointer(self, arr: np.ndarray) -> Any:
        """``arr``'s data as a pointer to the module's real type."""
        return arr.ctypes.data_as(ctypes.POINTER(self.real))


class CompiledController(Controller):
    """A generated, compiled module as a :class:`~recoilctl.design.controller.Controller`.

    Signals, rate, attitude commands and the gain table are those of ``reference`` (the
    design the code was generated from); every command comes from the C step. The internal
    state ``z`` of :meth:`step` is written into the C state before the step and read back
    after it; the rest of the C state (an MPC's warm start) persists between steps, as in the
    Python controller, until :meth:`reset`.

    Parameters
    ----------
    code : GeneratedCode
        The module.
    reference : Controller
        The design it was generated from.
    library : str or pathlib.Path, optional
        Its compiled shared library; default: compiled now into ``directory``.
    directory : str or pathlib.Path, optional
        Where to compile (default a temporary folder, removed with this object).
    shots : sequence of float
        Commanded trigger times [s] of the run: :meth:`step` passes the module
        ``t - t_trigger`` of the trigger in view (``NO_SHOT`` when none is), as a flight
        controller would.
    """

    def __init__(self, code: GeneratedCode, reference: Controller, *,
                 library: str | Path | None = None, directory: str | Path | None = None,
                 shots: Sequence[float] = ()):
        self._tmp = None
        if library is None:
            if directory is None:
                self._tmp = tempfile.TemporaryDirectory(prefix="recoilctl-codegen-")
                directory = self._tmp.name
            library = compile_shared(code, directory)
        self.lib = Library(code, library)
        self.code = code
        self.reference = reference
        self.shots = tuple(float(t) for t in shots)
        self._state = ctypes.create_string_buffer(int(self.lib.state_size()))
        self._x = np.zeros(len(reference.states), dtype=self.lib.dtype)
        self._u = np.zeros(len(reference.controls), dtype=self.lib.dtype)
        self._zbuf = np.zeros(max(len(reference.internal_states), 1), dtype=self.lib.dtype)
        super().__init__(kind=reference.kind, rate_hz=reference.rate_hz,
                         states=reference.states, controls=reference.controls,
                         internal_states=reference.internal_states,
                         attitude_states=reference.attitude_states)
        self.lib.init(self._state)

    def initial_internal(self) -> np.ndarray:
        """The reference's (the module's ``init`` sets the same)."""
        return self.reference.initial_internal()

    def reset(self) -> None:
        """``init`` of the C state: internal state, warm start and counters."""
        super().reset()
        if hasattr(self, "lib"):
            self.lib.init(self._state)

    def trigger_time(self, t: float) -> float:
        """``t_since_trigger_or_negative`` at ``t`` [s] (:func:`trigger_time`)."""
        return trigger_time(self.code, self.shots, t, rate_hz=self.rate_hz)

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The C step at ``t`` [s] from ``x`` with internal state ``z``."""
        self._x[:] = x
        nz = len(self.internal_states)
        if nz:
            self._zbuf[:nz] = z
            self.lib.set_internal(self._state, self.lib.pointer(self._zbuf))
        self.lib.step(self._state, self.lib.pointer(self._x), self.trigger_time(t),
                      self.lib.pointer(self._u))
        if nz:
            self.lib.get_internal(self._state, self.lib.pointer(self._zbuf))
        return self._u.astype(float), self._zbuf[:nz].astype(float)

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The reference design's (the C module returns commands only)."""
        return self.reference.attitude_command(x, z)

    def counters(self) -> dict[str, int]:
        """The module's counters (:attr:`GeneratedCode.stats`) since the last reset."""
        out = (ctypes.c_ulong * len(self.code.stats))()
        self.lib.stats(self._state, out)
        return dict(zip(self.code.stats, (int(v) for v in out)))

    def stats(self) -> dict[str, Any]:
        """The module's counters."""
        return dict(self.counters())

    def gain_table(self) -> GainTable:
        """The reference design's."""
        return self.reference.gain_table()


class ShadowedController(Controller):
    """A compiled module driving the loop with its reference design stepped in its shadow on
    the same inputs: every sample's two commands are kept, for a step-by-step comparison.

    The reference keeps its own internal state (integrators, previous command, warm start),
    as it would in a loop of its own; its commands are clipped to ``u_min``, ``u_max`` (the
    actuator limits, which the module's commands respect) before they are kept.

    Parameters
    ----------
    compiled : CompiledController
        What drives the loop.
    u_min, u_max : numpy.ndarray
        The actuator limits.
    """

    def __init__(self, compiled: CompiledController, *, u_min: np.ndarray, u_max: np.ndarray):
        self.compiled = compiled
        self.reference = compiled.reference
        self._limits = (np.asarray(u_min, dtype=float), np.asarray(u_max, dtype=float))
        self.commands: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.measured: list[np.ndarray] = []
        super().__init__(kind=compiled.kind, rate_hz=compiled.rate_hz, states=compiled.states,
                         controls=compiled.controls, internal_states=compiled.internal_states,
                         attitude_states=compiled.attitude_states)
        self._z_ref = self.reference.initial_internal()

    def initial_internal(self) -> np.ndarray:
        """The compiled module's."""
        return self.compiled.initial_internal()

    def reset(self) -> None:
        """Both controllers reset; the kept commands cleared."""
        super().reset()
        if hasattr(self, "compiled"):
            self.compiled.reset()
            self.reference.reset()
            self._z_ref = self.reference.initial_internal()
            self.commands = []
            self.measured = []

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The module's step (which drives), and the reference's on the same ``(t, x)``."""
        u, z_next = self.compiled.step(t, x, z)
        u_ref, self._z_ref = self.reference.step(t, x, self._z_ref)
        self.commands.append((t, u.copy(), np.clip(u_ref, *self._limits)))
        self.measured.append(np.array(x, dtype=float))
        return u, z_next

    def differences(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, u_compiled, u_reference)`` of every step so far, as arrays."""
        t, a, b = zip(*self.commands)
        return np.array(t), np.array(a), np.array(b)

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The compiled module's (its reference design's)."""
        return self.compiled.attitude_command(x, z)

    def stats(self) -> dict[str, Any]:
        """The compiled module's counters."""
        return self.compiled.stats()

    def gain_table(self) -> GainTable:
        """The reference design's."""
        return self.reference.gain_table()
