"""Weight-sensitivity and Monte-Carlo studies: runs = scenarios x weight variants x planners x seeds.

- :mod:`.variants`: weight variants (base, one-at-a-time, Dirichlet, perturbed AHP judgments)
- :mod:`.spec` / :mod:`.studyfile`: the :class:`Study` and its TOML file (format there)
- :mod:`.runspec` / :mod:`.run`: one run's definition, id and row
- :mod:`.results`: the resumable results CSV
- :mod:`.executors`: :func:`run_study` serially, on a process pool or on Dask
- :mod:`.analysis`: stability intervals, Monte-Carlo statistics, tornado data
"""

from __future__ import annotations

from .analysis import StabilityInterval as StabilityInterval
from .analysis import monte_carlo_stats as monte_carlo_stats
from .analysis import route_distance as route_distance
from .analysis import stability_intervals as stability_intervals
from .analysis import tornado_data as tornado_data
from .executors import StudyRun as StudyRun
from .executors import make_chunks as make_chunks
from .executors import run_study as run_study
from .results import COLUMNS as COLUMNS
from .results import TIMING_COLUMNS as TIMING_COLUMNS
from .results import USABLE_STATUSES as USABLE_STATUSES
from .results import ResultsFile as ResultsFile
from .results import decode_path as decode_path
from .results import encode_path as encode_path
from .results import read_results as read_results
from .results import resample_path as resample_path
from .results import simplify_path as simplify_path
from .run import cached_problem as cached_problem
from .run import execute_run as execute_run
from .runspec import MAX_RUNS as MAX_RUNS
from .runspec import RunSpec as RunSpec
from .spec import Study as Study
from .spec import load_study as load_study
from .variants import Variant as Variant
from .variants import base_variant as base_variant
from .variants import dirichlet as dirichlet
from .variants import judgment_noise as judgment_noise
from .variants import judgment_steps as judgment_steps
from .variants import noisy_judgments as noisy_judgments
from .variants import one_at_a_time as one_at_a_time
from .variants import stepped_judgments as stepped_judgments

__all__ = [
    "COLUMNS", "MAX_RUNS", "TIMING_COLUMNS", "USABLE_STATUSES", "ResultsFile", "RunSpec", "StabilityInterval",
    "Study", "StudyRun", "Variant", "base_variant", "cached_problem", "decode_path", "dirichlet", "encode_path",
    "execute_run", "judgment_noise", "judgment_steps", "load_study", "make_chunks", "monte_carlo_stats",
    "noisy_judgments", "one_at_a_time", "read_results", "resample_path", "route_distance", "run_study",
    "simplify_path", "stability_intervals", "stepped_judgments", "tornado_data",
]
