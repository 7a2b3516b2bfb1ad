"""A CasADi function called from Python at the cost of a C call: what every per-sample law of
a design, and the batch simulator's compiled functions, are evaluated through."""

from __future__ import annotations

import casadi as ca
import numpy as np


class Evaluator:
    """A CasADi function evaluated on numpy arrays through its buffer
    (``casadi.Function.buffer``).

    The arguments are copied into arrays the buffer holds and the results out: about 3 us a
    call, where CasADi's Python call converts every argument and result and takes ~70 us. It
    is the same evaluation, so the same numbers.

    Parameters
    ----------
    fn : casadi.Function
        Its inputs are given and its outputs returned as flat arrays of their entries,
        column-major (a sparse one is made dense first).
    """

    def __init__(self, fn: ca.Function):
        sparsities = [fn.sparsity_in(i) for i in range(fn.n_in())] + [
            fn.sparsity_out(i) for i in range(fn.n_out())]
        if not all(sp.is_dense() for sp in sparsities):
            args = [ca.MX.sym(f"a{i}", fn.numel_in(i)) for i in range(fn.n_in())]
            outs = fn.call([ca.reshape(a, fn.size_in(i)) for i, a in enumerate(args)])
            fn = ca.Function(fn.name(), args, [ca.vec(ca.densify(o)) for o in outs])
        self.function = fn
        self._open()

    def _open(self) -> None:
        fn = self.function
        self._args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self._results = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self._buffer, self._evaluate = fn.buffer()
        for i, a in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self._results):
            self._buffer.set_res(i, memoryview(r))

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        """The outputs at ``args`` (each with its input's number of entries), as new 1-D
        arrays."""
        for a, held in zip(args, self._args):
            held[:] = np.ravel(a)
        self._evaluate()
        return [r.copy() for r in self._results]

    def __getstate__(self) -> dict[str, ca.Function]:
        return {"function": self.function}  # the buffer is opened again where it lands

    def __setstate__(self, state: dict[str, ca.Function]) -> None:
        self.function = state["function"]
        self._open()
