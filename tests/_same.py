"""Exact equality of nested step outputs (observations, infos), for the bit-equality tests."""

from __future__ import annotations

from typing import Any

import numpy as np


def assert_same(a: Any, b: Any, path: str = "") -> None:
    """Equal structure, dtypes and values, exactly: dicts key by key, object arrays entry
    by entry (an entry a dict, an array or a scalar). ``path`` names the place in
    failures."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, sorted(a), sorted(b))
        for key in a:
            assert_same(a[key], b[key], f"{path}/{key}")
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, (path, a.shape, b.shape, a.dtype, b.dtype)
    if a.dtype == object:
        for x, y in zip(a.tolist(), b.tolist(), strict=True):
            if isinstance(x, dict):
                assert_same(x, y, f"{path}[]")
            elif isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
                assert np.array_equal(x, y), (path, x, y)
            else:
                assert x == y, (path, x, y)
        return
    assert np.array_equal(a, b), (path, a, b)
