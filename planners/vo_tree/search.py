"""The global search of Fiorini & Shiller (1998): a tree of avoidance manoeuvres.

A node is the robot's state (position [m], velocity [m/s]) at a time t = kΔ after the
root. Its children are the velocities reachable within Δ (the paper's RV: the disc of
radius ``max_accel · Δ`` [m/s] around the node's velocity, intersected with the speed
disc ``|v| ≤ max_speed``), sampled on a small grid (``2 + grid_rings · grid_angles``
points: the node's own velocity, the reachable velocity closest to full speed toward
the goal, and ``grid_rings`` rings of ``grid_angles`` points, the first ray pointing at
the goal; points beyond top speed are pulled radially onto the speed circle, which
keeps them reachable). Over the interval the velocity ramps linearly from the node's
to the child's (constant acceleration ≤ ``max_accel``), so positions are exact
quadratics. A child is kept only if that motion, sampled ``substeps`` times per
interval, keeps the robot's disc (radius + ``safety_margin``) off every obstacle's
forecast disc, off the static circles and inside the walls: the children that remain
are the paper's RAV restricted to the grid, with the VO truncated at the interval.

The tree is searched to ``depth`` levels by deepening one level at a time (level k
holds every surviving branch of k intervals, so the first level at which a branch
reaches the goal is the one iterative-deepening depth-first search would stop at,
with the same answer; evaluating a whole level at once keeps it in numpy). Cost:

* ``"time"``: the first level with a branch reaching the goal (within
  ``goal_radius``) ends the search; among its branches the earliest arrival wins.
* ``"distance"``: every level to ``depth``; the shortest path to the goal wins;
  branches already longer than it are pruned.

If no branch reaches the goal within ``depth`` levels, the branch of the deepest
surviving level with the least cost-to-go bound wins (elapsed time plus remaining
distance over top speed, or path length plus remaining distance). Branches that end
in the same cell of ``merge_position`` [m] × ``merge_velocity`` [m/s] at a level are
merged, keeping the cheapest, and at most ``max_nodes`` (the cheapest by that bound)
are kept per level. If no child of the root is collision-free, the root child with
the largest worst-case clearance over its interval is returned (``empty=True``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["TreePlan", "TreeProblem", "child_velocities", "search_tree"]

_SPEED_EPS = 1e-9


@dataclass(frozen=True)
class TreeProblem:
    """One search, in world coordinates with time measured from the root [s].

    Attributes:
        position: robot position (2,) [m]. velocity: robot velocity (2,) [m/s].
        goal: (2,) [m]. radius: robot radius plus safety margin [m].
        max_speed: [m/s]. max_accel: [m/s²].
        obstacles: ``f(times (T,)) -> positions (T, H, 2)`` [m] of the moving obstacles.
        obstacle_radii: (H,) [m].
        static_circles: (S, 3) x, y, radius [m].
        bounds: (4,) xmin, ymin, xmax, ymax of the walls [m] (±inf: none).
    """

    position: np.ndarray
    velocity: np.ndarray
    goal: np.ndarray
    radius: float
    max_speed: float
    max_accel: float
    obstacles: Callable[[np.ndarray], np.ndarray]
    obstacle_radii: np.ndarray
    static_circles: np.ndarray
    bounds: np.ndarray


@dataclass(frozen=True)
class TreePlan:
    """The branch a search chose.

    Attributes:
        velocities: (k + 1, 2) [m/s]: the root's velocity, then one per interval.
        positions: (k + 1, 2) [m]: the root's position, then at the end of each interval.
        reaches_goal: the branch ends within ``goal_radius`` of the goal.
        arrival: time from the root to the goal along the branch [s] (inf if it does not
            reach it). length: its path length to the goal or to its end [m].
        empty: no child of the root was collision-free (least-bad child returned).
        levels: levels searched. nodes: nodes evaluated (children generated) [-].
    """

    velocities: np.ndarray
    positions: np.ndarray
    reaches_goal: bool
    arrival: float
    length: float
    empty: bool
    levels: int
    nodes: int


def _limit_speed(v: np.ndarray, v_max: float) -> np.ndarray:
    speed = np.hypot(v[..., 0], v[..., 1])
    return v * np.minimum(1.0, v_max / np.maximum(speed, _SPEED_EPS))[..., None]


def child_velocities(
    velocity: np.ndarray,
    to_goal: np.ndarray,
    reach: float,
    max_speed: float,
    rings: int,
    angles: int,
) -> np.ndarray:
    """Sampled reachable velocities (N, 2 + rings·angles, 2) [m/s] of N nodes.

    ``velocity`` (N, 2) [m/s]; ``to_goal`` (N, 2) the direction to the goal (any length);
    ``reach`` = max_accel · Δ [m/s]. Column 0 is the node's velocity, column 1 the
    reachable velocity closest to ``max_speed`` toward the goal, then the rings.
    Every point lies in the disc of radius ``reach`` around the node's velocity and in
    the speed disc.
    """
    v = _limit_speed(np.asarray(velocity, float).reshape(-1, 2), max_speed)
    d = np.asarray(to_goal, float).reshape(-1, 2)
    dist = np.hypot(d[:, 0], d[:, 1])
    unit = d / np.maximum(dist, _SPEED_EPS)[:, None]
    step = unit * max_speed - v
    size = np.hypot(step[:, 0], step[:, 1])
    toward = v + step * np.minimum(1.0, reach / np.maximum(size, _SPEED_EPS))[:, None]
    phi = np.arctan2(unit[:, 1], unit[:, 0])
    radius = np.arange(1, rings + 1) / rings * reach  # (R,)
    phase = 0.5 * (np.arange(rings) % 2)
    theta = (np.arange(angles)[None, :] + phase[:, None]) * (2.0 * math.pi / angles)  # (R, A)
    ang = phi[:, None, None] + theta[None]  # (N, R, A)
    ring = radius[None, :, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    ring = v[:, None, :] + ring.reshape(v.shape[0], -1, 2)
    out = np.concatenate([v[:, None], toward[:, None], ring], axis=1)
    return _limit_speed(out, max_speed)


def _clearance(samples: np.ndarray, obstacles: np.ndarray, problem: TreeProblem) -> np.ndarray:
    """Worst clearance (N,) [m] of sampled positions (N, K, 2) over the interval: robot
    disc (``problem.radius``) to the obstacles at the same K times (K, H, 2), the static
    circles and the walls; < 0 means contact."""
    worst = np.full(samples.shape[0], np.inf)
    if obstacles.shape[1]:
        diff = samples[:, :, None, :] - obstacles[None]  # (N, K, H, 2)
        gap = np.hypot(diff[..., 0], diff[..., 1]) - problem.obstacle_radii - problem.radius
        worst = np.minimum(worst, gap.min(axis=(1, 2)))
    circles = problem.static_circles
    if circles.shape[0]:
        diff = samples[:, :, None, :] - circles[None, None, :, :2]
        gap = np.hypot(diff[..., 0], diff[..., 1]) - circles[:, 2] - problem.radius
        worst = np.minimum(worst, gap.min(axis=(1, 2)))
    b = problem.bounds
    walls = np.stack(
        [
            samples[..., 0] - b[0],
            samples[..., 1] - b[1],
            b[2] - samples[..., 0],
            b[3] - samples[..., 1],
        ],
        axis=-1,
    )
    worst = np.minimum(worst, walls.min(axis=(1, 2)) - problem.radius)
    return worst


def search_tree(
    problem: TreeProblem,
    interval: float,
    depth: int,
    rings: int,
    angles: int,
    substeps: int,
    goal_radius: float,
    cost: str,
    merge_position: float,
    merge_velocity: float,
    max_nodes: int,
) -> TreePlan:
    """Search the manoeuvre tree of ``problem`` (see the module docstring for the
    method; ``interval`` Δ [s], ``goal_radius`` [m], ``merge_position`` [m],
    ``merge_velocity`` [m/s]; the others are counts). Returns the chosen branch."""
    reach = problem.max_accel * interval
    v_max = problem.max_speed
    s = np.arange(1, substeps + 1) / substeps * interval  # sample times in an interval [s]
    pos = np.asarray(problem.position, float).reshape(1, 2)
    vel = _limit_speed(np.asarray(problem.velocity, float).reshape(1, 2), v_max)
    pos0, vel0 = pos[0].copy(), np.asarray(problem.velocity, float).reshape(2).copy()
    goal = np.asarray(problem.goal, float)
    g_len = np.zeros(1)  # path length so far [m]
    # per level: the children's parent (a kept node of the level above), velocity and
    # end position, and which children were kept as nodes to expand
    levels: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    kept: list[np.ndarray] = []
    best: tuple[float, int, int, float] | None = None  # (cost, level, row, arrival)
    leaf: tuple[int, int] | None = None  # (level, row) of the best unfinished branch
    nodes = 0
    for level in range(1, depth + 1):
        t0 = (level - 1) * interval
        kids = child_velocities(vel, goal - pos, reach, v_max, rings, angles)  # (N, C, 2)
        n, c = kids.shape[:2]
        nodes += n * c
        parent = np.repeat(np.arange(n), c)
        v0 = np.repeat(vel, c, axis=0)
        v1 = kids.reshape(-1, 2)
        p0 = np.repeat(pos, c, axis=0)
        acc = (v1 - v0) / interval
        samples = p0[:, None] + v0[:, None] * s[None, :, None]
        samples = samples + 0.5 * acc[:, None] * (s**2)[None, :, None]  # (M, K, 2)
        obst = np.asarray(problem.obstacles(t0 + s), float).reshape(substeps, -1, 2)
        clear = _clearance(samples, obst, problem)
        steps = np.diff(np.concatenate([p0[:, None], samples], axis=1), axis=1)
        seg = np.hypot(steps[..., 0], steps[..., 1])  # (M, K)
        if level == 1 and not (clear > 0.0).any():
            row = int(np.argmax(clear))
            return TreePlan(
                np.stack([vel[0], v1[row]]),
                np.stack([pos[0], samples[row, -1]]),
                False,
                math.inf,
                float(seg[row].sum()),
                True,
                1,
                nodes,
            )
        levels.append((parent, v1, samples[:, -1]))
        to_goal = np.hypot(samples[..., 0] - goal[0], samples[..., 1] - goal[1])  # (M, K)
        ok = clear > 0.0
        at_goal = to_goal <= goal_radius
        hit = ok & at_goal.any(axis=1)
        first = np.argmax(at_goal, axis=1)  # first sample within the goal radius
        before = np.repeat(g_len, c)
        length = before + np.cumsum(seg, axis=1)[np.arange(seg.shape[0]), first]
        length_end = before + seg.sum(axis=1)
        if hit.any():
            arrival = t0 + s[first]
            key = np.where(hit, arrival if cost == "time" else length, np.inf)
            row = int(np.argmin(key))
            if best is None or key[row] < best[0]:
                best = (float(key[row]), level, row, float(arrival[row]))
            if cost == "time":
                break
        alive = ok & ~hit
        remaining = np.maximum(to_goal[:, -1] - goal_radius, 0.0)
        bound = (t0 + interval + remaining / v_max) if cost == "time" else length_end + remaining
        if best is not None:  # distance: prune branches already no better
            alive &= bound < best[0]
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        if merge_position > 0.0 and merge_velocity > 0.0:
            # merge branches ending in the same (position, velocity) cell: keep the cheapest
            cells = np.concatenate(
                [np.round(samples[idx, -1] / merge_position), np.round(v1[idx] / merge_velocity)],
                axis=1,
            )
            order = np.lexsort((bound[idx], *cells.T[::-1]))
            ordered = cells[order]
            new = np.ones(order.size, bool)
            new[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
            idx = idx[order[new]]
        if idx.size > max_nodes:
            idx = idx[np.argsort(bound[idx], kind="stable")[:max_nodes]]
        idx = np.sort(idx)
        kept.append(idx)
        leaf = (level, int(idx[np.argmin(bound[idx])]))
        pos, vel, g_len = samples[idx, -1], v1[idx], length_end[idx]
    if best is not None:
        _, lvl, row, arrival = best
        reaches = True
    else:
        assert leaf is not None  # level 1 had a collision-free child
        (lvl, row), arrival, reaches = leaf, math.inf, False
    searched = len(levels)
    vels, poss = [], []
    for k in range(lvl - 1, -1, -1):
        parent, v1, end = levels[k]
        vels.append(v1[row])
        poss.append(end[row])
        if k:
            row = int(kept[k - 1][parent[row]])
    vels.append(vel0)
    poss.append(pos0)
    velocities, positions = np.array(vels[::-1]), np.array(poss[::-1])
    if cost == "distance" and best is not None:
        length_out = best[0]
    else:
        path = np.diff(positions, axis=0)
        length_out = float(np.hypot(path[:, 0], path[:, 1]).sum())
    return TreePlan(velocities, positions, reaches, arrival, length_out, False, searched, nodes)
