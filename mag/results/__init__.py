"""Results: the evaluation record of every (candidate, branch) pair and the Grasp a planner consumes,
with their CSV, JSON, Parquet, DataFrame and trace outputs.

May import: mag.scoring and everything below it.
"""

from mag.results.evaluation import RESULT_COLUMNS, Evaluation, RankedResult
from mag.results.grasp import Grasp

__all__ = ["RESULT_COLUMNS", "Evaluation", "Grasp", "RankedResult"]
