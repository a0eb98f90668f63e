"""Training SARL as CrowdNav trains it: imitation of ORCA, then value-based RL.

CrowdNav's recipe (``crowd_nav/train.py``, ``utils/explorer.py``, ``utils/trainer.py``,
``configs/train.config``), rewritten with a tensor replay memory and batched passes:

1. **Imitation.** ``il_episodes`` episodes driven by ORCA (safety space 0.15 m: the robot
   is invisible). Each success or collision episode's joint states go into the memory
   with their discounted return Σ_{t≥i} γ̄^{t−i}·r_t, γ̄ = γ^(Δt·v_pref) (timeouts are
   dropped). Then ``il_epochs`` epochs over the memory, batches of 100, SGD with
   momentum 0.9 at ``il_learning_rate``, MSE.
2. **RL.** ``rl_episodes`` episodes of the SARL policy with ε-greedy exploration, ε
   from ``epsilon_start`` to ``epsilon_end`` linearly over ``epsilon_decay`` episodes.
   A success or collision episode enters the memory with CrowdNav's targets: r_i +
   γ̄·V_target(s_{i+1}), and r_T at its last state, V_target a copy of the network
   refreshed every ``target_update_interval`` episodes. After each episode,
   ``train_batches`` random batches of ``batch_size`` (SGD, momentum 0.9,
   ``rl_learning_rate``). The memory (``capacity`` states, first in first out) carries
   the imitation data into RL, as CrowdNav's does.

Cases. CrowdNav seeds its training episode k (imitation first, RL after) with 2000 + k,
its validation cases with 0..99 and its test cases with 1000 + i. On ``vo_gym/Crowd-v1``
``reset(options={"case": c})`` draws with seed 1000 + c, so training episode k is case
1000 + k and never one of the 500 test cases (0..499). CrowdNav's validation seeds
(0..99) are out of the option's reach; the evaluations here use cases 10^6 + j (seeds
1 001 000 + j), which training reaches only after a million episodes.

Rewards are CrowdNav's, from the env's ``info`` under ``rules="crowdnav"``: 1 on success,
−0.25 on a collision, 0 on a timeout, else (gap − 0.2)·0.5·Δt when the step's gap
(``info["min_gap"]``, CrowdNav's segment measure) is under 0.2 m.
"""

from __future__ import annotations

import copy
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.validation import check_int, check_real

__all__ = [
    "EVAL_CASE_OFFSET",
    "TRAIN_CASE_OFFSET",
    "ReplayMemory",
    "SARLTrainConfig",
    "crowdnav_step_reward",
    "discounted_returns",
    "train_sarl",
]

logger = logging.getLogger(__name__)

TRAIN_CASE_OFFSET = 1000
"""Training episode k is ``case`` 1000 + k: seed 2000 + k, as CrowdNav's train phase."""
EVAL_CASE_OFFSET = 1_000_000
"""Evaluation case j is ``case`` 10^6 + j (never a training or test case in practice)."""

MODEL = "model.pt"
IL_MODEL = "il_model.pt"
CHECKPOINT = "checkpoint.pt"
EVALUATIONS = "evaluations.npz"
EPISODES = "episodes.csv"


