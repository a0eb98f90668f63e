"""Statistics of an evaluation: Wilson intervals for rates, Student-t intervals for means.

:func:`wilson_interval` and :class:`Rate` for proportions (success, collision, timeout);
:func:`t_quantile`, :func:`mean_interval`, :class:`Interval` and :func:`paired_difference`
for means of per-episode metrics; :class:`Spread` for a handful of values such as one
agent's training seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.stats

from vo_gym.validation import check_int, check_real

__all__ = [
    "Interval",
    "Rate",
    "Spread",
    "mean_interval",
    "paired_difference",
    "t_quantile",
    "wilson_interval",
]


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion ``k / n``.

    The bounds are the two proportions p with |k/n − p| = z·sqrt(p(1 − p)/n); z = 1.96
    gives the 95% interval. Unlike the normal (Wald) interval it stays inside [0, 1] and
    is not empty at k = 0 or k = n.

    Raises:
        ValueError: ``n < 1``, ``k`` outside [0, n], or ``z <= 0``.
    """
    n = check_int("n", n, 1)
    k = check_int("k", k, 0, n)
    z = check_real("z", z, 0.0, low_open=True)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def t_quantile(df: int, confidence: float = 0.95) -> float:
    """Two-sided Student-t critical value t_{(1+confidence)/2, df} (``scipy.stats.t.ppf``).

    Raises:
        ValueError: ``df < 1`` or ``confidence`` outside (0, 1).
    """
    df = check_int("df", df, 1)
    confidence = check_real("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    return float(scipy.stats.t.ppf(0.5 * (1.0 + confidence), df))


@dataclass(frozen=True)
class Interval:
    """A sample mean with its confidence interval.

    Attributes:
        mean: the sample mean (NaN with no samples), in the unit of the samples.
        low, high: the interval's bounds (NaN with fewer than two samples).
        n: number of finite samples used.
    """

    mean: float
    low: float
    high: float
    n: int

    @property
    def half_width(self) -> float:
        """Half the interval's width."""
        return 0.5 * (self.high - self.low)

    def format(self, digits: int = 2) -> str:
        """``"mean ± half"`` (or ``"mean"`` / ``"–"`` when the interval is undefined)."""
        if self.n == 0 or not math.isfinite(self.mean):
            return "–"
        if not math.isfinite(self.half_width):
            return f"{self.mean:.{digits}f}"
        return f"{self.mean:.{digits}f} ± {self.half_width:.{digits}f}"


def mean_interval(x: Any, confidence: float = 0.95) -> Interval:
    """Mean of the finite entries of ``x`` with its Student-t confidence interval.

    mean ± t_{(1+c)/2, n−1} · s / sqrt(n), s the sample standard deviation; see
    :func:`t_quantile` (any confidence in (0, 1)). Non-finite entries (e.g. the NaN
    time-to-goal of a failed episode) are left out and not counted in ``n``.
    """
    arr = np.asarray(x, dtype=np.float64).reshape(-1)
    arr = arr[np.isfinite(arr)]
    n = int(arr.size)
    if n == 0:
        t_quantile(1, confidence)  # validates confidence
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(np.mean(arr))
    if n == 1:
        t_quantile(1, confidence)
        return Interval(mean, math.nan, math.nan, 1)
    half = t_quantile(n - 1, confidence) * float(np.std(arr, ddof=1)) / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n)


def paired_difference(a: Any, b: Any, confidence: float = 0.95) -> Interval:
    """Mean of ``a − b`` over the pairs where both are finite, with its t-interval.

    ``a`` and ``b`` are aligned (same episode / seed at each index).
    """
    x = np.asarray(a, dtype=np.float64).reshape(-1)
    y = np.asarray(b, dtype=np.float64).reshape(-1)
    if x.shape != y.shape:
        raise ValueError(f"a and b must have the same length, got {x.size} and {y.size}")
    return mean_interval(x - y, confidence)


@dataclass(frozen=True)
class Rate:
    """A proportion ``k / n`` with its Wilson 95% interval."""

    rate: float
    low: float
    high: float
    k: int
    n: int

    @classmethod
    def of(cls, k: int, n: int) -> Rate:
        """The rate k/n with its Wilson 95% interval."""
        low, high = wilson_interval(k, n)
        return cls(k / n, low, high, k, n)

    def format(self) -> str:
        """``"96.0% [86.5, 98.9]"``."""
        return f"{100 * self.rate:.1f}% [{100 * self.low:.1f}, {100 * self.high:.1f}]"


@dataclass(frozen=True)
class Spread:
    """Mean, sample standard deviation (ddof 1; NaN for one value) and range of values."""

    mean: float
    std: float
    low: float
    high: float
    n: int

    @classmethod
    def of(cls, values: Sequence[float]) -> Spread:
        """Over the finite values."""
        x = np.asarray(values, dtype=np.float64)
        x = x[np.isfinite(x)]
        if x.size == 0:
            return cls(math.nan, math.nan, math.nan, math.nan, 0)
        std = float(np.std(x, ddof=1)) if x.size > 1 else math.nan
        return cls(float(np.mean(x)), std, float(np.min(x)), float(np.max(x)), int(x.size))

    def format(self, digits: int = 2) -> str:
        """``"1.23 ± 0.45 (range 0.90–1.60, n=3)"``, or ``"–"`` with no value."""
        if self.n == 0:
            return "–"
        std = f" ± {self.std:.{digits}f}" if math.isfinite(self.std) else ""
        return (
            f"{self.mean:.{digits}f}{std} (range {self.low:.{digits}f}–{self.high:.{digits}f}, "
            f"n={self.n})"
        )
