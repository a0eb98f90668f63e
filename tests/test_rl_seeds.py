"""``vo-gym train --seeds``: one model per seed through the benchmark engine's backends."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from vo_gym.cli import main
from vo_gym.rl.seeds import SeedRun, SeedsSummary, Spread, train_seeds


def test_spread_over_seeds() -> None:
    s = Spread.of([1.0, 2.0, 3.0, math.nan])
    assert (s.mean, s.std, s.low, s.high, s.n) == (2.0, 1.0, 1.0, 3.0, 3)
    assert s.format() == "2.00 ± 1.00 (range 1.00–3.00, n=3)"
    assert Spread.of([]).format() == "–"
    assert math.isnan(Spread.of([4.0]).std)
    runs = [SeedRun(k, Path(f"m{k}.zip"), 10, 1.0, float(k), math.nan) for k in (0, 2)]
    lines = SeedsSummary(runs).lines()
    assert lines[-1] == "over 2 seeds: return 1.00 ± 1.41 (range 0.00–2.00, n=2)"
    scored = [
        SeedRun(0, Path("a.zip"), 10, 1.0, 2.0, 0.5, 0.9, 10.0, 100),
        SeedRun(1, Path("b.zip"), 10, math.nan, math.nan, math.nan, 0.7, 12.0, 100),
        SeedRun(2, Path("c.zip"), 10, 1.0, 1.0, math.nan),  # not scored
    ]
    summary = SeedsSummary(scored)
    assert (summary.heldout_success.mean, summary.heldout_success.n) == (0.8, 2)
    lines = summary.lines()
    assert lines[0] == (
        "seed 0: a.zip (10 timesteps, 1.0 s), return 2.00, success 50%; held-out success "
        "90% of 100, time to goal 10.00 s"
    )
    assert lines[1] == (
        "seed 1: b.zip (10 timesteps), last evaluation –; held-out success 70% of 100, "
        "time to goal 12.00 s"
    )
    assert lines[2] == "seed 2: c.zip (10 timesteps, 1.0 s), return 1.00"
    assert lines[-2] == "over 2 seeds: held-out success rate 0.80 ± 0.14 (range 0.70–0.90, n=2)"
    assert lines[-1] == (
        "over 2 seeds: held-out time to goal [s] 11.00 ± 1.41 (range 10.00–12.00, n=2)"
    )


def test_train_seeds_rejects_bad_seeds(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="distinct"):
        train_seeds("ppo", "vo_gym/SCurve-v1", 64, [1, 1], tmp_path)
    with pytest.raises(ValueError, match="at least one"):
        train_seeds("ppo", "vo_gym/SCurve-v1", 64, [], tmp_path)
    assert main(["train", "ppo", "vo_gym/SCurve-v1", "--backend", "ray"]) == 2


@pytest.mark.rl
@pytest.mark.ray
def test_train_two_seeds_on_ray(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    try:
        import ray  # noqa: F401
    except ImportError:
        pytest.fail("this test needs Ray (the [ray] extra: pip install 'vo-gym[ray]')")
    out = tmp_path / "seeds"
    code = main([
        "train", "ppo", "vo_gym/SCurve-v1", "--timesteps", "64", "--seeds", "0", "1",
        "--backend", "ray", "--out", str(out), "--no-progress", "--eval-freq", "64",
        "--eval-episodes", "1", "--checkpoint-freq", "0",
        "--hyperparameters", '{"n_steps": 32, "batch_size": 32, "n_epochs": 1}',
    ])  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    for seed in (0, 1):
        assert (out / f"seed_{seed}" / "model.zip").is_file()
        assert f"seed {seed}: " in text
    assert "over 2 seeds: return " in text