@dataclass(frozen=True)
class SARLTrainConfig:
    """The budget and the settings of a SARL run (defaults: CrowdNav's ``train.config``,
    ``policy.config`` ``[rl]``, ``env.config``).

    Attributes:
        il_episodes: ORCA demonstration episodes (CrowdNav: 3000).
        il_epochs: epochs over the memory after them (50). il_learning_rate: (0.01).
        il_safety_space: ORCA's extra radius in the demonstrations [m] (0.15).
        rl_episodes: RL episodes (CrowdNav: train_episodes = 10000).
        rl_learning_rate: (0.001). gamma: discount per second at 1 m/s (0.9).
        epsilon_start, epsilon_end: ε-greedy's (0.5, 0.1); epsilon_decay: episodes of the
            linear decay (4000).
        capacity: replay memory states (100000). batch_size: (100).
        train_batches: batches after every RL episode (100).
        target_update_interval: episodes between target refreshes (50).
        eval_interval: RL episodes between evaluations (CrowdNav: 1000, 100 val cases);
            eval_cases: cases per evaluation.
        checkpoint_interval: RL episodes between checkpoints (1000).
        n_people: people in the scene (5). scene: "circle_crossing" (CrowdNav trains there).
    """

    il_episodes: int = 3000
    il_epochs: int = 50
    il_learning_rate: float = 0.01
    il_safety_space: float = 0.15
    rl_episodes: int = 10000
    rl_learning_rate: float = 0.001
    gamma: float = 0.9
    epsilon_start: float = 0.5
    epsilon_end: float = 0.1
    epsilon_decay: int = 4000
    capacity: int = 100_000
    batch_size: int = 100
    train_batches: int = 100
    target_update_interval: int = 50
    eval_interval: int = 1000
    eval_cases: int = 100
    checkpoint_interval: int = 1000
    n_people: int = 5
    scene: str = "circle_crossing"

    def __post_init__(self) -> None:
        for name in ("il_episodes", "il_epochs", "rl_episodes", "eval_cases"):
            check_int(name, getattr(self, name), 0)
        for name in ("epsilon_decay", "capacity", "batch_size", "train_batches",
                     "target_update_interval", "eval_interval", "checkpoint_interval",
                     "n_people"):  # fmt: skip
            check_int(name, getattr(self, name), 1)
        for name in ("il_learning_rate", "rl_learning_rate"):
            check_real(name, getattr(self, name), 0.0, 10.0, low_open=True)
        check_real("il_safety_space", self.il_safety_space, 0.0, 10.0)
        check_real("gamma", self.gamma, 0.0, 1.0, low_open=True)
        check_real("epsilon_start", self.epsilon_start, 0.0, 1.0)
        check_real("epsilon_end", self.epsilon_end, 0.0, 1.0)
        if self.scene not in ("circle_crossing", "square_crossing"):
            raise ValueError(
                f"scene must be one of ['circle_crossing', 'square_crossing'], got {self.scene!r}"
            )

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SARLTrainConfig:
        """From a dict of overrides.

        Raises:
            ValueError: an unknown field (the message lists the known ones) or a bad value.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown SARL setting(s) {unknown}; known: {sorted(known)}")
        return cls(**values)

    def epsilon(self, episode: int) -> float:
        """ε at RL episode ``episode`` (0-based)."""
        if episode >= self.epsilon_decay:
            return self.epsilon_end
        return self.epsilon_start + (self.epsilon_end - self.epsilon_start) * (
            episode / self.epsilon_decay
        )


def crowdnav_step_reward(info: dict[str, Any], dt: float) -> float:
    """CrowdNav's reward of one env step from its ``info`` (``rules="crowdnav"``)."""
    outcome = info.get("outcome", "")
    if outcome == "success":
        return 1.0
    if outcome == "collision":
        return -0.25
    if outcome == "timeout":
        return 0.0
    gap = float(info.get("min_gap", math.inf))
    return (gap - 0.2) * 0.5 * dt if gap < 0.2 else 0.0


def discounted_returns(rewards: np.ndarray, discount: float) -> np.ndarray:
    """Σ_{t≥i} discount^{t−i}·r_t for every i (CrowdNav's imitation targets)."""
    out = np.zeros(len(rewards))
    acc = 0.0
    for i in range(len(rewards) - 1, -1, -1):
        acc = rewards[i] + discount * acc
        out[i] = acc
    return out


class ReplayMemory:
    """A first-in-first-out memory of (joint state (N, 13), value) pairs as tensors."""

    def __init__(self, capacity: int, n_people: int, torch: Any) -> None:
        self.torch = torch
        self.capacity = capacity
        self.states = torch.zeros((capacity, n_people, 13), dtype=torch.float32)
        self.values = torch.zeros((capacity, 1), dtype=torch.float32)
        self.position = 0
        self.size = 0

    def push(self, states: np.ndarray, values: np.ndarray) -> None:
        """Add ``states`` (T, N, 13) with their ``values`` (T,), overwriting the oldest."""
        t = len(values)
        idx = (self.position + np.arange(t)) % self.capacity
        self.states[idx] = self.torch.as_tensor(states, dtype=self.torch.float32)
        self.values[idx, 0] = self.torch.as_tensor(values, dtype=self.torch.float32)
        self.position = int((self.position + t) % self.capacity)
        self.size = min(self.size + t, self.capacity)

    def sample(self, batch: int, generator: Any) -> tuple[Any, Any]:
        """A batch of ``batch`` random entries, drawn with replacement (CrowdNav draws the
        first batch of a shuffled DataLoader, without; at 100 of up to 100000 entries the
        two differ by a repeat in about 5% of batches, and a permutation per batch would
        cost more than the batch)."""
        if self.size < 4 * batch:
            idx = self.torch.randperm(self.size, generator=generator)[:batch]
        else:
            idx = self.torch.randint(self.size, (batch,), generator=generator)
        return self.states[idx], self.values[idx]

    def state_dict(self) -> dict[str, Any]:
        return {"states": self.states[: self.size].clone(), "values": self.values[: self.size]
                .clone(), "position": self.position, "size": self.size}  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.size, self.position = int(state["size"]), int(state["position"])
        self.states[: self.size] = state["states"]
        self.values[: self.size] = state["values"]


