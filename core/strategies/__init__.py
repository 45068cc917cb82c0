"""Target strategies: where to touch next (thesis section 3.2).

Every strategy is a :class:`Strategy` with a ``name`` and
``select(belief, truth, rng, *, exclude=frozenset(), ground_truth=None) -> Selection``;
:func:`make_strategy` builds one by name. The modules:

* :mod:`core.strategies.base`: :class:`Selection`, :class:`Strategy`, the
  registry, :func:`candidate_targets`, :func:`infeasible_candidates`;
* :mod:`core.strategies.random`: ``random`` (random lines sure to hit);
* :mod:`core.strategies.local`: ``variance``, ``entropy`` (argmax over candidates);
* :mod:`core.strategies.global_entropy`: ``global-entropy`` and the batched
  look-ahead; :mod:`core.strategies.expected_global_entropy`: ``expected-global-entropy``.

:data:`STRATEGIES` lists the registered names in registration order, which is
the order the modules are imported below.
"""

from __future__ import annotations

# isort: off
# the import order is the registration order, and so the order of STRATEGIES
from core.strategies.base import (
    DEFAULT_SCORE,
    SCORES,
    Selection,
    Strategy,
    candidate_targets,
    infeasible_candidates,
    best_candidate,
    make_run_strategy,
    make_strategy,
    register,
    registered_names,
    similar_lines,
    takes_option,
)
from core.strategies.random import RandomStrategy
from core.strategies.local import EntropyStrategy, VarianceStrategy
from core.strategies.global_entropy import (
    GlobalEntropyStrategy,
    Scenarios,
    lookahead_global_entropy,
)
from core.strategies.expected_global_entropy import ExpectedGlobalEntropyStrategy
from core.strategies.information_gain import InformationGainStrategy

# isort: on
from core.errors import NoCandidateError

#: Names of the registered strategies, in registration order.
STRATEGIES: tuple[str, ...] = registered_names()
#: The default strategy of a run: the strongest in our measurements (README).
DEFAULT_STRATEGY: str = VarianceStrategy.name

__all__ = [
    "DEFAULT_SCORE",
    "DEFAULT_STRATEGY",
    "SCORES",
    "InformationGainStrategy",
    "STRATEGIES",
    "EntropyStrategy",
    "ExpectedGlobalEntropyStrategy",
    "GlobalEntropyStrategy",
    "NoCandidateError",
    "RandomStrategy",
    "Scenarios",
    "Selection",
    "Strategy",
    "VarianceStrategy",
    "candidate_targets",
    "infeasible_candidates",
    "lookahead_global_entropy",
    "best_candidate",
    "make_run_strategy",
    "make_strategy",
    "register",
    "registered_names",
    "similar_lines",
    "takes_option",
]
