"""CasADi functions compiled to C by the system compiler and called on numpy arrays in place.

The batch simulator evaluates the same few functions thousands of times on large arrays;
through CasADi's Python interface every call would copy its inputs and outputs element by
element. Here a function is generated to C (``casadi.CodeGenerator``), compiled once with gcc
into a shared library cached by the hash of its source, and called through ``ctypes`` with
pointers into numpy arrays: no copy, a few microseconds per call. CasADi stores matrices
column-major, so an ``(rows, cols)`` CasADi argument is a C-ordered numpy array of shape
``(cols, rows)``. Without a compiler the function is evaluated by CasADi itself (slower).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")
"""gcc flags of the compiled functions."""
CACHE = Path(tempfile.gettempdir()) / f"recoilctl-compiled-{os.getuid()}"
"""Where compiled libraries are kept, one per generated source."""


class CompileError(RuntimeError):
    """The system compiler could not build a generated function."""


def compiler() -> str | None:
    """The C compiler used (``$CC`` or gcc), or None when there is none."""
    return shutil.which(os.environ.get("CC", "gcc"))


def _library(fn: ca.Function) -> Path:
    """The shared library of ``fn``: compiled unless the cache holds it."""
    source_dir = Path(tempfile.mkdtemp(prefix="recoilctl-gen-"))
    try:
        generator = ca.CodeGenerator(f"{fn.name()}.c")
        generator.add(fn)
        generator.generate(str(source_dir) + os.sep)
        source = source_dir / f"{fn.name()}.c"
        digest = hashlib.sha256(source.read_bytes() + " ".join(CFLAGS).encode()).hexdigest()
        target = CACHE / f"{fn.name()}-{digest[:20]}.so"
        if target.exists():
            return target
        CACHE.mkdir(parents=True, exist_ok=True)
        partial = source_dir / "lib.so"
        done = subprocess.run([compiler() or "gcc", *CFLAGS, str(source), "-o", str(partial),
                               "-lm"], capture_output=True, text=True)
        if done.returncode != 0:
            raise CompileError(f"compiling {fn.name()} failed: {done.stderr.strip()[:500]}")
        os.replace(partial, target)  # atomic: another process may be compiling the same
        return target
    finally:
        shutil.rmtree(source_dir, ignore_errors=True)


class CompiledFunction:
    """``fn`` callable as ``compiled(out, *args)`` on float64 numpy arrays (module docstring).

    Parameters
    ----------
    fn : casadi.Function
        Dense inputs and outputs.
    use_compiler : bool
        Compile with the system compiler (default when there is one); else evaluate through
        CasADi.
    """

    def __init__(self, fn: ca.Function, *, use_compiler: bool | None = None):
        self.function = fn
        self.compiled = compiler() is not None if use_compiler is None else use_compiler
        self._in = [fn.sparsity_in(i) for i in range(fn.n_in())]
        self._out = [fn.sparsity_out(i) for i in range(fn.n_out())]
        for sp in self._in + self._out:
            if not sp.is_dense():
                raise ValueError(f"{fn.name()}: compiled functions take dense arguments")
        self._sizes_in = [sp.nnz() for sp in self._in]
        self._shapes_out = [(sp.size2(), sp.size1()) for sp in self._out]
        if not self.compiled:
            return
        lib = ctypes.CDLL(str(_library(fn)))
        self._call = getattr(lib, fn.name())
        self._call.restype = ctypes.c_int
        self._arg = (ctypes.c_void_p * max(1, fn.sz_arg()))()
        self._res = (ctypes.c_void_p * max(1, fn.sz_res()))()
        self._iw = np.zeros(max(1, fn.sz_iw()), dtype=np.int64)
        self._w = np.zeros(max(1, fn.sz_w()), dtype=np.float64)
        self._work = (ctypes.c_void_p(self._iw.ctypes.data), ctypes.c_void_p(self._w.ctypes.data))

    def shape_out(self, i: int) -> tuple[int, int]:
        """Numpy shape of output ``i`` (``(cols, rows)`` of the CasADi matrix)."""
        return self._shapes_out[i]

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        """The outputs for ``args`` (each C-contiguous float64 of its input's size)."""
        outs = [np.empty(shape) for shape in self._shapes_out]
        if not self.compiled:
            values = self.function(*(np.asarray(a, dtype=float).reshape(sp.size2(),
                                                                        sp.size1()).T
                                     for a, sp in zip(args, self._in)))
            values = values if isinstance(values, (list, tuple)) else [values]
            for o, v in zip(outs, values):
                o[...] = np.asarray(v).T
            return outs
        keep = []
        for i, (a, size) in enumerate(zip(args, self._sizes_in)):
            a = np.ascontiguousarray(a, dtype=np.float64)
            if a.size != size:
                raise ValueError(f"{self.function.name()}: input {i} has {a.size} values, "
                                 f"expected {size}")
            keep.append(a)
            self._arg[i] = a.ctypes.data
        for i, o in enumerate(outs):
            self._res[i] = o.ctypes.data
        status = self._call(self._arg, self._res, *self._work, 0)
        if status != 0:
            raise RuntimeError(f"{self.function.name()} returned {status}")
        return outs
