"""Progress bars of the long runs (suites, experiments): tqdm on stderr, counts and ETA.

Library functions take a ``progress`` flag and draw through :func:`progress_bar`; the
command line decides (``--quiet`` turns it off). A bar is drawn only when stderr is a
terminal, so logs, pipes and CI output get no carriage-return noise.
"""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str, enabled: bool = True, unit: str = "ep") -> Any:
    """A tqdm bar over ``total`` items of ``unit`` on stderr: ``desc: 40%|███ | 40/100
    [00:10<00:15, 4.00ep/s]`` (done/total, elapsed<ETA, rate).

    Args:
        total: the number of items the run will do.
        desc: what runs (the bar's label).
        enabled: False draws nothing (``--quiet``); True draws when stderr is a terminal.
        unit: what an item is ("ep" episodes, "case" test cases).

    Returns:
        The ``tqdm`` object: call ``update(n)`` as items finish and ``close()`` at the end
        (it is also a context manager).
    """
    from tqdm import tqdm

    # disable=None: tqdm draws only when the stream is a terminal
    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        disable=None if enabled else True,
        dynamic_ncols=True,
    )
