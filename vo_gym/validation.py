"""Small helpers that turn a bad value into an error naming the field and its range."""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

__all__ = [
    "check_choice",
    "check_finite_array",
    "check_int",
    "check_measurements",
    "check_names",
    "check_real",
    "check_span",
    "replace_fields",
]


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
    """Return ``value`` as a Python float, or raise ``ValueError`` naming ``name`` and the range.

    Only real numbers are accepted (Python or numpy ints and floats, 0-d numeric
    arrays): ``bool``, ``str`` and other objects are refused even if ``float()``
    could convert them. ``low_open``/``high_open`` make the bound exclusive. NaN is
    always rejected.
    """
    span = _fmt_interval(low, high, low_open, high_open)
    x = _as_real(name, value, f"a real number in {span}")
    ok = not math.isnan(x)
    ok = ok and (x > low if low_open else x >= low)
    ok = ok and (x < high if high_open else x <= high)
    if not ok:
        raise ValueError(f"{name} must be in {span}, got {value!r}")
    return x


def check_int(name: str, value: Any, low: int = 0, high: int | None = None) -> int:
    """Return ``value`` as a Python int in ``[low, high]``, or raise ``ValueError`` naming ``name``.

    Integral floats (``3.0``) are accepted; ``bool``, ``str`` and other non-numbers are not.
    """
    span = f"[{low}, {'inf' if high is None else high}]"
    what = f"an integer in {span}"
    if isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_):
        x = int(value)
    else:
        f = _as_real(name, value, what)
        if not f.is_integer():
            raise ValueError(f"{name} must be {what}, got {value!r}")
        x = int(f)
    if x < low or (high is not None and x > high):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return x


def _as_real(name: str, value: Any, what: str) -> float:
    """``value`` as a float if it is a real number (not a bool or a string), else raise."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value[()]
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be {what}, got {type(value).__name__} {value!r}")
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        raise ValueError(f"{name} must be {what}, got {_short(value)}") from None


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to about ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_choice(name: str, value: Any, choices: tuple[str, ...] | list[str]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise ``ValueError`` listing them."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {sorted(choices)}, got {value!r}")
    return value


def check_finite_array(
    name: str, value: Any, shape: tuple[int | None, ...] | None = None
) -> np.ndarray:
    """Return ``value`` as a float64 array, checking that it is finite and of ``shape``.

    ``None`` entries in ``shape`` match any length. Strings, bools and Python ints
    beyond the float range are refused with ``ValueError`` naming ``name``.
    """
    try:
        raw = np.asarray(value)
    except ValueError:  # a ragged nesting
        raise ValueError(f"{name} must be an array of real numbers, got {_short(value)}") from None
    if raw.dtype.kind not in "iuf":
        raise ValueError(
            f"{name} must be an array of real numbers (not strings, bools or numbers "
            f"beyond the float range), got {_short(value)}"
        )
    arr = raw.astype(np.float64, copy=False)
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != n for s, n in zip(shape, arr.shape, strict=True)
        ):
            dims = ["*" if s is None else str(s) for s in shape]
            want = "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.isfinite(arr).all():  # (the method: without np.all's wrapper)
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
    """Return a (min, max) pair of a scenario config inside [low, high] as Python numbers.

    With ``integer`` both ends are ints (``high`` bounds them too, when finite).
    Raises ``ValueError`` naming ``name``.
    """
    try:
        a, b = span
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (min, max) pair, got {span!r}") from None
    if integer:
        top = None if math.isinf(high) else int(high)
        a, b = check_int(f"{name}[0]", a, int(low), top), check_int(f"{name}[1]", b, int(low), top)
    else:
        a, b = check_real(f"{name}[0]", a, low, high), check_real(f"{name}[1]", b, low, high)
    if a > b:
        raise ValueError(f"{name} must satisfy min <= max, got {span!r}")
    return a, b


def check_measurements(
    ids: Any, mask: Any, positions: Any, velocities: Any, radii: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Check K slots of obstacle measurements and keep the valid ones.

    Args:
        ids: (K,) integer identities, unique among the valid slots.
        mask: (K,) validity, nonzero where the slot holds an obstacle.
        positions: (K, 2) [m]; velocities: (K, 2) [m/s]; radii: (K,) [m], >= 0.

    Returns:
        The valid slots' ids (int64), positions, velocities and radii (float64).

    Raises:
        ValueError: naming the field (shape, dtype, finiteness, sign, uniqueness).
    """
    ids = np.asarray(ids)
    if ids.ndim != 1:
        raise ValueError(f"ids must have shape (K,), got {ids.shape}")
    k = ids.shape[0]
    if k and not np.issubdtype(ids.dtype, np.integer):
        raise ValueError(f"ids must be integers, got dtype {ids.dtype}")
    arrays = {"mask": mask, "positions": positions, "velocities": velocities, "radii": radii}
    shapes = {"mask": (k,), "positions": (k, 2), "velocities": (k, 2), "radii": (k,)}
    arrays = {name: np.asarray(a) for name, a in arrays.items()}
    for name, a in arrays.items():
        if a.shape != shapes[name]:
            raise ValueError(f"{name} must have shape {shapes[name]} (K={k} slots), got {a.shape}")
    valid = arrays["mask"].astype(bool)
    every = bool(valid.all())
    checked = []
    for name in ("positions", "velocities", "radii"):
        a = arrays[name] if every else arrays[name][valid]
        if a.dtype != np.float64 or not np.isfinite(a).all():
            a = check_finite_array(name, a)  # converts, or raises naming the field
        checked.append(a)
    positions, velocities, radii = checked
    if (radii < 0.0).any():
        raise ValueError("radii must be in [0, inf), got a negative value")
    ids = (ids if every else ids[valid]).astype(np.int64)
    if len(set(ids.tolist())) != len(ids):
        raise ValueError(f"ids must be unique among valid slots, got {ids.tolist()}")
    return ids, positions, velocities, radii


def check_names(fields_of: Any, names: Iterable[str], what: str, noun: str = "option") -> None:
    """Refuse any of ``names`` that is no field of the dataclass (or instance) ``fields_of``.

    Raises:
        ValueError: "unknown {what} {noun}(s) [...]; allowed: [...]".
    """
    known = {f.name for f in dataclasses.fields(fields_of)}
    unknown = sorted(set(names) - known)
    if unknown:
        raise ValueError(f"unknown {what} {noun}(s) {unknown}; allowed: {sorted(known)}")


def replace_fields(base: Any, options: Mapping[str, Any], what: str, noun: str = "option") -> Any:
    """The frozen dataclass ``base`` with the fields ``options`` names replaced (``base``
    itself when there are none), the names checked first (:func:`check_names`)."""
    check_names(base, options, what, noun)
    return dataclasses.replace(base, **options) if options else base
