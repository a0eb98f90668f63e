"""The batch's cached ``math`` functions (:class:`MathCache`).

:class:`MathCache` is :class:`vo_gym.gbm_batch.CachedMath` for several functions of one array
at once, compared once per call. The bit-equality tests of ``tests/test_vector.py`` hold
it, and the batch wheel controller (:class:`vo_gym.gbm_batch.BatchWheelController`), to the
single env.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from itertools import repeat
from typing import Any

import numpy as np

from vo_gym.gbm_batch import count_nonzero

__all__ = ["MathCache"]


class MathCache:
    """``math`` functions of the entries of contiguous float64 arrays, recomputed only
    for the entries whose bits changed since the last call (the same floats as calling
    them entry by entry: each function is deterministic, and a key of the raw bits tells
    -0.0 from 0.0).

    After a call at which every entry changed (as in training, where every robot
    moves), the next calls recompute every entry that did not keep all its bits without
    the entry-by-entry comparison, which again runs every :attr:`PROBE`-th call: the
    same floats (a recomputed entry is its function's value), fewer numpy calls.

    Args:
        *fns: functions of as many floats as the calls pass arrays, e.g. ``math.cos``
            and ``math.sin`` (of one array) or ``math.hypot`` (of two); or (function,
            constant, ...) tuples, whose function also takes the constants after those
            floats, e.g. ``(math.remainder, math.tau)`` (mapped in C, where a Python
            wrapper would cost a call per entry).
    """

    PROBE = 8
    """Every how many calls a cache that found every entry changed compares again."""

    def __init__(self, *fns: Callable[..., float] | tuple[Any, ...]) -> None:
        self.fns = fns
        self._calls = [fn if isinstance(fn, tuple) else (fn,) for fn in fns]
        self._values: tuple[np.ndarray, ...] = ()
        self._raw = b""  # the arguments' bytes at the last call
        self._shape: tuple[int, ...] | None = None  # their shape
        self._unseen = 0  # calls left before the next entry-by-entry comparison

    def __call__(self, *xs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Each function of the entries of ``xs`` (C-contiguous float64 arrays of one
        shape), one array of that shape per function: the cache's own arrays, valid
        until the next call (which may change them in place or replace them); do not
        write to them."""
        first = xs[0]
        raw = first.tobytes() if len(xs) == 1 else b"".join([x.tobytes() for x in xs])
        shape = first.shape
        if raw == self._raw and shape == self._shape:
            return self._values  # the same bits as at the last call (one memcmp)
        last, self._raw = self._raw, raw
        size = first.size
        where = None  # the entries to recompute; None: all
        if shape != self._shape:
            self._shape = shape
            self._unseen = 0
        elif self._unseen:  # every entry changed a few calls ago: recompute them all
            self._unseen -= 1
        else:
            # the entries whose bits changed in some argument (the bytes as int64 keys)
            changed = np.frombuffer(raw, np.int64) != np.frombuffer(last, np.int64)
            if len(xs) > 1:
                for k in range(1, len(xs)):  # (an "or" of the arguments' slices: cheaper
                    # than logical_or.reduce of so few)
                    changed[:size] |= changed[k * size : (k + 1) * size]
                changed = changed[:size]
            if count_nonzero(changed) != size:
                where = changed.nonzero()[0]
            else:
                self._unseen = self.PROBE - 1
        if where is None:
            flat = first.ndim == 1
            entries = [x.tolist() if flat else x.reshape(-1).tolist() for x in xs]
            values = [np.fromiter(_mapped(call, entries), np.float64, size) for call in self._calls]
            self._values = tuple(values) if flat else tuple(v.reshape(shape) for v in values)
            return self._values
        entries = [x.reshape(-1)[where].tolist() for x in xs]
        for call, values in zip(self._calls, self._values, strict=True):
            values.reshape(-1)[where] = list(_mapped(call, entries))
        return self._values


def _mapped(call: tuple[Any, ...], entries: list[list[float]]) -> Iterator[float]:
    """``call[0]`` of each entry (one float from each list of ``entries``) and the
    constants ``call[1:]``, mapped in C."""
    if len(call) == 1:
        return map(call[0], *entries)
    size = len(entries[0])
    return map(call[0], *entries, *(repeat(c, size) for c in call[1:]))
