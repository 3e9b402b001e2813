"""The evaluation harness: scoring against sparse truth, statistics, protocols, running strategies over folds,
and the JSON and tables of the result. See docs/evaluation.md.

>>> from indoornav import datasets, evaluate
>>> ds = datasets.discover("data/ipin2023-floor0")           # doctest: +SKIP
>>> ev = evaluate.evaluate(ds, "folds", ["dr"], init="truth", jobs=2)   # doctest: +SKIP
>>> print(evaluate.table_markdown(evaluate.to_json(ev)))                 # doctest: +SKIP
"""

from __future__ import annotations

from .protocols import PROTOCOLS, Fold, ProtocolError, check_no_leak, make_folds
from .results import strategy_result, table_csv, table_markdown, to_json
from .runner import Evaluation, LoadedWalk, StrategyRun, WalkRun, default_reader, evaluate
from .scoring import FAR_FIX_M, WalkScore, check_fixes, fix_summary, interpolate_positions, score
from .stats import cdf, error_stats, general_row, percentile, rms_over_groups, stats

__all__ = [
    "PROTOCOLS",
    "FAR_FIX_M",
    "Evaluation",
    "Fold",
    "LoadedWalk",
    "ProtocolError",
    "StrategyRun",
    "WalkRun",
    "WalkScore",
    "cdf",
    "check_fixes",
    "check_no_leak",
    "default_reader",
    "error_stats",
    "evaluate",
    "fix_summary",
    "general_row",
    "interpolate_positions",
    "make_folds",
    "percentile",
    "rms_over_groups",
    "score",
    "stats",
    "strategy_result",
    "table_csv",
    "table_markdown",
    "to_json",
]
