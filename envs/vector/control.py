"""The batch's cached ``math`` functions (:class:`MathCache`).

:class:`MathCache` is :class:`vo_gym.gbm.CachedMath` for several functions of one array
at once, compared once per call. The bit-equality tests of ``tests/test_vector.py`` hold
it, and the batch wheel controller (:class:`vo_gym.gbm.BatchWheelController`), to the
single env.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["MathCache"]


class MathCache:
    """``math`` functions of the entries of contiguous float64 arrays, recomputed only
    for the entries whose bits changed since the last call (the same floats as calling
    them entry by entry: each function is deterministic, and a key of the raw bits tells
    -0.0 from 0.0).

    Args:
        *fns: functions of as many floats as the calls pass arrays, e.g. ``math.cos``
            and ``math.sin`` (of one array) or ``math.hypot`` (of two).
    """

    def __init__(self, *fns: Callable[..., float]) -> None:
        self.fns = fns
        self._keys: list[np.ndarray] = []
        self._values: tuple[np.ndarray, ...] = ()
        self._raw = b""  # the arguments' bytes at the last call

    def __call__(self, *xs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Each function of the entries of ``xs`` (C-contiguous float64 arrays of one
        shape), one array of that shape per function: the cache's own arrays, valid
        until the next call (which may change them in place); do not write to them."""
        raw = xs[0].tobytes() if len(xs) == 1 else b"".join([x.tobytes() for x in xs])
        if raw == self._raw and xs[0].shape == self._values[0].shape:
            return self._values  # the same bits as at the last call (one memcmp)
        self._raw = raw
        flats = [x.reshape(-1) for x in xs]
        keys = [flat.view(np.int64) for flat in flats]
        if not self._keys or keys[0].shape != self._keys[0].shape:
            self._keys = [key.copy() for key in keys]
            entries = [flat.tolist() for flat in flats]
            size, shape = flats[0].size, xs[0].shape
            self._values = tuple(
                np.fromiter(map(fn, *entries), np.float64, size).reshape(shape) for fn in self.fns
            )
            return self._values
        changed = keys[0] != self._keys[0]
        for key, old in zip(keys[1:], self._keys[1:], strict=True):
            changed |= key != old
        where = changed.nonzero()[0]
        if where.size:
            entries = [flat[where].tolist() for flat in flats]
            for fn, values in zip(self.fns, self._values, strict=True):
                values.reshape(-1)[where] = list(map(fn, *entries))
            for key, old in zip(keys, self._keys, strict=True):
                old[where] = key[where]
        return self._values
