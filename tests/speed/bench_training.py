"""Training throughput: env steps per second of PPO and SAC on SCurve, 1 and 2 envs.

Each cell is a short :func:`vo_gym.rl.train` run (no evaluations, no checkpoints,
one torch thread) in a temporary directory; the figure is the run's env steps divided by
its training wall time (gradient updates included), as recorded in its metadata.
With two envs PPO steps them in subprocesses (SubprocVecEnv); SAC keeps them in-process
(DummyVecEnv: its time goes to gradient steps, one per vector step).

The floor row is stable-baselines3's own PPO loop with the same hyperparameters, the
same observation and action spaces, VecNormalize and one torch thread, on an env whose
step costs nothing (zeros out, 200-step episodes): the most any env can get from SB3's
PPO on this machine. vo-gym / floor is measured in the same run.

Usage::

    python tests/speed/bench_training.py           # PPO 8192 steps, SAC 2000 steps per cell
    python tests/speed/bench_training.py --quick   # PPO 2048, SAC 600
    python tests/speed/bench_training.py --ppo1 --repeat 3   # PPO 1 env and the floor,
                                                                  # in turn, 3 times
    python tests/speed/bench_training.py --inside  # the env's step inside PPO's loop

With ``--repeat R`` the PPO 1-env cell and the floor run in turn R times (so that each
pair sees the same load) and the medians of the two rates and of the per-pair ratio
are printed.

``--inside`` prints instead the env's median step time inside SB3's PPO loop beside the
same actions replayed with nothing between the steps (:func:`env_inside_loop`).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import tempfile
import time

ENV_ID = "vo_gym/SCurve-v1"


def run_cell(algo: str, n_envs: int, steps: int, quick: bool) -> tuple[float, float]:
    """(env steps/s, total seconds including set-up) of one short training run."""
    from vo_gym.rl import train

    if algo == "ppo":
        hp = {"n_steps": 512 if quick else 1024}
        vec_env = "auto"
    else:
        hp = {"learning_starts": 100 if quick else 500}
        vec_env = "dummy"
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        path = train(
            algo,
            ENV_ID,
            steps,
            n_envs=n_envs,
            seed=0,
            out_dir=tmp,
            progress=False,
            eval_freq=0,
            checkpoint_freq=0,
            hyperparameters=hp,
            vec_env=vec_env,
            command="tests/speed/bench_training.py",
        )
        total = time.perf_counter() - t0
        meta = json.loads(path.with_suffix(".json").read_text())
    return float(meta["env_steps_per_s"]), total


def sb3_ppo_seconds(
    make_env,
    steps: int,
    n_steps: int,
    n_envs: int = 1,
    venv=None,
    timer=time.perf_counter,
) -> float:
    """Seconds (of ``timer``) of ``PPO.learn(steps)`` in stable-baselines3's own loop:
    vo-gym's PPO hyperparameters (``n_steps`` per env per rollout), ``n_envs`` envs from
    ``make_env`` in a DummyVecEnv (or the VecEnv ``venv``) under VecNormalize, one torch
    thread, seed 0.

    A full garbage collection runs just before the clock starts, so that no run pays for
    the garbage that the runs before it in the same process left: in a process holding
    torch, one generation-2 collection costs about 0.25 s, a fifth of a 16,384-step
    16-env run, and it lands on whichever run happens to cross the threshold. The run's
    own garbage is collected as usual while it runs."""
    import gc

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from vo_gym.rl.hyperparameters import default_hyperparameters

    torch.set_num_threads(1)
    hp = {**default_hyperparameters("ppo", n_envs), "n_steps": n_steps}
    if venv is None:
        venv = DummyVecEnv([make_env] * n_envs)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=hp["gamma"])
    model = PPO("MlpPolicy", venv, seed=0, verbose=0, device="cpu", **hp)
    gc.collect()
    t0 = timer()
    model.learn(steps)
    return timer() - t0


def null_env_class(obs_dim: int = 86):
    """An env class of vo-gym's RL spaces ((obs_dim,) float32 observations, (2,) actions)
    whose step costs nothing: zeros out, 200-step episodes."""
    import gymnasium as gym
    import numpy as np

    class NullEnv(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

        def __init__(self) -> None:
            self._t = 0
            self._obs = np.zeros(obs_dim, np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self._t = 0
            return self._obs.copy(), {}

        def step(self, action):
            self._t += 1
            return self._obs.copy(), 0.0, False, self._t >= 200, {}

    return NullEnv


def run_floor(steps: int, obs_dim: int = 86, n_steps: int = 1024) -> float:
    """Env steps/s of SB3 PPO (vo-gym's PPO hyperparameters, 1 env) on an env that costs nothing."""
    return steps / sb3_ppo_seconds(null_env_class(obs_dim), steps, n_steps)


def env_inside_loop(steps: int, n_steps: int = 1024) -> tuple[float, float, float]:
    """(median µs of the env's step inside SB3's PPO loop, the same actions replayed
    alone, the share of all env steps of its resets) on ``ENV_ID``.

    PPO as :func:`sb3_ppo_seconds` sets it up, on the training env of :func:`vo_gym.rl.train`;
    a wrapper times each step and records its action. The replay steps a fresh env of
    the same seed through the recorded actions (resetting where training reset) with
    nothing between the steps: the difference is what SB3's work between two steps
    (policy, rollout buffer, normalisation) costs the env in colder caches.
    """
    import gymnasium as gym
    import numpy as np

    from vo_gym.rl.environments import make_training_env

    record: list[np.ndarray | None] = []  # None: a reset
    inside: list[float] = []

    class Timed(gym.Wrapper):
        def reset(self, **kwargs):
            record.append(None)
            return self.env.reset(**kwargs)

        def step(self, action):
            record.append(np.array(action))
            t = time.perf_counter()
            out = self.env.step(action)
            inside.append(time.perf_counter() - t)
            return out

    sb3_ppo_seconds(lambda: Timed(make_training_env(ENV_ID)), steps, n_steps)
    env = make_training_env(ENV_ID)
    replayed: list[float] = []
    resets = 0
    for i, action in enumerate(record):
        if action is None:
            env.reset(seed=0) if i == 0 else env.reset()
            resets += 1
            continue
        t = time.perf_counter()
        env.step(action)
        replayed.append(time.perf_counter() - t)
    return (
        1e6 * statistics.median(inside),
        1e6 * statistics.median(replayed),
        resets / max(len(inside), 1),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    parser.add_argument("--ppo1", action="store_true", help="only PPO with 1 env, and the floor")
    parser.add_argument(
        "--repeat", type=int, default=1, help="pairs of PPO 1 env and floor runs (medians)"
    )
    parser.add_argument(
        "--inside",
        action="store_true",
        help="only the env's step time inside SB3's PPO loop against the same actions replayed",
    )
    args = parser.parse_args()
    if args.inside:
        logging.basicConfig(level=logging.WARNING)
        inside, alone, reset_share = env_inside_loop(2048 if args.quick else 8192)
        print(
            f"{ENV_ID} step, median: inside SB3's PPO loop {inside:.1f} us, the same actions "
            f"replayed alone {alone:.1f} us, inside / alone = {inside / alone:.2f} "
            f"(resets: {100 * reset_share:.2f}% of steps)"
        )
        return
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    logging.basicConfig(level=logging.WARNING)
    steps = {"ppo": 2048 if args.quick else 8192, "sac": 600 if args.quick else 2000}
    n_steps = 512 if args.quick else 1024
    print(f"training throughput on {ENV_ID} ({os.cpu_count()} cores, load-dependent)")
    print(f"{'algo':<5} {'n_envs':>6} {'steps':>6} {'env steps/s':>12} {'wall s':>7}")
    cells = [("ppo", 1)] if args.ppo1 else [("ppo", 1), ("ppo", 2), ("sac", 1), ("sac", 2)]
    ppo_1: list[float] = []
    floors: list[float] = []
    for algo, n_envs in cells:
        rate, total = run_cell(algo, n_envs, steps[algo], args.quick)
        print(f"{algo:<5} {n_envs:>6} {steps[algo]:>6} {rate:>12.0f} {total:>7.1f}")
        if algo == "ppo" and n_envs == 1:
            ppo_1.append(rate)
            floors.append(run_floor(steps["ppo"], n_steps=n_steps))
    for _ in range(args.repeat - 1):
        rate, total = run_cell("ppo", 1, steps["ppo"], args.quick)
        print(f"{'ppo':<5} {1:>6} {steps['ppo']:>6} {rate:>12.0f} {total:>7.1f}")
        ppo_1.append(rate)
        floors.append(run_floor(steps["ppo"], n_steps=n_steps))
    for floor in floors:
        print(
            f"{'floor':<5} {1:>6} {steps['ppo']:>6} {floor:>12.0f}   "
            "(SB3 PPO, an env costing nothing)"
        )
    ratios = [p / f for p, f in zip(ppo_1, floors, strict=True)]
    if len(ratios) == 1:
        print(f"PPO 1 env: vo-gym / floor = {ratios[0]:.2f}")
    else:
        print(
            f"PPO 1 env, medians of {len(ratios)} pairs: vo-gym {statistics.median(ppo_1):.0f} "
            f"steps/s, floor {statistics.median(floors):.0f} steps/s, vo-gym / floor = "
            f"{statistics.median(ratios):.2f}"
        )


if __name__ == "__main__":
    main()
