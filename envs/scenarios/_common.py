"""Small helpers shared by the scenario generators."""

from __future__ import annotations

import numpy as np

__all__ = ["clear_of"]


def clear_of(points: np.ndarray, radii: np.ndarray, centres: np.ndarray, margin: float) -> bool:
    """True if every disc (points (H,2), radii (H,)) is ``margin`` [m] clear of each centre."""
    if points.size == 0:
        return True
    d = np.linalg.norm(points[:, None, :] - np.asarray(centres, float)[None, :, :], axis=-1)
    return bool(np.all(d - radii[:, None] >= margin))
