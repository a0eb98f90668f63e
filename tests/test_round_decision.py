"""docs/diagnostics/round_decision.py: McNemar and the paired time interval, by hand."""

from __future__ import annotations

import json
import sys

import pytest
from _scripts import load_diagnostic


@pytest.fixture(scope="module")
def rule():
    return load_diagnostic("round_decision")


def _episodes(outcomes: str, times: list[float]) -> dict[int, dict]:
    return {
        s: {"seed": s, "outcome": "success" if o == "s" else "collision", "time_to_goal": t}
        for s, (o, t) in enumerate(zip(outcomes, times, strict=True))
    }


def test_mcnemar_counts_the_discordant_seeds_and_their_exact_p(rule) -> None:
    cand = _episodes("ssssssssfs", [1.0] * 10)
    ref = _episodes("sffffffssf", [1.0] * 10)
    # candidate wins on seeds 1-6 and 9 (7), loses on seed 8 (1): p = 2 P(X <= 1 | n = 8)
    assert rule.mcnemar(cand, ref) == (7, 1, pytest.approx(2 * 9 / 256))
    assert rule.mcnemar(ref, ref) == (0, 0, 1.0)


def test_time_difference_is_the_paired_mean_with_its_t_interval(rule) -> None:
    a = _episodes("sssf", [10.0, 12.0, 11.0, 9.0])
    b = _episodes("sss" + "s", [9.0, 10.0, 11.0, 1.0])
    mean, low, high, n = rule.time_difference(a, b)  # pairs: +1, +2, 0 (seed 3 not common)
    assert (mean, n) == (1.0, 3)
    half = 4.302652729749464 * 1.0 / 3**0.5  # t(0.975, 2) * sd / sqrt(n)
    assert (low, high) == (pytest.approx(1.0 - half), pytest.approx(1.0 + half))


def test_the_rule_reads_a_run_directory(rule, tmp_path, caplog) -> None:
    for planner, outcomes in (("vo", "ffff"), ("defaults", "sfff"), ("cand", "ssss")):
        folder = tmp_path / "cell" / planner
        folder.mkdir(parents=True)
        rows = _episodes(outcomes, [5.0, 5.0, 5.0, 5.0]).values()
        (folder / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    sys.argv = ["round_decision.py", str(tmp_path), "--candidate", "cand"]
    with caplog.at_level("INFO"):
        rule.main()
    text = caplog.text
    assert "pooled: 3 won, 0 lost, p = 0.25" in text and "adopted: False" in text


def test_the_time_rule_pools_the_common_successes(rule, tmp_path, caplog) -> None:
    runs = {
        "a": {"vo": ("ssss", [9.0] * 4), "defaults": ("sssf", [10.0, 10.0, 12.0, 10.0])},
        "b": {"vo": ("ss", [9.0] * 2), "defaults": ("ss", [11.0, 11.0])},
    }
    runs["a"]["cand"] = ("ssss", [9.0, 9.5, 11.0, 3.0])  # common pairs: -1, -0.5, -1
    runs["b"]["cand"] = ("ss", [10.0, 10.5])  # -1, -0.5
    for cell, planners in runs.items():
        for planner, (outcomes, times) in planners.items():
            folder = tmp_path / cell / planner
            folder.mkdir(parents=True)
            rows = _episodes(outcomes, times).values()
            (folder / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    sys.argv = ["round_decision.py", str(tmp_path), "--candidate", "cand", "--time"]
    with caplog.at_level("INFO"):
        rule.main()
    text = caplog.text
    # 5 pairs, mean -0.8 s, sd 0.2739: t(0.975, 4) * sd / sqrt(5) = 0.340 s
    assert "pooled: 1 won, 0 lost" in text
    assert "on 5 common successes: -0.800 s [-1.140, -0.460]" in text
    assert "time ratio 0.9259" in text and "adopted: True" in text  # 50 s / 54 s
