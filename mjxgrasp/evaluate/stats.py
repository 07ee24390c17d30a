"""Success rates with standard errors over seeds, and one-sided paired t-tests (thesis 4.6, 5.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as scipy_stats


@dataclass(frozen=True)
class Rate:
    """A success rate over models: mean of the per-seed rates and 2 standard errors over seeds."""

    mean: float
    se2: float
    seeds: int
    trials: int

    def as_dict(self) -> dict[str, float | int]:
        return {"mean": self.mean, "se2": self.se2, "seeds": self.seeds, "trials": self.trials}


def frameworks_in(table: dict[str, np.ndarray]) -> list[str]:
    """Framework names of a cases table in order of first appearance."""
    names = np.asarray(table["framework"])
    _, first = np.unique(names, return_index=True)
    return [str(names[i]) for i in sorted(first)]


def mean_se2(per_seed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and 2 standard errors (2 std(ddof=1) / sqrt(n)) over axis 0, the seeds. One seed has
    no spread to estimate: its SE is NaN, not 0 (plots draw no error bar for it)."""
    per_seed = np.asarray(per_seed, np.float64)
    n = per_seed.shape[0]
    mean = per_seed.mean(axis=0)
    if n < 2:
        return mean, np.full_like(mean, np.nan)
    return mean, 2.0 * per_seed.std(axis=0, ddof=1) / np.sqrt(n)


def seed_rates(success: np.ndarray, seed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(seeds, per-seed mean success) over the given trials, seeds sorted."""
    seeds = np.unique(seed)
    rates = np.array([np.mean(success[seed == s]) for s in seeds], np.float64)
    return seeds, rates


def seed_groups(seeds: np.ndarray, size: int) -> list[np.ndarray]:
    """Consecutive disjoint groups of `size` seeds (a remainder is left out): what a study of
    `size` seeds could have drawn from a larger one."""
    return [seeds[i : i + size] for i in range(0, len(seeds) - size + 1, size)]


def select_seeds(table: dict[str, np.ndarray], seeds: np.ndarray) -> dict[str, np.ndarray]:
    """The rows of a cases table whose seed is in `seeds`."""
    rows = np.isin(table["seed"], seeds)
    return {column: values[rows] for column, values in table.items()}


def success_rate(success: np.ndarray, seed: np.ndarray) -> Rate:
    """Mean over seeds of each seed's success rate; 2 SE = 2 std(ddof=1) / sqrt(seeds).

    One seed has no spread to estimate: its SE is reported as NaN, not 0.
    """
    success = np.asarray(success, np.float64)
    if success.size == 0:
        return Rate(math.nan, math.nan, 0, 0)
    seeds, rates = seed_rates(success, np.asarray(seed))
    mean, se2 = mean_se2(rates)
    return Rate(float(mean), float(se2), len(seeds), int(success.size))


@dataclass(frozen=True)
class TTest:
    """One-sided paired t-test of H1: mean(x - y) > 0."""

    t: float
    p: float
    n: int
    mean_difference: float


def paired_t_test(x: np.ndarray, y: np.ndarray) -> TTest:
    """Student's paired t-test, one-sided (x greater than y), as scipy's
    ``ttest_rel(x, y, alternative="greater")``; written out so the statistic is explicit.

    Pairs whose differences are all equal have no variance: p is 0 when the difference is
    positive, 1 when negative and NaN when zero (scipy gives NaN for all three).
    """
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"x and y must be 1-D of the same length, got {x.shape} and {y.shape}")
    n = x.size
    if n < 2:
        raise ValueError(f"a paired t-test needs at least 2 pairs, got {n}")
    d = x - y
    mean = float(np.mean(d))
    sd = float(np.std(d, ddof=1))
    if sd == 0.0:
        p = 0.0 if mean > 0 else (1.0 if mean < 0 else math.nan)
        t = math.copysign(math.inf, mean) if mean != 0 else math.nan
        return TTest(t, p, n, mean)
    t = mean / (sd / math.sqrt(n))
    p = float(scipy_stats.t.sf(t, df=n - 1))
    return TTest(float(t), p, n, mean)


def mass_bins(mass: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Equal-width bin index (0..bins-1) of each mass over [min, max], and the bin edges."""
    mass = np.asarray(mass, dtype=np.float64)
    if not np.all(np.isfinite(mass)):
        raise ValueError("mass must be finite")
    lo, hi = float(mass.min()), float(mass.max())
    edges = np.linspace(lo, hi, bins + 1)
    if hi == lo:
        return np.zeros(mass.shape, np.int64), edges
    # Against the returned edges, so a bin's label and its members agree; the top edge closes.
    index = np.searchsorted(edges, mass, side="right") - 1
    return np.clip(index, 0, bins - 1).astype(np.int64), edges
