"""vo_gym.gbm_batch.ViewsOf: views kept while the same array comes, made again for another."""

from __future__ import annotations

import copy
import pickle

import numpy as np

from vo_gym.gbm_batch import ViewsOf

calls: list[np.ndarray] = []  # the arrays _rows made views of


def _rows(array: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    calls.append(array)
    return array[0], array[1]


def test_views_are_made_once_per_array_and_see_its_changes() -> None:
    calls.clear()
    views = ViewsOf(_rows)
    a, b = np.zeros((2, 3)), np.zeros((2, 3))
    first = views(a)
    assert views(a) is first and len(calls) == 1  # the same array: kept
    a[1] = 7.0
    np.testing.assert_array_equal(first[1], [7.0, 7.0, 7.0])  # views of its memory
    other = views(b)
    assert len(calls) == 2 and np.shares_memory(other[0], b)
    assert not np.shares_memory(other[0], a)
    assert views(a) is not first and len(calls) == 3  # a came again after b: made again


def test_pickle_and_copy_leave_the_views_out() -> None:
    calls.clear()
    views = ViewsOf(_rows)
    a = np.arange(6.0).reshape(2, 3)
    views(a)
    for clone in (pickle.loads(pickle.dumps(views)), copy.deepcopy(views), copy.copy(views)):
        rows = clone(a)  # made again, for the caller's own array
        assert np.shares_memory(rows[0], a)
    assert len(calls) == 4
