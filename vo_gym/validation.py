"""Small helpers that turn a bad value into an error naming the field and its range."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["check_choice", "check_finite_array", "check_int", "check_real", "check_span"]


def _fmt_interval(low: float, high: float, low_open: bool, high_open: bool) -> str:
    left = "(" if low_open or math.isinf(low) else "["
    right = ")" if high_open or math.isinf(high) else "]"
    lo = "-inf" if low == -math.inf else f"{low:g}"
    hi = "inf" if high == math.inf else f"{high:g}"
    return f"{left}{lo}, {hi}{right}"


def check_real(
    name: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``name`` and the range.

    ``low_open``/``high_open`` make the bound exclusive. NaN is always rejected.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a real number in {_fmt_interval(low, high, low_open, high_open)}, "
            f"got {value!r}"
        ) from None
    ok = not math.isnan(x)
    ok = ok and (x > low if low_open else x >= low)
    ok = ok and (x < high if high_open else x <= high)
    if not ok:
        raise ValueError(
            f"{name} must be in {_fmt_interval(low, high, low_open, high_open)}, got {value!r}"
        )
    return x


def check_int(name: str, value: Any, low: int = 0, high: int | None = None) -> int:
    """Return ``value`` as an int in ``[low, high]``, or raise ``ValueError`` naming ``name``."""
    span = f"[{low}, {'inf' if high is None else high}]"
    if isinstance(value, bool) or not _is_number(value) or not float(value).is_integer():
        raise ValueError(f"{name} must be an integer in {span}, got {value!r}")
    x = int(value)
    if x < low or (high is not None and x > high):
        raise ValueError(f"{name} must be an integer in {span}, got {value!r}")
    return x


def _is_number(value: Any) -> bool:
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return True


def check_choice(name: str, value: Any, choices: tuple[str, ...] | list[str]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise ``ValueError`` listing them."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {sorted(choices)}, got {value!r}")
    return value


def check_finite_array(name: str, value: Any, shape: tuple[int | None, ...] | None = None):
    """Return ``value`` as a float64 array, checking that it is finite and of ``shape``.

    ``None`` entries in ``shape`` match any length.
    """
    import numpy as np

    arr = np.asarray(value, dtype=np.float64)
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != n for s, n in zip(shape, arr.shape, strict=True)
        ):
            dims = ["*" if s is None else str(s) for s in shape]
            want = "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got non-finite values (NaN or inf)")
    return arr


def check_span(
    name: str,
    span: Any,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    integer: bool = False,
) -> tuple[float, float]:
    """Validate a (min, max) pair of a scenario config inside [low, high]."""
    try:
        a, b = span
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (min, max) pair, got {span!r}") from None
    if integer:
        a, b = check_int(f"{name}[0]", a, int(low)), check_int(f"{name}[1]", b, int(low))
    else:
        a, b = check_real(f"{name}[0]", a, low, high), check_real(f"{name}[1]", b, low, high)
    if a > b:
        raise ValueError(f"{name} must satisfy min <= max, got {span!r}")
    return a, b
