"""The highway experiment's verdicts on the paper's time ordering."""

from __future__ import annotations

import math

import pytest

from vo_gym.experiments.highway import SAME_TIME, ordering_holds


def test_the_paper_s_own_numbers_satisfy_its_ordering() -> None:
    got = ordering_holds({"global": 3.5, "mv": 3.56, "mvtg": 5.31, "tg": 6.07})
    assert got == {"global≈MV": True, "MV<MV+TG": True, "MV+TG<TG": True, "ordering": True}


@pytest.mark.parametrize(
    ("times", "broken"),
    [
        ({"global": 3.5, "mv": 3.5 * (1 + 2 * SAME_TIME), "mvtg": 5.0, "tg": 6.0}, "global≈MV"),
        ({"global": 3.5, "mv": 3.5, "mvtg": 3.5, "tg": 6.0}, "MV<MV+TG"),
        ({"global": 3.5, "mv": 3.5, "mvtg": 6.0, "tg": 5.0}, "MV+TG<TG"),
        ({"global": 3.5, "mv": 3.5, "mvtg": 5.0, "tg": math.nan}, "MV+TG<TG"),
        ({"global": math.nan, "mv": 3.5, "mvtg": 5.0, "tg": 6.0}, "global≈MV"),
    ],
)
def test_each_broken_relation_breaks_the_ordering(times, broken) -> None:
    got = ordering_holds(times)
    assert not got[broken] and not got["ordering"]
    assert all(v for k, v in got.items() if k not in (broken, "ordering"))


def test_within_five_percent_is_the_same_time() -> None:
    assert ordering_holds({"global": 4.0, "mv": 4.19, "mvtg": 5.0, "tg": 6.0})["global≈MV"]
    assert not ordering_holds({"global": 4.0, "mv": 4.21, "mvtg": 5.0, "tg": 6.0})["global≈MV"]
