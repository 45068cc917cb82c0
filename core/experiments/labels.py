"""Labels of run groups in reports: a strategy with its scoring rule, and audit counts."""

from __future__ import annotations

from typing import Any

from core.experiments.results import compatible_value
from core.strategies import takes_option


def strategy_label(cfg: dict[str, Any]) -> str:
    """The strategy's name, with its scoring rule for the strategies that take one
    (``variance [line]``, ``variance [target]``; a run from before ``--score`` used the
    target rule), so runs scored differently are never averaged together."""
    strategy = str(cfg.get("strategy"))
    if not takes_option(strategy, "score"):
        return strategy
    return f"{strategy} [{cfg.get('score', compatible_value('score'))}]"


def base_strategy(label: str) -> str:
    """The registry name in a :func:`strategy_label`."""
    return label.split(" [", 1)[0]


def score_of(label: str) -> str:
    """The scoring rule in a :func:`strategy_label` (``""`` for strategies without one)."""
    return label.split(" [", 1)[1].rstrip("]") if " [" in label else ""


def _repeats(data: dict[str, Any]) -> float:
    """Touches that repeated an earlier one (NaN for runs from before the audit)."""
    reps = data.get("repeats")
    if not isinstance(reps, list):
        return float("nan")
    return float(sum(int(bool(x)) for x in reps))
