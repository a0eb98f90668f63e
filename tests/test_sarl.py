"""SARL's rules without torch: the action set, the joint state's rotation, the
constant-velocity lookahead and CrowdNav's reward (planners/sarl/core.py), the training
settings' checks (vo_gym/rl/sarl), and that none of it needs torch."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from planners.sarl import RewardConfig, action_set, crowdnav_reward, lookahead, rotate
from vo_gym.rl.sarl import SARLTrainConfig, crowdnav_step_reward, discounted_returns


def test_action_set_is_crowdnavs_formula() -> None:
    acts = action_set(1.0)
    assert acts.shape == (81, 2)
    np.testing.assert_array_equal(acts[0], [0.0, 0.0])
    for j in range(16):
        theta = 2.0 * math.pi * j / 16
        for k in range(1, 6):
            speed = (math.exp(k / 5) - 1.0) / (math.e - 1.0)
            row = acts[1 + 5 * j + (k - 1)]
            np.testing.assert_allclose(row, [speed * math.cos(theta), speed * math.sin(theta)],
                                       atol=1e-12)  # fmt: skip
    # the fastest speed is v_pref, and the set scales with it
    assert math.isclose(float(np.hypot(*action_set(0.7)[5])), 0.7)
    np.testing.assert_allclose(action_set(0.7), 0.7 * acts, atol=1e-12)


def test_rotation_by_hand() -> None:
    # robot at (1, 1) going to (1, 5): the frame's x axis is world +y
    robot = np.array([1.0, 1.0, 1.0, 0.0, 0.3, 1.0, 5.0, 1.0, 0.0])
    humans = np.array([[2.0, 1.0, 0.0, 1.0, 0.25], [1.0, 3.0, -0.5, 0.0, 0.3]])
    s = rotate(robot, humans)
    assert s.shape == (2, 13)
    # d_g, v_pref, theta, r, vx, vy: world (1, 0) is (0, -1) in the goal frame
    np.testing.assert_allclose(s[:, :6], [[4.0, 1.0, 0.0, 0.3, 0.0, -1.0]] * 2, atol=1e-12)
    # person 0 at world offset (1, 0), velocity (0, 1): (0, -1) and (1, 0) in the frame
    np.testing.assert_allclose(s[0, 6:], [0.0, -1.0, 1.0, 0.0, 0.25, 1.0, 0.55], atol=1e-12)
    # person 1 at offset (0, 2), velocity (-0.5, 0): (2, 0) and (0, 0.5)
    np.testing.assert_allclose(s[1, 6:], [2.0, 0.0, 0.0, 0.5, 0.3, 2.0, 0.6], atol=1e-12)


def test_rotation_of_a_general_frame() -> None:
    rng = np.random.default_rng(3)
    robot = np.array([0.5, -2.0, 0.3, 0.4, 0.3, -1.5, 2.0, 1.0, 0.0])
    humans = rng.normal(size=(4, 5))
    s = rotate(robot, humans)
    rot = math.atan2(2.0 - -2.0, -1.5 - 0.5)
    c, sn = math.cos(rot), math.sin(rot)
    for i, h in enumerate(humans):
        dx, dy = h[0] - 0.5, h[1] + 2.0
        assert math.isclose(s[i, 6], dx * c + dy * sn, abs_tol=1e-12)
        assert math.isclose(s[i, 7], dy * c - dx * sn, abs_tol=1e-12)
        assert math.isclose(s[i, 8], h[2] * c + h[3] * sn, abs_tol=1e-12)
        assert math.isclose(s[i, 9], h[3] * c - h[2] * sn, abs_tol=1e-12)
        assert math.isclose(s[i, 11], math.hypot(dx, dy), abs_tol=1e-12)
    # distances are frame-free: |rotated offset| = d_a
    np.testing.assert_allclose(np.hypot(s[:, 6], s[:, 7]), s[:, 11], atol=1e-12)


def test_lookahead_propagates_at_constant_velocity() -> None:
    dt = 0.25
    robot = np.array([0.0, -4.0, 0.0, 0.0, 0.3, 0.0, 4.0, 1.0, 0.0])
    humans = np.array([[3.0, 0.0, -1.0, 0.0, 0.3], [-2.0, 1.0, 0.0, -0.5, 0.3]])
    v = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    joint, rewards = lookahead(robot, humans, v, dt)
    assert joint.shape == (3, 2, 13) and rewards.shape == (3,)
    for k in range(3):
        nr = robot.copy()
        nr[0:2] += v[k] * dt
        nr[2:4] = v[k]
        nh = humans.copy()
        nh[:, 0:2] += humans[:, 2:4] * dt
        np.testing.assert_allclose(joint[k], rotate(nr, nh), atol=1e-12)
    np.testing.assert_array_equal(rewards, 0.0)  # nobody near, goal far


def test_lookahead_reward_collision_success_discomfort() -> None:
    dt = 0.25
    robot = np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.5, 1.0, 0.0])
    # a still person 0.7 m ahead on the x axis (gap 0.1 m now)
    humans = np.array([[0.7, 0.0, 0.0, 0.0, 0.3]])
    v = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    _, r = lookahead(robot, humans, v, dt)
    assert r[0] == -0.25  # runs into the person during the step
    assert r[1] == 1.0  # ends 0.25 m from the goal: within its radius
    assert math.isclose(r[2], (0.1 - 0.2) * 0.5 * dt)  # stays 0.1 m away


def test_backing_off_is_measured_from_the_segment_start() -> None:
    # CrowdNav's gap is the distance from the relative motion's segment, which starts
    # at the current offset: a robot backing away still has its current gap as d_min
    robot = np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 5.0, 1.0, 0.0])
    humans = np.array([[0.7, 0.0, 0.0, 0.0, 0.3]])
    _, r = lookahead(robot, humans, np.array([[-1.0, 0.0]]), 0.25)
    assert math.isclose(r[0], (0.1 - 0.2) * 0.5 * 0.25)


def test_crowdnav_reward_precedence() -> None:
    cfg = RewardConfig()
    gaps = np.array([[-0.01, 1.0], [0.1, 1.0], [0.5, 1.0]])
    r = crowdnav_reward(gaps, np.array([True, True, False]), 0.25, cfg)
    np.testing.assert_allclose(r, [-0.25, 1.0, 0.0])  # collision first, then success


def test_step_reward_and_returns() -> None:
    dt = 0.25
    assert crowdnav_step_reward({"outcome": "success", "min_gap": 0.0}, dt) == 1.0
    assert crowdnav_step_reward({"outcome": "collision"}, dt) == -0.25
    assert crowdnav_step_reward({"outcome": "timeout", "min_gap": 0.0}, dt) == 0.0
    assert math.isclose(crowdnav_step_reward({"outcome": "", "min_gap": 0.1}, dt), -0.0125)
    assert crowdnav_step_reward({"outcome": "", "min_gap": 0.3}, dt) == 0.0
    g = 0.9**0.25
    np.testing.assert_allclose(
        discounted_returns(np.array([-0.01, 0.0, 1.0]), g), [-0.01 + g * g, g, 1.0]
    )


@pytest.mark.parametrize(
    ("field", "value", "needle"),
    [
        ("il_episodes", -1, "il_episodes must be an integer in [0, inf]"),
        ("gamma", 1.5, "gamma must be in (0, 1]"),
        ("epsilon_start", -0.1, "epsilon_start must be in [0, 1]"),
        ("batch_size", 0, "batch_size must be an integer in [1, inf]"),
        ("scene", "ring", "scene must be one of"),
    ],
)
def test_bad_training_settings_name_the_field(field: str, value: object, needle: str) -> None:
    with pytest.raises(ValueError, match=needle.replace("[", r"\[").replace("(", r"\(")):
        SARLTrainConfig.from_dict({field: value})


def test_unknown_training_setting_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown SARL setting.*'rl_episodes'"):
        SARLTrainConfig.from_dict({"rl_epsiodes": 10})


def test_bad_action_set_arguments() -> None:
    with pytest.raises(ValueError, match="v_pref"):
        action_set(0.0)
    with pytest.raises(ValueError, match="rotation_samples"):
        action_set(1.0, rotation_samples=0)


def test_epsilon_schedule() -> None:
    cfg = SARLTrainConfig()
    assert cfg.epsilon(0) == 0.5
    assert math.isclose(cfg.epsilon(2000), 0.3)
    assert cfg.epsilon(4000) == 0.1 and cfg.epsilon(9000) == 0.1


def test_core_imports_without_torch() -> None:
    code = (
        "import sys\n"
        "class NoTorch:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'torch':\n"
        "            raise ImportError('torch blocked')\n"
        "sys.meta_path.insert(0, NoTorch())\n"
        "import planners, planners.sarl, vo_gym.rl.sarl\n"
        "assert 'sarl' in planners.available()\n"
        "print(planners.sarl.action_set(1.0).shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "(81, 2)" in out.stdout


def test_guide_holds_the_rendered_blocks() -> None:
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(
        "sarl_tables", root / "docs/scripts/sarl_tables.py"
    )
    assert spec is not None and spec.loader is not None
    tables = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tables)
    page = (root / "docs/guide/sarl.md").read_text()
    assert tables.render_results() in page
    assert tables.render_training() in page
    assert tables.render_curves() in page
