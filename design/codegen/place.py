"""C for pole placement: the same sampled state feedback as the LQR
(:mod:`recoilctl.design.codegen.lqr`)."""

from recoilctl.design.codegen.lqr import generate

__all__ = ["generate"]
