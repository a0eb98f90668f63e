"""Statistics of an evaluation: Wilson intervals for rates, Student-t intervals for means.

:func:`wilson_interval` and :class:`Rate` for proportions (success, collision, timeout);
:func:`t_quantile`, :func:`mean_interval`, :class:`Interval` and :func:`paired_difference`
for means of per-episode metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vo_gym.validation import check_int, check_real

__all__ = [
    "Interval",
    "Rate",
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


# Two-sided Student-t quantiles t_{(1+c)/2, df}, from scipy.stats.t.ppf (4 decimals), for
# the degrees of freedom in _T_DF; the last column (df = inf) is the normal quantile.
_T_DF = np.array(
    [*range(1, 31), 40, 50, 60, 80, 100, 120, 200, 500, 1000, math.inf], dtype=np.float64
)
_T_TABLE: dict[float, tuple[float, ...]] = {
    0.90: (
        6.3138, 2.9200, 2.3534, 2.1318, 2.0150, 1.9432, 1.8946, 1.8595, 1.8331, 1.8125,
        1.7959, 1.7823, 1.7709, 1.7613, 1.7531, 1.7459, 1.7396, 1.7341, 1.7291, 1.7247,
        1.7207, 1.7171, 1.7139, 1.7109, 1.7081, 1.7056, 1.7033, 1.7011, 1.6991, 1.6973,
        1.6839, 1.6759, 1.6706, 1.6641, 1.6602, 1.6577, 1.6525, 1.6479, 1.6464, 1.6449,
    ),
    0.95: (
        12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
        2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
        2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423,
        2.0211, 2.0086, 2.0003, 1.9901, 1.9840, 1.9799, 1.9719, 1.9647, 1.9623, 1.9600,
    ),
    0.99: (
        63.6567, 9.9248, 5.8409, 4.6041, 4.0321, 3.7074, 3.4995, 3.3554, 3.2498, 3.1693,
        3.1058, 3.0545, 3.0123, 2.9768, 2.9467, 2.9208, 2.8982, 2.8784, 2.8609, 2.8453,
        2.8314, 2.8188, 2.8073, 2.7969, 2.7874, 2.7787, 2.7707, 2.7633, 2.7564, 2.7500,
        2.7045, 2.6778, 2.6603, 2.6387, 2.6259, 2.6174, 2.6006, 2.5857, 2.5808, 2.5758,
    ),
}  # fmt: skip


def t_quantile(df: int, confidence: float = 0.95) -> float:
    """Two-sided Student-t critical value t_{(1+confidence)/2, df}.

    Exact (to 4 decimals) for df ≤ 30 and the tabulated larger df; between table rows it is
    interpolated linearly in 1/df, which is accurate to about 1e-3.

    Raises:
        ValueError: ``df < 1`` or ``confidence`` not one of 0.90, 0.95, 0.99.
    """
    df = check_int("df", df, 1)
    key = min(_T_TABLE, key=lambda c: abs(c - confidence))
    if abs(key - confidence) > 1e-9:
        raise ValueError(f"confidence must be one of {sorted(_T_TABLE)}, got {confidence!r}")
    inv = 1.0 / _T_DF  # decreasing, ends at 0 for df = inf
    return float(np.interp(1.0 / df, inv[::-1], np.asarray(_T_TABLE[key])[::-1]))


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
    :func:`t_quantile` (confidence 0.90, 0.95 or 0.99). Non-finite entries (e.g. the NaN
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
