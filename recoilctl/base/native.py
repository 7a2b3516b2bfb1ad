"""CasADi functions compiled to shared libraries by the system compiler and loaded back.

A function evaluated many thousand times (a mapped RK4 step's derivatives inside IPOPT, the
batch simulator's steps) runs several times faster compiled than in CasADi's virtual machine,
with the same arithmetic: IEEE double operations in CasADi's order, which gcc's baseline
x86-64 target has no fused multiply-add to contract (the OCP's step derivatives agree to the
last bit, ``tests/ocp/test_derivatives.py``). The function is generated to C
(``casadi.CodeGenerator``), compiled once with gcc into a shared library cached by the hash of
its source, and loaded with ``casadi.external``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")
"""gcc flags of the compiled functions."""
CACHE = Path(tempfile.gettempdir()) / f"recoilctl-compiled-{os.getuid()}"
"""Where compiled libraries are kept, one per generated source."""


class CompileError(RuntimeError):
    """The system compiler could not build a generated function."""


def compiler() -> str | None:
    """The C compiler used (``$CC`` or gcc), or None when there is none."""
    return shutil.which(os.environ.get("CC", "gcc"))


def library(fn: ca.Function) -> Path:
    """The shared library of ``fn``: compiled unless the cache holds it.

    Raises
    ------
    CompileError
        When the compiler fails.
    """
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


def native(fn: ca.Function) -> ca.Function:
    """``fn`` compiled and loaded (module docstring), or ``fn`` itself without a compiler."""
    return ca.external(fn.name(), str(library(fn))) if compiler() is not None else fn
