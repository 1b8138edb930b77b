"""Statistics for paired policy evaluations: Wilson intervals, McNemar's exact test, IQM.

Two policies evaluated on the same episodes (same seeds: same terrain, start and pushes) are
compared pair by pair: only the episodes where exactly one succeeds carry information, and
under "no difference" each of those is a fair coin (McNemar's exact test is a two-sided
binomial test on them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["PairedComparison", "iqm", "mcnemar_exact", "paired", "wilson"]


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a success rate (scipy's, 95 % by default)."""
    if n <= 0:
        raise ValueError(f"n must be > 0, got {n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n={n}], got {successes}")
    ci = stats.binomtest(successes, n).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def mcnemar_exact(wins: int, losses: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pairs (1.0 when there are none)."""
    if wins < 0 or losses < 0:
        raise ValueError(f"counts must be >= 0, got {wins}, {losses}")
    n = wins + losses
    if n == 0:
        return 1.0
    return float(stats.binomtest(wins, n, 0.5).pvalue)


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50 % (rliable's aggregate across seeds)."""
    x = np.sort(np.asarray(values, dtype=float))
    if x.size == 0:
        raise ValueError("iqm of no values")
    return float(stats.trim_mean(x, 0.25))


@dataclass(frozen=True)
class PairedComparison:
    episodes: int
    success_a: float
    success_b: float
    interval_a: tuple[float, float]
    interval_b: tuple[float, float]
    wins: int  # a succeeds where b fails
    losses: int  # b succeeds where a fails
    p_value: float


def paired(a: Mapping[int, bool], b: Mapping[int, bool]) -> PairedComparison:
    """Compare policy ``a`` with ``b`` on the seeds both were evaluated on (seed -> success)."""
    seeds = sorted(set(a) & set(b))
    if not seeds:
        raise ValueError("the two evaluations share no episode seed")
    sa = sum(bool(a[s]) for s in seeds)
    sb = sum(bool(b[s]) for s in seeds)
    wins = sum(bool(a[s]) and not b[s] for s in seeds)
    losses = sum(bool(b[s]) and not a[s] for s in seeds)
    n = len(seeds)
    return PairedComparison(n, sa / n, sb / n, wilson(sa, n), wilson(sb, n), wins, losses,
                            mcnemar_exact(wins, losses))
