"""Issue #27: the long commands show a progress bar on stderr (counts, ETA), and
``--quiet`` silences it.

The bars draw only on a terminal, so these tests hand the command a stderr that says it
is one.
"""

from __future__ import annotations

import io
import re
import sys
from pathlib import Path

import pytest

from vo_gym import cli

# tqdm's meter: "n/total [elapsed<remaining, rate]"
METER = re.compile(r"(\d+)/(\d+) \[\d\d:\d\d<\d\d:\d\d")


class Terminal(io.StringIO):
    """A stderr that is a terminal, as far as tqdm can tell."""

    def isatty(self) -> bool:
        return True


def _run(monkeypatch: pytest.MonkeyPatch, argv: list[str]) -> tuple[int, str]:
    err = Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    code = cli.main(argv)
    return code, err.getvalue()


def _final_count(err: str) -> tuple[int, int]:
    counts = METER.findall(err)
    assert counts, err
    done, total = counts[-1]
    return int(done), int(total)


SUITE = ["benchmark", "run", "smoke", "-n", "1", "--cells", "scurve", "--planners", "vo"]
CROWDNAV = ["experiment", "crowdnav", "-n", "2", "--planners", "straight", "-j", "1"]


def test_benchmark_run_shows_a_bar_with_counts_and_eta(monkeypatch, tmp_path: Path) -> None:
    code, err = _run(monkeypatch, [*SUITE, "--out", str(tmp_path / "s")])
    assert code == 0, err
    assert "suite smoke" in err
    assert _final_count(err) == (1, 1)  # the reference only: one cell, one seed


def test_benchmark_run_quiet_draws_no_bar(monkeypatch, tmp_path: Path) -> None:
    code, err = _run(monkeypatch, [*SUITE, "--out", str(tmp_path / "s"), "--quiet"])
    assert code == 0, err
    assert err == ""


def test_experiment_crowdnav_shows_a_bar_over_every_case(monkeypatch) -> None:
    code, err = _run(monkeypatch, CROWDNAV)
    assert code == 0, err
    assert "crowdnav" in err and "case" in err
    assert _final_count(err) == (4, 4)  # 1 planner x 2 scenes x 2 cases


def test_experiment_crowdnav_quiet_draws_no_bar(monkeypatch) -> None:
    code, err = _run(monkeypatch, [*CROWDNAV, "-q"])
    assert code == 0, err
    assert err == ""


def test_crowdnav_bar_counts_the_chunks_of_two_workers(monkeypatch) -> None:
    from vo_gym.experiments import crowdnav

    monkeypatch.setattr(crowdnav, "_CHUNK", 1)
    err = Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    rows_seen: list[str] = []
    rows = crowdnav.run_crowdnav(
        planners=["straight"],
        scenes=["square_crossing", "circle_crossing"],
        cases=3,
        n_jobs=2,
        on_row=lambda row: rows_seen.append(row.scene),
    )
    assert _final_count(err.getvalue()) == (6, 6)
    assert rows_seen == [r.scene for r in rows] == ["square_crossing", "circle_crossing"]


def test_crowdnav_progress_as_a_row_callback_still_works_with_a_warning() -> None:
    from vo_gym.experiments import crowdnav

    seen: list[str] = []
    with pytest.warns(DeprecationWarning, match="on_row"):
        crowdnav.run_crowdnav(
            planners=["straight"], scenes=["square_crossing"], cases=1, progress=seen.append
        )
    assert len(seen) == 1
