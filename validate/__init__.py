"""validate: the designs on the nonlinear models -- simulation through the recoil pulses,
per-shot metrics, burst patterns, the tuning's confirmation and the main job's validation.

The functions ``simulate`` and ``evaluate`` share their modules' names, so they are imported
from those modules (``from recoilctl.validate.simulate import simulate``), or from the package
root (``recoilctl.simulate``).
"""

from recoilctl.validate.confirm import confirm_nonlinear, confirm_tuning
from recoilctl.validate.evaluate import Evaluation, Judging, Metrics
from recoilctl.validate.metrics import Figures, ShotMetrics, Summary, shot_metrics, summary
from recoilctl.validate.pattern import BurstStatistics, burst_statistics
from recoilctl.validate.requirements import Requirements
from recoilctl.validate.run import DesignResult, RunScenarios, evaluate_design, validate_designs
from recoilctl.validate.verdict import Verdict, verdict
from recoilctl.validate.scenario import Scenario, ShotEvent
from recoilctl.validate.simulate import SimulationError
from recoilctl.validate.trajectory import Trajectory

__all__ = ["BurstStatistics", "DesignResult", "Evaluation", "Figures", "Judging", "Metrics",
           "Requirements", "RunScenarios", "Scenario", "ShotEvent", "ShotMetrics",
           "SimulationError", "Summary", "Trajectory", "Verdict", "burst_statistics",
           "confirm_nonlinear", "confirm_tuning", "evaluate_design", "shot_metrics", "summary",
           "validate_designs", "verdict"]
