"""Run folders for the commands: re-exported from :mod:`minlqg_env.training.folders` (their home,
so that the training library stages and checks folders the same way), and :func:`one_line`."""

from minlqg_env.io import one_line
from minlqg_env.training.folders import REPORT_FILES, RUN_FILES, StagedRun, report_problem, run_folder_problem

__all__ = ["RUN_FILES", "REPORT_FILES", "StagedRun", "one_line", "report_problem", "run_folder_problem"]
