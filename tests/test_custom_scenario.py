"""The guide's "new scenario in a few lines" (docs/guide/environment.md) works as written."""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import numpy as np


def test_readme_custom_scenario_snippet_runs() -> None:
    guide = (Path(__file__).parents[1] / "docs" / "guide" / "environment.md").read_text()
    block = re.search(r"## A new scenario in a few lines\s+```python\n(.*?)```", guide, re.S)
    assert block is not None
    code = block.group(1).replace("my/TwoWalkers-v0", "test/TwoWalkers-v0")
    namespace: dict = {}
    exec(compile(code, "environment.md", "exec"), namespace)
    try:
        env = gym.make("test/TwoWalkers-v0")
        obs, _ = env.reset(seed=0)
        assert obs["obstacle_mask"].sum() == 2
        for _ in range(10):
            obs, *_ = env.step(np.array([1.0, 0.0], dtype=np.float32))
        table = obs["obstacles"].reshape(-1, 5)
        np.testing.assert_allclose(table[0, :2], [5.0, -3.2], atol=1e-5)
    finally:
        gym.registry.pop("test/TwoWalkers-v0", None)
