"""Stage 6, optimization: surface VectorAdam with resampling and backtracking, and a whole run from
files to a results folder."""

from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.optimize.run import optimize_run

__all__ = ["Optimizer", "OptimizerConfig", "optimize_run"]
