"""The linear analysis of a plant near trim: the linear model, every transfer function in full
and minimal form, and each channel's second-order fits (thesis chapter 3).

:func:`analyse` is what ``recoilctl linearize`` prints and what the main job records; its
value serialises (:meth:`LinearAnalysis.as_dict`) to the verb's JSON.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from recoilctl.linearize.linear_model import FeedbackLaw, LinearModel, linearize
from recoilctl.linearize.second_order import FitError, SecondOrderResult, second_order
from recoilctl.linearize.transfer import TransferMatrix, transfer_matrix
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint


@dataclass(frozen=True)
class ChannelFit:
    """One transfer-matrix entry's second-order fits, or why there are none.

    Parameters
    ----------
    fits : SecondOrderResult or None
        The Eq. (3.10) estimates (:func:`recoilctl.linearize.second_order`).
    note : str or None
        Why the channel has no fit (an open-loop integrator, a zero channel, ...).
    """

    fits: SecondOrderResult | None
    note: str | None = None


@dataclass(frozen=True)
class LinearAnalysis:
    """A linear model with its transfer matrix and the channels' fits.

    Parameters
    ----------
    linear_model : LinearModel
        Open loop, or closed with the study's controller.
    transfer : TransferMatrix
        Every input -> output entry, full and minimal.
    channels : tuple of ChannelFit
        One per entry of ``transfer``, in its order.
    """

    linear_model: LinearModel
    transfer: TransferMatrix
    channels: tuple[ChannelFit, ...]

    def as_dict(self) -> dict[str, Any]:
        """The ``linearize`` verb's JSON (keys are a public contract)."""
        lin = self.linear_model
        entries = []
        for entry, channel in zip(self.transfer.entries, self.channels):
            item: dict[str, Any] = {
                "input": entry.input.name, "output": entry.output.name,
                "full": {"num": list(entry.full.num), "den": list(entry.full.den)},
                "minimal": {"num": list(entry.minimal.num), "den": list(entry.minimal.den)},
            }
            if channel.fits is not None:
                dom = channel.fits.dominant
                item["second_order"] = channel.fits.as_dict()
                item["dominant"] = {"gain": dom.gain, "wn": dom.wn, "zeta": dom.zeta,
                                    "wd": dom.wd}
            else:
                item["second_order"], item["second_order_note"] = None, channel.note
            entries.append(item)
        return {
            "plant": lin.plant,
            "closed_loop": lin.closed_loop,
            "controller": lin.controller,
            "operating_point": lin.operating_point.as_dict(),
            "states": [s.name for s in lin.states],
            "inputs": [s.name for s in lin.inputs],
            "disturbances": [s.name for s in lin.disturbances],
            "outputs": [s.name for s in lin.outputs],
            "units": {s.name: s.unit for s in lin.states + lin.inputs + lin.outputs},
            "A": _matrix(lin.A), "B": _matrix(lin.B), "E": _matrix(lin.E),
            "C": _matrix(lin.C), "D": _matrix(lin.D),
            "poles": [[float(p.real), float(p.imag)] for p in lin.poles()],
            "transfer_functions": entries,
        }


def _matrix(a: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.atleast_2d(a)]


def analyse(model: PlantModel, op: OperatingPoint, *, controller: FeedbackLaw | None = None
            ) -> LinearAnalysis:
    """Linearise ``model`` at ``op`` (closed with ``controller`` when given), take every
    transfer function and fit each channel's second-order model."""
    lin = linearize(model, op, controller=controller)
    tm = transfer_matrix(lin)
    channels = []
    for entry in tm.entries:
        try:
            channels.append(ChannelFit(second_order(entry)))
        except FitError as err:
            channels.append(ChannelFit(None, str(err)))
    return LinearAnalysis(linear_model=lin, transfer=tm, channels=tuple(channels))
