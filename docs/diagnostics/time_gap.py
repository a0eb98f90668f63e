"""Where a planner's time on the common successes goes against a reference: a longer
path or a slower pace.

For every seed both planners reach the goal on, with path lengths L [m], times to goal
t [s] and mean speeds u = L / t [m/s], the candidate's extra time splits exactly into

    t_c − t_r = (L_c − L_r) / u_c  +  L_r · (1 / u_c − 1 / u_r),
                   detour               pace

the time of its extra path at its own pace, and the time it would take over the
reference's path at its own pace instead of the reference's. Each term is reported as
a mean over the seeds with its 95% t-interval (:func:`vo_gym.evaluation.stats.mean_interval`),
and so is the whole gap, split by the reference's closest approach (``min_clearance``)
below and above ``--close`` (VO-MPC's ``safety_margin``, 0.1 m by default): how much of
the gap lies on the seeds the reference gets through by a close pass. And the gap split
by the candidate's extra path: the seeds where it drove more than ``--detour`` (2 m by
default) farther than the reference (a loop or a ride along with the people), with
their share of the summed gap, and the mean gap on the others.

Run: python docs/diagnostics/time_gap.py RUN_DIR [--cell crowd-gbm]
     [--candidate vo-mpc] [--reference vo] [--close 0.1] [--detour 2.0]
where RUN_DIR is a ``vo-gym benchmark run ... --out RUN_DIR`` directory (its
``CELL/PLANNER/episodes.jsonl``). Units: metres, seconds.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
from round_decision import load

from vo_gym.evaluation.stats import Interval, mean_interval

log = logging.getLogger("time_gap")


def common_successes(a: dict[int, Any], b: dict[int, Any]) -> list[int]:
    """The seeds both ``a`` and ``b`` reach the goal on, in order."""
    return sorted(s for s in a.keys() & b.keys() if a[s]["outcome"] == b[s]["outcome"] == "success")


def split(cand: dict[int, Any], ref: dict[int, Any], seeds: list[int]) -> dict[str, np.ndarray]:
    """Per seed of ``seeds``: the time gap t_c − t_r [s], its detour and pace terms [s]
    (module docstring; they sum to the gap), the path lengths [m] and the mean speeds
    [m/s] of both."""
    t_c = np.array([cand[s]["time_to_goal"] for s in seeds], dtype=np.float64)
    t_r = np.array([ref[s]["time_to_goal"] for s in seeds], dtype=np.float64)
    l_c = np.array([cand[s]["path_length"] for s in seeds], dtype=np.float64)
    l_r = np.array([ref[s]["path_length"] for s in seeds], dtype=np.float64)
    u_c, u_r = l_c / t_c, l_r / t_r
    return {
        "gap": t_c - t_r,
        "detour": (l_c - l_r) / u_c,
        "pace": l_r * (1.0 / u_c - 1.0 / u_r),
        "length_c": l_c,
        "length_r": l_r,
        "speed_c": u_c,
        "speed_r": u_r,
    }


def by_clearance(
    ref: dict[int, Any], seeds: list[int], gap: np.ndarray, close: float
) -> tuple[Interval, Interval]:
    """The gap's mean and interval on the seeds where the reference came closer than
    ``close`` [m] to an obstacle, and on the others."""
    near = np.array([ref[s]["min_clearance"] < close for s in seeds], dtype=bool)
    return mean_interval(gap[near]), mean_interval(gap[~near])


def by_detour(parts: dict[str, np.ndarray], detour: float) -> tuple[int, float, Interval]:
    """Of :func:`split`'s seeds: how many the candidate drove more than ``detour`` [m]
    farther on, their summed gap [s], and the gap's mean and interval on the others."""
    long = parts["length_c"] - parts["length_r"] > detour
    return int(long.sum()), float(parts["gap"][long].sum()), mean_interval(parts["gap"][~long])


def _fmt(d: Interval) -> str:
    if d.n < 2 or math.isnan(d.low):
        return f"{d.mean:+.2f} (n={d.n})"
    return f"{d.mean:+.2f} [{d.low:+.2f}, {d.high:+.2f}] (n={d.n})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--cell", default="crowd-gbm")
    parser.add_argument("--candidate", default="vo-mpc")
    parser.add_argument("--reference", default="vo")
    parser.add_argument("--close", type=float, default=0.1, help="[m] a close pass")
    parser.add_argument("--detour", type=float, default=2.0, help="[m] a long detour")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    cand = load(args.run, args.cell, args.candidate)
    ref = load(args.run, args.cell, args.reference)
    seeds = common_successes(cand, ref)
    if len(seeds) < 2:
        raise SystemExit(f"{len(seeds)} common successes in {args.cell}: nothing to split")
    parts = split(cand, ref, seeds)
    log.info(
        f"{args.cell}: {args.candidate} against {args.reference}, {len(seeds)} common successes"
    )
    for name in ("length_c", "length_r", "speed_c", "speed_r"):
        unit = "m" if name.startswith("length") else "m/s"
        who = args.candidate if name.endswith("_c") else args.reference
        log.info(f"  mean {name.split('_')[0]} of {who}: {parts[name].mean():.3f} {unit}")
    for name in ("gap", "detour", "pace"):
        log.info(f"  {name:6} [s]: {_fmt(mean_interval(parts[name]))}")
    near, far = by_clearance(ref, seeds, parts["gap"], args.close)
    log.info(f"  gap where {args.reference} passed closer than {args.close} m: {_fmt(near)}")
    log.info(f"  gap on the other common successes: {_fmt(far)}")
    count, summed, rest = by_detour(parts, args.detour)
    log.info(
        f"  {count} seeds with a path over {args.detour} m longer: summed gap {summed:+.2f} s "
        f"of {parts['gap'].sum():+.2f} s; mean gap on the other seeds {_fmt(rest)}"
    )


if __name__ == "__main__":
    main()
