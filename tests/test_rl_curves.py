"""Learning curves of a multi-seed run (vo_gym.rl.curves, ``vo-gym rl-curves``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vo_gym.cli import main
from vo_gym.rl.curves import LearningCurve, learning_curves, mean_curve, plot_learning_curves


def _write_log(folder: Path, steps: list[int], returns: list[list[float]], wins=None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    arrays = {
        "timesteps": np.asarray(steps),
        "results": np.asarray(returns, dtype=np.float32),
        "ep_lengths": np.ones((len(steps), len(returns[0])), dtype=np.int32),
    }
    if wins is not None:
        arrays["successes"] = np.asarray(wins, dtype=bool)
    np.savez(folder / "evaluations.npz", **arrays)


def test_curves_read_the_seeds_and_average_over_common_steps(tmp_path: Path) -> None:
    _write_log(
        tmp_path / "seed_2", [10, 20, 30], [[1, 3], [2, 4], [5, 5]], [[1, 0], [1, 1], [0, 0]]
    )
    _write_log(tmp_path / "seed_0", [10, 20], [[0, 0], [4, 6]], [[0, 0], [1, 0]])
    (tmp_path / "seed_7").mkdir()  # a seed still without an evaluation is skipped
    (tmp_path / "notes").mkdir()
    curves = learning_curves(tmp_path)
    assert [c.seed for c in curves] == [0, 2]
    np.testing.assert_array_equal(curves[1].mean_reward, [2.0, 3.0, 5.0])
    np.testing.assert_array_equal(curves[1].success_rate, [0.5, 1.0, 0.0])
    mean = mean_curve(curves)
    # seed 0 stopped early: the mean covers the steps both seeds have
    np.testing.assert_array_equal(mean.timesteps, [10, 20])
    np.testing.assert_array_equal(mean.mean_reward, [1.0, 4.0])
    np.testing.assert_array_equal(mean.success_rate, [0.25, 0.75])


def test_curves_of_a_single_run_and_without_successes(tmp_path: Path) -> None:
    _write_log(tmp_path, [5, 10], [[1.0], [2.0]])
    (curve,) = learning_curves(tmp_path)
    assert curve.seed == -1 and all(math.isnan(x) for x in curve.success_rate)
    with pytest.raises(FileNotFoundError, match=r"evaluations\.npz"):
        learning_curves(tmp_path / "nothing")
    with pytest.raises(ValueError, match="share no evaluation step"):
        mean_curve([curve, LearningCurve(1, np.array([7]), np.ones(1), np.ones(1))])


def test_figure_and_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    run = tmp_path / "run"
    _write_log(run / "seed_0", [10, 20], [[0, 0], [4, 6]], [[0, 0], [1, 0]])
    _write_log(run / "seed_1", [10, 20], [[2, 2], [2, 2]], [[0, 1], [1, 1]])
    fig = plot_learning_curves(run)
    ax_s, ax_r = fig.axes
    # two seeds and their mean on each panel
    assert [line.get_label() for line in ax_r.lines] == ["seed 0", "seed 1", "mean of 2 seeds"]
    np.testing.assert_array_equal(ax_s.lines[2].get_ydata(), [25.0, 75.0])
    np.testing.assert_array_equal(ax_r.lines[2].get_ydata(), [1.0, 3.5])
    assert fig._suptitle.get_text() == "run"
    figure = tmp_path / "figs" / "curves.png"
    assert main(["rl-curves", str(run), "--out", str(figure)]) == 0
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = capsys.readouterr().out.splitlines()
    assert text == [
        "seed 0: 2 evaluations up to 20 steps, last return 5.00, success 50%",
        "seed 1: 2 evaluations up to 20 steps, last return 2.00, success 100%",
        "mean of 2 seeds: 2 evaluations up to 20 steps, last return 3.50, success 75%",
        f"figure: {figure}",
    ]
    assert main(["rl-curves", str(tmp_path / "none"), "--out", str(figure)]) == 2
    assert main(["rl-curves", str(run), "--out", str(tmp_path)]) == 2  # a directory


@pytest.mark.rl
def test_curves_of_a_tiny_multi_seed_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``vo-gym train --seeds`` (local backend, attention policy) then ``rl-curves``."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("matplotlib")
    run = tmp_path / "seeds"
    code = main([
        "train", "ppo", "vo_gym/Crossing-v1", "--policy", "attention", "--timesteps", "128",
        "--seeds", "0", "1", "--jobs", "1", "--out", str(run), "--no-progress",
        "--eval-freq", "64", "--eval-episodes", "1", "--checkpoint-freq", "0",
        "--hyperparameters", '{"n_steps": 64, "batch_size": 64, "n_epochs": 1}',
    ])  # fmt: skip
    assert code == 0
    for seed in (0, 1):
        meta = json.loads((run / f"seed_{seed}" / "model.json").read_text())
        assert meta["policy"] == "attention" and meta["seed"] == seed
    curves = learning_curves(run)
    assert [c.seed for c in curves] == [0, 1]
    for c in curves:
        np.testing.assert_array_equal(c.timesteps, [64, 128])
        assert np.all((c.success_rate >= 0) & (c.success_rate <= 1))
    capsys.readouterr()
    figure = tmp_path / "curves.svg"
    assert main(["rl-curves", str(run), "--out", str(figure)]) == 0
    assert b"<svg" in figure.read_bytes()[:500]
    assert capsys.readouterr().out.splitlines()[-1] == f"figure: {figure}"
    # held-out scores of every seed (best model; written into its metadata)
    assert main(["rl-heldout", str(run), "-n", "2", "--seed", "10000"]) == 0
    text = capsys.readouterr().out.splitlines()
    figures = []
    for seed in (0, 1):
        meta = json.loads((run / f"seed_{seed}" / "best_model.json").read_text())
        held = meta["heldout_eval"]
        assert held["episodes"] == 2 and held["seed"] == 10000 and len(held["outcomes"]) == 2
        figures.append(held["success_rate"])
        assert text[seed].startswith(f"seed {seed}: {run / f'seed_{seed}' / 'best_model.zip'}")
        assert f"held-out success {held['success_rate']:.0%} of 2" in text[seed]
    mean = f"{np.mean(figures):.2f}"
    assert any(line.startswith(f"over 2 seeds: held-out success rate {mean}") for line in text)
    assert main(["rl-heldout", str(tmp_path / "none")]) == 2


def test_step_tick_labels_are_short() -> None:
    from vo_gym.rl.curves import _steps_label

    assert [_steps_label(x) for x in (0, 500, 25000, 150000, 1500000)] == [
        "0", "500", "25k", "150k", "1.5M",
    ]  # fmt: skip
