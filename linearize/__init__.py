"""linearize: linear models near trim, their transfer functions and second-order fits.

``linearize`` -> ``LinearModel`` -> ``transfer_matrix`` -> ``second_order`` fits.
"""

from recoilctl.linearize.linear_model import LinearModel, linearize

__all__ = ["LinearModel", "linearize"]
