"""``expected-global-entropy``: the thesis's unimplemented variant of global entropy.

With ``score="target"`` (the thesis's description): every voxel on a
candidate's line is a possible first contact, weighted by its probability
under the combined shape ``C`` (``pi_k = c_k prod_{j<k} (1 - c_j)``), plus the
miss (``prod (1 - c_j)``); the score is the expected ``H_all`` over those
outcomes (outcomes below ``min_probability`` are left out), each outcome's
look-ahead update as in
:class:`core.strategies.global_entropy.GlobalEntropyStrategy`.

With ``score="line"``: the outcomes are the ones the weighted hypotheses
predict, each distinct contact position its own outcome (``global-entropy``
merges those within one voxel), on the shortlist of lines of largest
information gain.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief
from core.choices import UpdateMethod
from core.errors import ConfigError
from core.lines import NEAR_RADIUS, candidate_lines
from core.optimise import DEFAULT_ANNEAL, Anneal
from core.strategies.base import DEFAULT_SCORE, register
from core.strategies.global_entropy import (
    FIRST_ITERS,
    ITERS,
    SHORTLIST,
    GlobalEntropyStrategy,
    Scenarios,
)
from core.truth import PartialTruth


@register
class ExpectedGlobalEntropyStrategy(GlobalEntropyStrategy):
    """Lowest expected ``H_all`` over first-contact outcomes along each line."""

    name = "expected-global-entropy"
    LOOKAHEADS = ("batched", "loop")
    #: with ``score="line"``: every distinct predicted contact is its own outcome
    MERGE_OUTCOMES = False

    def __init__(
        self,
        *,
        min_probability: float = 1e-2,
        step_size: float = 1.0,
        update: UpdateMethod | str = UpdateMethod.THESIS,
        anneal: Anneal = DEFAULT_ANNEAL,
        iters: int = ITERS,
        first_iters: int = FIRST_ITERS,
        lookahead: str = "batched",
        score: str = DEFAULT_SCORE,
        shortlist: int = SHORTLIST,
        radius: float = NEAR_RADIUS,
    ) -> None:
        super().__init__(
            step_size=step_size,
            update=update,
            anneal=anneal,
            iters=iters,
            first_iters=first_iters,
            lookahead=lookahead,
            refine=0,  # its exact reference is an expectation over outcomes: not refined
            score=score,
            shortlist=shortlist,
            radius=radius,
        )
        if not (0.0 <= float(min_probability) < 1.0):
            raise ConfigError(f"min_probability must be in [0, 1), got {min_probability!r}")
        self.min_probability = float(min_probability)

    def outcomes(
        self, belief: Belief, p: NDArray[np.bool_], cand: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], Scenarios]:
        """Outcome rows for every candidate: ``(owner (S,), prob (S,), scenarios (S))``."""
        lines = candidate_lines(p, cand)
        c_flat = belief.combined().reshape(-1)
        k, counts, on, flats = lines.width, lines.counts, lines.valid, lines.flats
        pos = np.arange(k)[None, :]
        cl = np.where(on, np.clip(c_flat[flats], 0.0, 1.0), 0.0)
        surv = np.cumprod(1.0 - cl, axis=1)
        before = np.concatenate([np.ones((cand.size, 1)), surv[:, :-1]], axis=1)
        pi = np.where(on, cl * before, 0.0)  # (C, K) first contact at k
        miss = surv[:, -1] if k else np.ones(cand.size)
        keep = pi >= max(self.min_probability, 1e-300)
        owner, kk = np.nonzero(keep)
        prob = pi[owner, kk]
        rows_valid = pos <= kk[:, None]
        rows_vals = (pos == kk[:, None]).astype(float)
        mo = np.flatnonzero(miss >= max(self.min_probability, 1e-300))
        owner = np.concatenate([owner, mo])
        prob = np.concatenate([prob, miss[mo]])
        valid = np.concatenate([rows_valid, on[mo]], axis=0)
        vals = np.concatenate([rows_vals, np.zeros((mo.size, k))], axis=0)
        fl = np.concatenate([flats[owner[: owner.size - mo.size]], flats[mo]], axis=0)
        valid &= np.arange(k)[None, :] < counts[owner][:, None]
        return owner, prob, Scenarios(fl, vals, valid)

    def scores(
        self, belief: Belief, truth: PartialTruth, p: NDArray[np.bool_], cand: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        owner, prob, scenarios = self.outcomes(belief, p, cand)
        if self.lookahead == "batched":
            h = self._global_entropy(belief, truth, scenarios)
        else:
            h = np.array(
                [self._lookahead_one(belief, truth, scenarios, i) for i in range(owner.size)]
            )
        num = np.bincount(owner, weights=prob * h, minlength=cand.size)
        den = np.bincount(owner, weights=prob, minlength=cand.size)
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)
