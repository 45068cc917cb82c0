"""Labels of run groups in reports: a strategy with its scoring rule, and audit counts."""

from __future__ import annotations

from typing import Any

from core.experiments.results import compatible_value
from core.prior.learned import shipped_model_sha256
from core.strategies import takes_option

#: what separates a label's strategy from the prior it ran on (``variance [line] · learned``)
PRIOR_MARK = " · "


def strategy_label(cfg: dict[str, Any]) -> str:
    """The strategy's name, with its scoring rule for the strategies that take one
    (``variance [line]``, ``variance [target]``; a run from before ``--score`` used the
    target rule), the tempered update's evidence step when it is not its default 1
    (``variance [line] {evidence-step 2}``), the warp of the hypotheses when there is one
    (``variance [line] {warp 2}``; ``{warp 2 cap 0.5}`` for a cap other than 1),
    and the prior when it is not the generator (``variance [line] · learned``;
    ``learned@<first 8 hex of its sha256>`` for a model other than the shipped one), so runs
    scored differently or on other priors are never averaged together."""
    strategy = str(cfg.get("strategy"))
    label = strategy
    if takes_option(strategy, "score"):
        label = f"{strategy} [{cfg.get('score', compatible_value('score'))}]"
    step = float(cfg.get("evidence_step", compatible_value("evidence_step")))
    if cfg.get("update") == "tempered" and step != 1.0:  # another step, another update
        label += f" {{evidence-step {step:g}}}"
    warp = float(cfg.get("warp", compatible_value("warp")))
    if warp > 0.0:  # hypotheses that moved are another prior from the first touch on
        cap = float(cfg.get("warp_cap", compatible_value("warp_cap")))
        label += f" {{warp {warp:g}}}" if cap == 1.0 else f" {{warp {warp:g} cap {cap:g}}}"
    prior = str(cfg.get("prior", compatible_value("prior")))
    if prior == "learned":
        # runs of another model than the shipped one are another prior: learned@<sha>
        sha = cfg.get("prior_model_sha256")
        shipped = shipped_model_sha256()
        if isinstance(sha, str) and shipped is not None and sha != shipped:
            prior = f"learned@{sha[:8]}"
    return label if prior == "generator" else f"{label}{PRIOR_MARK}{prior}"


def base_strategy(label: str) -> str:
    """The registry name in a :func:`strategy_label`."""
    return label.split(PRIOR_MARK, 1)[0].split(" [", 1)[0].split(" (", 1)[0].split(" {", 1)[0]


def score_of(label: str) -> str:
    """The scoring rule in a :func:`strategy_label` (``""`` for strategies without one)."""
    head = label.split(PRIOR_MARK, 1)[0]
    return head.split(" [", 1)[1].split("]", 1)[0] if " [" in head else ""


def prior_of(label: str) -> str:
    """The prior in a :func:`strategy_label` (``generator`` where it names none)."""
    return label.split(PRIOR_MARK, 1)[1].split(" (", 1)[0] if PRIOR_MARK in label else "generator"


def _mark(label: str, name: str) -> str | None:
    """The value of a label's ``{name value}`` mark (before the prior), or None."""
    head = label.split(PRIOR_MARK, 1)[0]
    if f" {{{name} " not in head:
        return None
    return head.split(f" {{{name} ", 1)[1].split("}", 1)[0]


def evidence_step_of(label: str) -> float:
    """The tempered update's evidence step in a :func:`strategy_label` (its default 1 where
    the label names none)."""
    step = _mark(label, "evidence-step")
    return 1.0 if step is None else float(step)


def warp_of(label: str) -> str:
    """The hypotheses' warp in a :func:`strategy_label`: ``"2"``, ``"2 cap 0.5"``, or ``"0"``
    where the label names none (the prior's hypotheses as they were)."""
    return _mark(label, "warp") or "0"


def modifiers(label: str) -> str:
    """What a :func:`strategy_label` adds after the strategy and its scoring rule (the
    evidence step, the warp, the prior): ``" {warp 2}"`` of ``"variance [line] {warp 2}"``."""
    rest = label[len(base_strategy(label)) :]
    if rest.startswith(" ["):
        rest = rest.split("]", 1)[1]
    return rest


def without_warp(label: str) -> str:
    """``label`` as the same runs without the warp are labelled."""
    head, sep, tail = label.partition(PRIOR_MARK)
    if " {warp " in head:
        before, _, after = head.partition(" {warp ")
        head = before + after.split("}", 1)[1]
    return head + sep + tail


def without_prior(label: str) -> str:
    """``label`` as the generator's runs of the same strategy are labelled."""
    if PRIOR_MARK not in label:
        return label
    head, tail = label.split(PRIOR_MARK, 1)
    rest = tail.split(" (", 1)
    return head + (f" ({rest[1]}" if len(rest) > 1 else "")


def _repeats(data: dict[str, Any]) -> float:
    """Touches that repeated an earlier one (NaN for runs from before the audit)."""
    reps = data.get("repeats")
    if not isinstance(reps, list):
        return float("nan")
    return float(sum(int(bool(x)) for x in reps))
