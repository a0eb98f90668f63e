"""Episode fingerprints: one SHA-256 per (env id, robot model, planner, seed).

Each fingerprint hashes every observation, action, reward and the final outcome of a
short episode, so a refactor that claims to change nothing can be checked bit for bit::

    python tests/studies/fingerprints.py --write before.json
    # ... the change ...
    python tests/studies/fingerprints.py --check before.json

``--check`` prints every key whose digest differs and exits 1 if any does.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import planners
import vo_gym

PLANNERS = ("vo", "vo-mpc", "vo-tree", "orca", "straight", "apf", "dwa", "mpc", "ppo")
SEEDS = (11, 12)
STEPS = 60


def cases() -> list[tuple[str, dict, str]]:
    """(env id, make kwargs, label) for every id, and the crowd's two robot models."""
    out = []
    for env_id in vo_gym.ENV_IDS:
        out.append((env_id, {}, env_id))
        if "Crowd" in env_id:
            out.append((env_id, {"robot_model": "holonomic"}, env_id + "[holonomic]"))
    return out


def fingerprint(env_id: str, kwargs: dict, planner: str, seed: int) -> str | None:
    """The episode's digest, or None where the planner does not apply (no shipped model)."""
    env = gym.make(env_id, **kwargs)
    try:
        policy = planners.make(planner, env)
    except (FileNotFoundError, ValueError, ImportError):
        return None
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    for _ in range(STEPS):
        action = np.asarray(policy.act(obs))
        h.update(np.ascontiguousarray(action, dtype=np.float64).tobytes())
        obs, reward, terminated, truncated, info = env.step(action)
        for key in sorted(obs):
            h.update(np.ascontiguousarray(obs[key]).tobytes())
        h.update(np.float64(reward).tobytes())
        if terminated or truncated:
            break
    h.update(str(info.get("outcome")).encode())
    env.close()
    return h.hexdigest()


def all_fingerprints() -> dict[str, str]:
    out: dict[str, str] = {}
    for env_id, kwargs, label in cases():
        for planner in PLANNERS:
            for seed in SEEDS:
                digest = fingerprint(env_id, kwargs, planner, seed)
                if digest is not None:
                    out[f"{label}|{planner}|{seed}"] = digest
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, help="write the fingerprints to this JSON file")
    group.add_argument("--check", type=Path, help="compare with the fingerprints in this file")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    now = all_fingerprints()
    took = time.perf_counter() - start
    if args.write:
        args.write.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
        print(f"{len(now)} fingerprints written to {args.write} in {took:.0f} s")
        return 0
    before = json.loads(args.check.read_text())
    differ = sorted(k for k in before.keys() | now.keys() if before.get(k) != now.get(k))
    for key in differ:
        print(f"DIFFERS {key}: {before.get(key)} -> {now.get(key)}")
    print(f"{len(now)} fingerprints, {len(differ)} differ ({took:.0f} s)")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
