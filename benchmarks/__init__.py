"""benchmarks: studies of the whole pipeline that print measured figures and ratios.

``recoilctl bench mpc``, ``bench tune`` and ``reproduce`` run them; they sit above the stages.
"""

from recoilctl.benchmarks import bench_mpc, bench_tuning
from recoilctl.benchmarks.mpc_baseline import SOLVER_TOL, HorizonController, PhaseData
from recoilctl.benchmarks.mpc_checks import (QP_CHECKS, QPCheck, closed_loop_cost,
                                             controller_samples, qp_agreement, qp_checks,
                                             qp_objective, reference_solution)
from recoilctl.benchmarks.mpc_cvxpy import CvxpyMPC
from recoilctl.benchmarks.mpc_do_mpc import DoMPC, import_do_mpc
from recoilctl.benchmarks.mpc_problems import Problem, problems
from recoilctl.benchmarks.reproduce import REPRODUCE_COMMAND, reproduction_page
from recoilctl.benchmarks.reproduction import Burst, chapter5, fig314, render
from recoilctl.benchmarks.timing import TimedController, step_time_statistics

__all__ = ["QP_CHECKS", "REPRODUCE_COMMAND", "SOLVER_TOL", "Burst", "CvxpyMPC", "DoMPC",
           "HorizonController", "PhaseData", "Problem", "QPCheck", "TimedController",
           "bench_mpc", "bench_tuning", "chapter5", "closed_loop_cost", "controller_samples",
           "fig314", "import_do_mpc", "problems", "qp_agreement", "qp_checks", "qp_objective",
           "reference_solution", "render", "reproduction_page", "step_time_statistics"]
