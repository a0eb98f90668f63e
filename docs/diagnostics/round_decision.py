"""Issue 26's decision rules for a pre-registered suite round (rounds 9 to 12), applied to
a run's per-seed episodes.

For a candidate against the reference (VO-MPC's defaults) and classic VO, per cell:
McNemar's exact test of the paired successes (candidate against reference), and the
paired 95% t-intervals of the time on the common successes (reference − VO, candidate −
VO, candidate − reference). Then the rule: (1) out if some cell's success is
significantly lower; (2) out if, in a cell where the reference is faster than VO
(interval below 0), the candidate is not; (3) it helps if, pooled, it wins more seeds
than it loses with p < 0.05.

With ``--time`` (round 12's rule, for a candidate meant to save time): (1) as above;
(2) out if, pooled, it loses more seeds than it wins with p < 0.05; (3) it helps if the
pooled paired 95% t-interval of candidate − reference on the common successes lies
below 0.

Run: python docs/diagnostics/round_decision.py RUN_DIR [--candidate gbm-model]
     [--reference defaults] [--vo vo] [--time]
where RUN_DIR is a ``vo-gym benchmark run ... --out RUN_DIR`` directory (its
``CELL/PLANNER/episodes.jsonl``). Units: seconds.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.evaluation.compare import mcnemar_exact
from vo_gym.evaluation.stats import paired_difference

log = logging.getLogger("round_decision")


def load(run: Path, cell: str, planner: str) -> dict[int, dict[str, Any]]:
    """The episodes of ``planner`` in ``cell``, by seed."""
    lines = (run / cell / planner / "episodes.jsonl").read_text(encoding="utf-8").splitlines()
    return {row["seed"]: row for row in map(json.loads, lines)}


def mcnemar(a: dict[int, Any], b: dict[int, Any]) -> tuple[int, int, float]:
    """Seeds ``a`` succeeds on and ``b`` fails (wins), the reverse (losses), and the exact
    two-sided p-value (:func:`vo_gym.evaluation.compare.mcnemar_exact`)."""
    ok = {s: a[s]["outcome"] == "success" for s in a}
    ref = {s: b[s]["outcome"] == "success" for s in b}
    wins = sum(ok[s] and not ref[s] for s in ok)
    losses = sum(ref[s] and not ok[s] for s in ok)
    return wins, losses, mcnemar_exact(wins, losses)[0]


def times(x: dict[int, Any], seeds: list[int]) -> list[float]:
    """The time to goal of each of ``seeds`` in ``x`` [s], NaN where it failed."""
    return [x[s]["time_to_goal"] if x[s]["outcome"] == "success" else math.nan for s in seeds]


def time_difference(a: dict[int, Any], b: dict[int, Any]) -> tuple[float, float, float, int]:
    """Mean of a − b over the common successes [s], its 95% t-interval, and the count
    (:func:`vo_gym.evaluation.stats.paired_difference`; a failure's time is NaN)."""
    d = paired_difference(times(a, list(a)), times(b, list(a)))
    return d.mean, d.low, d.high, d.n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--candidate", default="gbm-model")
    parser.add_argument("--reference", default="defaults")
    parser.add_argument("--vo", default="vo")
    parser.add_argument("--time", action="store_true", help="round 12's rule: time saved")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    cells = sorted(p.name for p in args.run.iterdir() if p.is_dir())
    wins = losses = 0
    pooled_cand: list[float] = []  # every cell's times [s], NaN where it failed
    pooled_ref: list[float] = []
    worse: list[str] = []
    lost_lead: list[str] = []
    head = f"{'cell':24} {'vo':>6} {'ref':>6} {'cand':>6}  w/l   p"
    log.info(head + "      ref−vo [s]      cand−vo [s]     cand−ref [s]")
    for cell in cells:
        vo = load(args.run, cell, args.vo)
        ref = load(args.run, cell, args.reference)
        cand = load(args.run, cell, args.candidate)
        w, lost, p = mcnemar(cand, ref)
        wins, losses = wins + w, losses + lost
        pooled_cand += times(cand, list(cand))
        pooled_ref += times(ref, list(cand))
        if lost > w and p < 0.05:
            worse.append(cell)
        rv, cv, cr = time_difference(ref, vo), time_difference(cand, vo), time_difference(cand, ref)
        if rv[2] < 0.0 and not cv[2] < 0.0:
            lost_lead.append(cell)
        rate = [np.mean([r["outcome"] == "success" for r in x.values()]) for x in (vo, ref, cand)]
        log.info(
            f"{cell:24} {rate[0]:6.3f} {rate[1]:6.3f} {rate[2]:6.3f}  {w:>2}/{lost:<2} {p:.3f}"
            + "".join(f"  {m:+.2f} [{lo:+.2f},{hi:+.2f}]" for m, lo, hi, _ in (rv, cv, cr))
        )
    pooled = mcnemar_exact(wins, losses)[0]
    log.info(f"pooled: {wins} won, {losses} lost, p = {pooled:.4g}")
    log.info(f"rule 1, significantly worse in: {', '.join(worse) or 'no cell'}")
    if args.time:
        d = paired_difference(pooled_cand, pooled_ref)
        both = ~(np.isnan(pooled_cand) | np.isnan(pooled_ref))
        ratio = np.sum(np.asarray(pooled_cand)[both]) / np.sum(np.asarray(pooled_ref)[both])
        worse_pooled = losses > wins and pooled < 0.05
        log.info(f"rule 2, significantly worse pooled: {worse_pooled}")
        faster = d.high < 0.0
        log.info(
            f"rule 3, candidate − reference on {d.n} common successes: {d.mean:+.3f} s "
            f"[{d.low:+.3f}, {d.high:+.3f}] (time ratio {ratio:.4f}); faster: {faster}; "
            f"adopted: {faster and not worse and not worse_pooled}"
        )
        return
    log.info(f"rule 2, loses the lead over VO in: {', '.join(lost_lead) or 'no cell'}")
    helps = wins > losses and pooled < 0.05 and not worse and not lost_lead
    log.info(f"rule 3, helps pooled: {wins > losses and pooled < 0.05}; adopted: {helps}")


if __name__ == "__main__":
    main()
