"""C for pole placement: the same sampled state feedback as the LQR
(:mod:`recoilctl.design.laws.lqr_c`)."""

from recoilctl.design.laws.lqr_c import generate

__all__ = ["generate"]
