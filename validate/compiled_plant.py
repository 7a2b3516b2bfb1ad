"""CasADi functions compiled to C by the system compiler and called on numpy arrays.

The batch simulator evaluates the same few functions thousands of times on large arrays;
through CasADi's Python interface every call would copy its inputs and outputs element by
element. Here a function is compiled by the system compiler (:mod:`recoilctl.base.native`) and
called through its buffer (:class:`recoilctl.design.evaluator.Evaluator`): a few microseconds
per call, the arguments copied in and the results out. CasADi stores matrices
column-major, so an ``(rows, cols)`` CasADi argument is a C-ordered numpy array of shape
``(cols, rows)``. Without a compiler the function is evaluated by CasADi itself (slower).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from recoilctl.design.evaluator import Evaluator
from recoilctl.base.native import compiler, library


class CompiledFunction:
    """``fn`` callable as ``compiled(*args)`` on float64 numpy arrays (module docstring).

    Parameters
    ----------
    fn : casadi.Function
        Dense inputs and outputs.
    use_compiler : bool
        Compile with the system compiler (default when there is one); else evaluate through
        CasADi's virtual machine.
    """

    def __init__(self, fn: ca.Function, *, use_compiler: bool | None = None):
        self.function = fn
        self.compiled = compiler() is not None if use_compiler is None else use_compiler
        sparsities = [fn.sparsity_in(i) for i in range(fn.n_in())] + [
            fn.sparsity_out(i) for i in range(fn.n_out())]
        if not all(sp.is_dense() for sp in sparsities):
            raise ValueError(f"{fn.name()}: compiled functions take dense arguments")
        self._sizes_in = [fn.nnz_in(i) for i in range(fn.n_in())]
        self._shapes_out = [(fn.size2_out(i), fn.size1_out(i)) for i in range(fn.n_out())]
        self._evaluator = Evaluator(ca.external(fn.name(), str(library(fn)))
                                    if self.compiled else fn)

    def shape_out(self, i: int) -> tuple[int, int]:
        """Numpy shape of output ``i`` (``(cols, rows)`` of the CasADi matrix)."""
        return self._shapes_out[i]

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        """The outputs for ``args`` (each float64 of its input's size), new arrays."""
        for i, (a, size) in enumerate(zip(args, self._sizes_in)):
            if (a.size if isinstance(a, np.ndarray) else np.size(a)) != size:
                raise ValueError(f"{self.function.name()}: input {i} has {np.size(a)} values, "
                                 f"expected {size}")
        return [out.reshape(shape) for out, shape in
                zip(self._evaluator(*args), self._shapes_out)]
