"""When a design is told its shots fire: the one derivation of a scenario's shot timing.

A flight controller commands each shot and knows its trigger's fixed latency and the bound of
its jitter, not the delay a given shot will have. A design that anticipates the pulse (a
preview MPC, a feed-forward profile) is built for the shots *due* at

.. math:: t^{due}_i = t^{cmd}_i + L

planning for a delay uniform on :math:`[0, J]` after each. Validation, the firing search,
campaigns, export and code generation all build their designs through
:meth:`ShotPlan.build`, so that a design is the same wherever it is built for the same
scenario.
"""

from __future__ import annotations

from dataclasses import dataclass

from recoilctl.design.controller import Controller
from recoilctl.design.kind import DesignFactory
from recoilctl.validate.scenario import Scenario


@dataclass(frozen=True)
class ShotPlan:
    """The shot timing a design plans with.

    Parameters
    ----------
    commanded : tuple of float
        Commanded shot times [s].
    latency : float
        The trigger's known fixed delay after each commanded time [s].
    jitter : float
        Upper bound of the further delay the design plans for [s].
    """

    commanded: tuple[float, ...] = ()
    latency: float = 0.0
    jitter: float = 0.0

    @property
    def due(self) -> tuple[float, ...]:
        """When the shots are due to fire [s]: each commanded time plus the latency."""
        return tuple(t + self.latency for t in self.commanded)

    def build(self, factory: DesignFactory) -> Controller:
        """The design ``factory`` makes for this plan's due times and jitter."""
        return factory(self.due, self.jitter)

    def spread(self, *, latency: tuple[float, float], jitter: float) -> ShotPlan:
        """This plan's shots against a spread of true worlds, as a campaign plans them.

        The design cannot know a world's delay, only its range: it plans each shot at the
        least latency drawn and a jitter over the rest of the latency's span plus the largest
        jitter drawn,

        .. math:: L' = \\max(L_{lo}, 0), \\qquad
                  J' = \\max(L_{hi} - L', 0) + \\max(J_{hi}, 0).

        Parameters
        ----------
        latency : (float, float)
            Least and largest trigger latency drawn [s].
        jitter : float
            Largest trigger jitter drawn [s].
        """
        least = max(latency[0], 0.0)
        return ShotPlan(self.commanded, latency=least,
                        jitter=max(latency[1] - least, 0.0) + max(jitter, 0.0))


def shot_plan(scenario: Scenario) -> ShotPlan:
    """The plan of ``scenario``: its commanded shots, trigger latency and trigger jitter."""
    return ShotPlan(tuple(scenario.shots), latency=scenario.trigger_latency,
                    jitter=scenario.trigger_jitter)
