"""numpy's C functions under the public wrappers that the batched hot paths (the native
vector env, its wheel controller and the RL encoding) call many times per step.

:func:`count_nonzero` is the function that ``numpy.count_nonzero`` calls for an array
and no ``axis``: the same count, without the Python wrapper and its dispatch (some
0.1 us a call). Pass it arrays only.
"""

from __future__ import annotations

try:
    from numpy._core._multiarray_umath import count_nonzero
except ImportError:  # pragma: no cover (another numpy's layout)
    from numpy import count_nonzero

__all__ = ["count_nonzero"]