def _make_env(robot_model: str, cfg: SARLTrainConfig) -> Any:
    from vo_gym.experiments.crowdnav import crowdnav_env

    return crowdnav_env(cfg.scene, cfg.n_people, robot_model=robot_model)


def _episode(env: Any, case: int, act: Callable[[dict[str, Any]], np.ndarray],
             joint: Callable[[dict[str, Any]], np.ndarray]) -> tuple[np.ndarray, np.ndarray,
                                                                    str, float]:  # fmt: skip
    """Run case ``case`` to its end: (joint states (T, N, 13), rewards (T,), outcome, time)."""
    obs, info = env.reset(options={"case": case})
    dt = env.unwrapped.config.dt
    states, rewards = [], []
    done = False
    while not done:
        states.append(joint(obs))
        obs, _, terminated, truncated, info = env.step(act(obs))
        rewards.append(crowdnav_step_reward(info, dt))
        done = terminated or truncated
    return np.asarray(states), np.asarray(rewards), str(info["outcome"]), float(info["time"])


def _save_state_dict(model: Any, path: Path, torch: Any) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save({k: v.detach().clone() for k, v in model.state_dict().items()}, tmp)
    os.replace(tmp, path)


def train_sarl(
    out_dir: str | os.PathLike[str],
    robot_model: str = "holonomic",
    seed: int = 0,
    config: SARLTrainConfig | None = None,
    resume: bool = False,
    progress: bool = True,
    time_limit_s: float | None = None,
    command: str | None = None,
) -> Path:
    """Train SARL on ``vo_gym/Crowd-v1`` (CrowdNav's rules, invisible ORCA people) and
    write ``out_dir/model.pt`` with its metadata ``model.json``, ``il_model.pt``,
    ``checkpoint.pt`` (every ``checkpoint_interval`` RL episodes, for ``resume``), the
    learning curve ``evaluations.npz`` (the format of :mod:`vo_gym.rl.curves`) and
    ``episodes.csv`` (every training episode's phase, case, outcome, time, return).

    Args:
        robot_model: "holonomic" (CrowdNav's robot) or "gbm".
        seed: seeds the network's initialisation, the batches and ε-greedy.
        time_limit_s: stop RL after this many wall seconds (the metadata records the
            episodes actually run).

    Returns:
        The model's path.
    """
    import torch

    from planners.base import control_spec_of
    from planners.baselines import ORCAPlanner
    from planners.sarl.network import NetworkConfig, ValueNetwork
    from planners.sarl.policy import SARLPolicy
    from vo_gym.progress import progress_bar
    from vo_gym.rl.metadata import git_commit, library_versions, write_metadata

    torch.set_num_threads(1)
    cfg = config or SARLTrainConfig()
    if robot_model not in ("holonomic", "gbm"):
        raise ValueError(f"robot_model must be one of ['gbm', 'holonomic'], got {robot_model!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = _make_env(robot_model, cfg)
    spec = control_spec_of(env)
    dt = spec.dt
    discount = cfg.gamma ** (dt * spec.max_speed)
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    model = ValueNetwork(NetworkConfig())
    memory = ReplayMemory(cfg.capacity, cfg.n_people, torch)
    policy = SARLPolicy(spec, model, gamma=cfg.gamma, seed=seed)
    criterion = torch.nn.MSELoss()
    timing: dict[str, float] = {}
    state: dict[str, Any] = {
        "phase": "il", "il_done": 0, "rl_done": 0, "env_steps": {"il": 0, "rl": 0, "eval": 0},
        "wall": {"il_episodes": 0.0, "il_train": 0.0, "rl": 0.0, "rl_batches": 0.0,
                 "eval": 0.0}, "rl_batches": 0,
        "evals": {"episode": [], "env_steps": [], "returns": [], "successes": [],
                  "outcomes": [], "times": []},
    }  # fmt: skip
    episodes_log: list[str] = ["phase,episode,case,outcome,time,return"]
    ckpt = out / CHECKPOINT
    optimizer = torch.optim.SGD(model.parameters(), lr=cfg.il_learning_rate, momentum=0.9)
    if resume and ckpt.is_file():
        saved = torch.load(ckpt, weights_only=False)
        model.load_state_dict(saved["model"])
        memory.load_state_dict(saved["memory"])
        state = saved["state"]
        episodes_log = saved["episodes_log"]
        generator.set_state(saved["generator"])
        policy._rng = saved["rng"]
        if state["phase"] == "rl":
            optimizer = torch.optim.SGD(model.parameters(), lr=cfg.rl_learning_rate,
                                        momentum=0.9)  # fmt: skip
            optimizer.load_state_dict(saved["optimizer"])
        logger.info("resumed %s at %s: %d IL, %d RL episodes", out, state["phase"],
                    state["il_done"], state["rl_done"])  # fmt: skip
    target = copy.deepcopy(model)
    if resume and ckpt.is_file() and "target" in saved:
        target.load_state_dict(saved["target"])

    def checkpoint() -> None:
        blob = {"model": model.state_dict(), "target": target.state_dict(),
                "optimizer": optimizer.state_dict(), "memory": memory.state_dict(),
                "state": state, "episodes_log": episodes_log,
                "generator": generator.get_state(), "rng": policy._rng}  # fmt: skip
        tmp = ckpt.with_suffix(".tmp")
        torch.save(blob, tmp)
        os.replace(tmp, ckpt)

    def log_episode(phase: str, k: int, case: int, outcome: str, t: float, r: np.ndarray) -> None:
        ret = float(np.sum(r * discount ** np.arange(len(r))))
        episodes_log.append(f"{phase},{k},{case},{outcome},{t:.2f},{ret:.5f}")

    start = time.perf_counter()
    total = cfg.il_episodes + cfg.rl_episodes
    bar = progress_bar(total, f"sarl {robot_model} seed {seed}", progress)
    bar.update(state["il_done"] + state["rl_done"])
    orca = ORCAPlanner(spec, safety_space=cfg.il_safety_space)
    joint = policy.joint_state

    # ---------------------------------------------------------------- imitation
    if state["phase"] == "il":
        t0 = time.perf_counter()
        for k in range(state["il_done"], cfg.il_episodes):
            case = TRAIN_CASE_OFFSET + k
            orca.reset(seed=case)
            states, rewards, outcome, t = _episode(env, case, orca.act, joint)
            state["env_steps"]["il"] += len(rewards)
            if outcome in ("success", "collision"):
                memory.push(states, discounted_returns(rewards, discount))
            log_episode("il", k, case, outcome, t, rewards)
            state["il_done"] = k + 1
            bar.update(1)
        state["wall"]["il_episodes"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        n_batches = 0
        for _epoch in range(cfg.il_epochs):
            order = torch.randperm(memory.size, generator=generator)
            for a in range(0, memory.size, cfg.batch_size):
                idx = order[a : a + cfg.batch_size]
                optimizer.zero_grad()
                loss = criterion(model(memory.states[idx]), memory.values[idx])
                loss.backward()
                optimizer.step()
                n_batches += 1
        state["wall"]["il_train"] += time.perf_counter() - t0
        state["il_batches"] = n_batches
        _save_state_dict(model, out / IL_MODEL, torch)
        state["phase"] = "rl"
        target.load_state_dict(model.state_dict())
        optimizer = torch.optim.SGD(model.parameters(), lr=cfg.rl_learning_rate, momentum=0.9)
        checkpoint()
        logger.info("imitation done: %d states in memory", memory.size)

    # ---------------------------------------------------------------- evaluation
    def evaluate(episode: int) -> None:
        t0 = time.perf_counter()
        policy.epsilon = 0.0
        rets, succ, outs, times = [], [], [], []
        for j in range(cfg.eval_cases):
            case = EVAL_CASE_OFFSET + j
            policy.reset(seed=case)
            _, rewards, outcome, t = _episode(env, case, policy.act, lambda o: np.zeros(0))
            state["env_steps"]["eval"] += len(rewards)
            rets.append(float(np.sum(rewards * discount ** np.arange(len(rewards)))))
            succ.append(outcome == "success")
            outs.append(outcome)
            times.append(t)
        ev = state["evals"]
        ev["episode"].append(episode)
        ev["env_steps"].append(state["env_steps"]["il"] + state["env_steps"]["rl"])
        ev["returns"].append(rets)
        ev["successes"].append(succ)
        ev["outcomes"].append(outs)
        ev["times"].append(times)
        state["wall"]["eval"] += time.perf_counter() - t0
        np.savez(out / EVALUATIONS, timesteps=np.asarray(ev["env_steps"]),
                 results=np.asarray(ev["returns"]), successes=np.asarray(ev["successes"]),
                 episodes=np.asarray(ev["episode"]))  # fmt: skip
        logger.info("eval at RL episode %d: success %.2f", episode, float(np.mean(succ)))

    # ---------------------------------------------------------------- RL
    stopped_early = False
    for k in range(state["rl_done"], cfg.rl_episodes):
        if time_limit_s is not None and time.perf_counter() - start > time_limit_s:
            stopped_early = True
            break
        if cfg.eval_cases and k % cfg.eval_interval == 0 and k not in state["evals"]["episode"]:
            evaluate(k)
        t0 = time.perf_counter()
        policy.epsilon = cfg.epsilon(k)
        case = TRAIN_CASE_OFFSET + cfg.il_episodes + k
        policy.reset()
        states, rewards, outcome, t = _episode(env, case, policy.act, joint)
        state["env_steps"]["rl"] += len(rewards)
        if outcome in ("success", "collision"):
            with torch.no_grad():
                nxt = target(torch.as_tensor(states[1:], dtype=torch.float32)).numpy()[:, 0]
            values = rewards.copy()
            values[:-1] += discount * nxt
            memory.push(states, values)
        log_episode("rl", k, case, outcome, t, rewards)
        t1 = time.perf_counter()
        for _ in range(cfg.train_batches):
            inputs, values_t = memory.sample(cfg.batch_size, generator)
            optimizer.zero_grad()
            loss = criterion(model(inputs), values_t)
            loss.backward()
            optimizer.step()
        state["rl_batches"] += cfg.train_batches
        t2 = time.perf_counter()
        state["wall"]["rl_batches"] += t2 - t1
        state["wall"]["rl"] += t2 - t0
        state["rl_done"] = k + 1
        if (k + 1) % cfg.target_update_interval == 0:
            target.load_state_dict(model.state_dict())
        if (k + 1) % cfg.checkpoint_interval == 0:
            _save_state_dict(model, out / MODEL, torch)
            checkpoint()
        bar.update(1)
    bar.close()
    if cfg.eval_cases and state["rl_done"] not in state["evals"]["episode"]:
        evaluate(state["rl_done"])
    _save_state_dict(model, out / MODEL, torch)
    checkpoint()
    (out / EPISODES).write_text("\n".join(episodes_log) + "\n")
    env.close()

    il_n, rl_n = max(state["il_done"], 1), max(state["rl_done"], 1)
    wall = state["wall"]
    timing = {
        "s_per_il_episode": wall["il_episodes"] / il_n,
        "s_per_il_batch": wall["il_train"] / max(state.get("il_batches", 0), 1),
        "s_per_rl_episode": wall["rl"] / rl_n,
        "s_per_rl_episode_without_batches": (wall["rl"] - wall["rl_batches"]) / rl_n,
        "s_per_train_batch": wall["rl_batches"] / max(state["rl_batches"], 1),
        "il_steps_per_episode": state["env_steps"]["il"] / il_n,
        "rl_steps_per_episode": state["env_steps"]["rl"] / rl_n,
    }
    last = state["evals"]["successes"][-1] if state["evals"]["successes"] else []
    meta = {
        "algo": "sarl",
        "env_id": "vo_gym/Crowd-v1",
        "env_kwargs": {"scene": cfg.scene, "n_people": cfg.n_people, "people": "orca",
                       "robot_visible": False, "rules": "crowdnav",
                       "robot_model": robot_model, "max_obstacles": cfg.n_people},
        "robot_model": robot_model,
        "seed": seed,
        "gamma": cfg.gamma,
        "config": asdict(cfg),
        "crowdnav_budget": asdict(SARLTrainConfig()),
        "network": NetworkConfig().to_dict(),
        "episodes_run": {"il": state["il_done"], "rl": state["rl_done"]},
        "stopped_by_time_limit": stopped_early,
        "env_steps": state["env_steps"],
        "train_batches": {"il": state.get("il_batches", 0), "rl": state["rl_batches"]},
        "wall_time_s": wall,
        "wall_time_total_s": sum(wall.values()),
        "timing": timing,
        "memory_size": memory.size,
        "last_eval": {"rl_episode": state["rl_done"], "cases": len(last),
                      "success_rate": float(np.mean(last)) if last else None},
        "train_cases": [TRAIN_CASE_OFFSET, TRAIN_CASE_OFFSET + state["il_done"] +
                        state["rl_done"] - 1],
        "eval_cases": [EVAL_CASE_OFFSET, EVAL_CASE_OFFSET + cfg.eval_cases - 1],
        "command": command,
        "git_commit": git_commit(),
        "versions": library_versions(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }  # fmt: skip
    write_metadata(out / MODEL, meta)
    return out / MODEL
