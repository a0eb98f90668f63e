"""The evaluation wing: metrics, statistics, records, rollout, storage, runners (local
processes, Ray), the pre-registered benchmark suites (``suites/*.toml``) and figures.

It sits on top of ``envs`` and ``planners`` and takes environments and policies as
objects; nothing in ``vo_gym``'s core imports it. Importing it loads numpy only (no
matplotlib, no simulator): the figures are in :mod:`vo_gym.evaluation.viz`. The paper
reproductions built on it are the wing :mod:`vo_gym.experiments`.

::

    from vo_gym.evaluation import evaluate

    result = evaluate("vo-mpc", "vo_gym/SCurve-v1", episodes=20)
    report = str(result.summary)  # a labelled multi-line report
"""

from vo_gym.evaluation.metrics import (
    jerk_rms,
    latency_stats,
    path_length,
    path_ratio,
    velocity_change_sum,
)
from vo_gym.evaluation.records import (
    OUTCOMES,
    TIMING_FIELDS,
    EpisodeRecord,
    EpisodeTrace,
    EvaluationResult,
    ReplayError,
    Summary,
    records_to_csv,
    summarize,
)
from vo_gym.evaluation.results import load_results
from vo_gym.evaluation.rollout import replay, run_episode
from vo_gym.evaluation.runner import EnvFactory, PlannerFactory, evaluate
from vo_gym.evaluation.stats import (
    Interval,
    Rate,
    mean_interval,
    paired_difference,
    t_quantile,
    wilson_interval,
)

__all__ = [
    "OUTCOMES",
    "TIMING_FIELDS",
    "EnvFactory",
    "EpisodeRecord",
    "EpisodeTrace",
    "EvaluationResult",
    "Interval",
    "PlannerFactory",
    "Rate",
    "ReplayError",
    "Summary",
    "evaluate",
    "jerk_rms",
    "latency_stats",
    "load_results",
    "mean_interval",
    "paired_difference",
    "path_length",
    "path_ratio",
    "records_to_csv",
    "replay",
    "run_episode",
    "summarize",
    "t_quantile",
    "velocity_change_sum",
    "wilson_interval",
]
