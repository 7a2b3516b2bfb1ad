"""linearize: linear models near trim, their transfer functions and second-order fits.

``linearize`` -> ``LinearModel`` -> ``transfer_matrix`` -> ``second_order`` fits; ``analyse``
does all three for a study's plant.
"""

from recoilctl.linearize.analysis import ChannelFit, LinearAnalysis, analyse

from recoilctl.linearize.discretize import DiscreteLinearModel, discretize
from recoilctl.linearize.linear_model import LinearModel, linearize
from recoilctl.linearize.second_order import (FitError, SecondOrderFit, SecondOrderResult,
                                              dominant_pair, fit_least_squares, fit_log_decrement,
                                              second_order)
from recoilctl.linearize.transfer import (Polynomials, TransferEntry, TransferMatrix, impulse, step,
                                          transfer_matrix)

__all__ = ["ChannelFit", "DiscreteLinearModel", "FitError", "LinearAnalysis", "LinearModel",
           "Polynomials", "SecondOrderFit", "SecondOrderResult", "TransferEntry",
           "TransferMatrix", "analyse", "discretize", "dominant_pair", "fit_least_squares",
           "fit_log_decrement", "impulse", "linearize", "second_order", "step",
           "transfer_matrix"]
