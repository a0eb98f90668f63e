"""The native vector env's throughput beside SyncVectorEnv and the single env, and PPO on it.

Run: python tests/speed/bench_vector.py [--steps S] [--rounds R] [--quick]
     [--no-training] [--ppo-steps P] [--crowd] [--out DIR]

Throughput: ``vo_gym/Crossing-v1`` with 10 constant-velocity obstacles
(``n_obstacles_range=(10, 10)``), the robots standing still so that no episode ends:
env steps per second (copies x steps) of the native vector env
(:class:`envs.vector.VoGymVectorEnv`) for N = 1, 4, 16, 64 and 256, of
``gymnasium.vector.SyncVectorEnv`` over N ``gymnasium.make`` envs of the same N, and of
one ``gymnasium.make`` env (all wrappers). Each round runs every loop in turn (so that
the loops of a round see the same load, as ``bench_env.py`` does) and the medians over
``--rounds`` rounds are printed, with native / single and native / sync. Beside them, the
floor at N = 64: the copies' Chipmunk calls alone (each copy's one batched body set and
its physics steps, as :class:`envs.world.WorldBatch` makes them), as a share of the
native step and in single-env steps/s (what N = 64 could reach if nothing but pymunk
remained). And the same at N = 64 with seeded random actions, so that episodes end and
reset as in training (the wheels then turn at most steps; the still
robots above let the batch skip the math functions of unchanged angles).

Training: stable-baselines3's PPO (``MlpPolicy``, vo-gym's PPO hyperparameters with
``n_steps`` 256 per env, 10 epochs, VecNormalize, one torch thread, seed 0) with 16 envs
for ``--ppo-steps`` steps, updates included, ``--repeat`` rounds of the three in turn
(medians of the rates and of the per-round ratios), on (a) an env of the same spaces whose step
costs nothing (the free env of ``bench_training.py``) in a DummyVecEnv, (b) the training
env of ``vo_gym/Crossing-v1`` (the default scene) in a DummyVecEnv and (c) the same on the
native env (:class:`vo_gym.rl.native.NativeVecEnv`); the ratios to (a) are printed.

``--crowd``: only ``vo_gym/Crowd-v1``'s throughput (:class:`envs.vector.CrowdVectorEnv`):
5 ORCA people who see the robots (``robot_visible=True``, so that the still robots are
not walked into and no episode ends; ``time_limit`` 10^6 s), env steps/s of the native
env and of SyncVectorEnv for N = 1, 16 and 64 and of one ``gymnasium.make`` env, the
people's floor at N = 64 (each copy's own people model stepped alone: ``see_robot`` and
``step``, its RVO2 simulator's calls included) as a share of the native step, and the
default scene (people who do not see the robot) at N = 64 with seeded random actions, so
that episodes end and reset.

``--spaces``: the choice of one pymunk space per copy, measured: the floor's bodies of
``bench_env.py`` (a sensor robot and 10 kinematic discs) for 64 copies, stepped as 64
spaces (one ``Space.step`` each) or as 2 shared spaces of 32 copies told apart by
collision filtering (one category bit per copy), every copy at the same coordinates (a
copy cannot be shifted: its floats would change).

Rates are per CPU second of this thread (``time.thread_time``, which waiting for the CPU
does not inflate); ``--wall`` uses wall-clock time instead. The machine may be shared:
the load average before and after is printed (and recorded).

``--out DIR`` also writes the figures to ``DIR/vector.json`` (``DIR/vector_crowd.json``
with ``--crowd``) and appends the run's command, date and commit to
``DIR/provenance.json`` (the committed run is ``docs/results/vector/``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import pymunk
from bench_env import FLOOR_RADIUS, FLOOR_VELOCITY, Clock, env_loop, floor_bodies

import vo_gym  # noqa: F401
from envs.vector import make_vector_env

ENV_ID = "vo_gym/Crossing-v1"
SCENE = {"n_obstacles_range": (10, 10)}
SIZES = (1, 4, 16, 64, 256)
NEVER = 10**9  # max_episode_steps: no truncation within a benchmark


CROWD_ID = "vo_gym/Crowd-v1"
CROWD_SCENE = {"robot_visible": True, "time_limit": 1.0e6}
CROWD_SIZES = (1, 16, 64)


def _stepping(envs: Any, n: int) -> Callable[[int], None]:
    """A function stepping vector env ``envs`` of ``n`` copies k times with the robots
    still, after a reset (seed 0) and 20 warm-up steps."""
    envs.reset(seed=0)
    actions = np.zeros((n, 2), dtype=np.float32)
    for _ in range(20):
        envs.step(actions)

    def run(k: int) -> None:
        for _ in range(k):
            envs.step(actions)

    return run


def native_loop(
    n: int, env_id: str = ENV_ID, scene: dict[str, Any] = SCENE
) -> Callable[[int], None]:
    """A function stepping the native vector env of ``n`` copies (robots still) k times."""
    envs = make_vector_env(env_id, n, NEVER, **scene)
    run = _stepping(envs, n)
    run.envs = envs  # type: ignore[attr-defined]  (floor_loop reads its worlds)
    return run


def floor_loop(native: Callable[[int], None]) -> Callable[[int], None]:
    """A function making k times only the Chipmunk calls of one step of ``native``'s
    copies: each copy's batched body set and its ``cpSpaceStep`` substeps."""
    envs = native.envs  # type: ignore[attr-defined]
    dt = envs.config.dt
    calls = []
    for _world, substeps, call in envs._worlds._held:
        array, each_body, handle, iterator, data, cp_step = call[:6]
        calls.append((array, each_body, handle, iterator, data, cp_step, substeps, dt / substeps))

    def run(k: int) -> None:
        for _ in range(k):
            for array, each_body, handle, iterator, data, cp_step, substeps, h in calls:
                array.num = 0
                each_body(handle, iterator, data)
                for _ in range(substeps):
                    cp_step(handle, h)

    return run


def same_episodes_loop(
    n: int, env_id: str = ENV_ID, scene: dict[str, Any] = SCENE
) -> Callable[[int], None]:
    """The single env on the native loop's episodes: ``n`` ``gymnasium.make`` envs
    seeded as :func:`native_loop`'s copies (0, 1, ..., n-1) and warmed up as they are
    (20 steps, robots still); ``run(k)`` steps each env k times in a row, alone, so that
    the envs pass through the same episode steps as the native copies do in their k
    steps. Its rate is the single env's on the same states (the physics is dearer early
    in an episode, while the obstacles still cross the robot's region)."""
    singles = [gym.make(env_id, max_episode_steps=NEVER, **scene) for _ in range(n)]
    action = np.zeros(2, dtype=np.float32)
    steps = [env.step for env in singles]
    for i, env in enumerate(singles):
        env.reset(seed=i)
        for _ in range(20):
            env.step(action)

    def run(k: int) -> None:
        for step in steps:
            for _ in range(k):
                step(action)

    return run


def sync_loop(n: int, env_id: str = ENV_ID, scene: dict[str, Any] = SCENE) -> Callable[[int], None]:
    """The same for ``gymnasium.vector.SyncVectorEnv`` of ``n`` ``gymnasium.make`` envs."""
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, max_episode_steps=NEVER, **scene)] * n
    )
    return _stepping(envs, n)


def driving_loops(
    n: int, env_id: str = ENV_ID, scene: dict[str, Any] = SCENE
) -> dict[str, Callable[[int], None]]:
    """Loops of ``n`` copies driven by the same seeded random actions in [-1, 1] (so that
    episodes end and reset, as in training): the native env, SyncVectorEnv, and one
    ``gymnasium.make`` env taking copy 0's actions."""
    native = make_vector_env(env_id, n, **scene)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, **scene)] * n)
    single = gym.make(env_id, **scene)
    actions = np.random.default_rng(0).uniform(-1, 1, (4096, n, 2)).astype(np.float32)
    native.reset(seed=0)
    sync.reset(seed=0)
    single.reset(seed=0)
    clock = {"native": 0, "sync": 0, "single": 0}

    def vector(envs: gym.vector.VectorEnv, name: str) -> Callable[[int], None]:
        def run(k: int) -> None:
            t = clock[name]
            for j in range(t, t + k):
                envs.step(actions[j % len(actions)])
            clock[name] = t + k

        return run

    def one(k: int) -> None:
        t = clock["single"]
        for j in range(t, t + k):
            _, _, term, trunc, _ = single.step(actions[j % len(actions), 0])
            if term or trunc:
                single.reset()
        clock["single"] = t + k

    return {"native": vector(native, "native"), "sync": vector(sync, "sync"), "single": one}


def rate(run: Callable[[int], None], copies: int, steps: int, clock: Clock) -> float:
    """Env steps per second of ``run`` stepping ``copies`` copies about ``steps`` env steps."""
    k = max(5, steps // copies)
    t = clock.now()
    run(k)
    return copies * k / (clock.now() - t)


def _medians(
    loops: dict[str, tuple[Callable[[int], None], int]], rounds: int, steps: int, clock: Clock
) -> dict[str, float]:
    """The median env steps/s of each named (loop, copies) over ``rounds`` rounds, each
    round running every loop in turn."""
    rates: dict[str, list[float]] = {name: [] for name in loops}
    for _ in range(rounds):
        for name, (loop, copies) in loops.items():
            rates[name].append(rate(loop, copies, steps, clock))
    return {key: statistics.median(values) for key, values in rates.items()}


def _curve(med: dict[str, float], sizes: tuple[int, ...]) -> list[dict[str, float]]:
    """Print the single env's rate and the native and sync rates per N, and the single
    env's on the native copies' episodes (``same``); return the rows."""
    one = med["single"]
    print(f"single gymnasium.make env (seed 0, after 200 steps): {one:,.0f}")
    print(
        f"{'N':>4} {'native':>10} {'sync':>10} {'native/single':>14} {'native/sync':>12} "
        f"{'single, same episodes':>22} {'native/it':>10}"
    )
    rows = []
    for n in sizes:
        nat, syn, same = med[f"native {n}"], med[f"sync {n}"], med[f"same {n}"]
        print(
            f"{n:>4} {nat:>10,.0f} {syn:>10,.0f} {nat / one:>14.2f} {nat / syn:>12.2f} "
            f"{same:>22,.0f} {nat / same:>10.2f}"
        )
        rows.append(
            {"n": n, "native": nat, "sync": syn, "native_per_single": nat / one,
             "native_per_sync": nat / syn, "single_same_episodes": same,
             "native_per_single_same_episodes": nat / same}
        )  # fmt: skip
    return rows


def _floor(med: dict[str, float], key: str, what: str) -> tuple[float, float]:
    """Print the rate of the floor loop ``key`` at N = 64, against the single env and as
    a share of the native step; return (rate, share)."""
    floor_rate = med[key]
    share = med["native 64"] / floor_rate
    print(
        f"{what}: {floor_rate:,.0f} env steps/s = {floor_rate / med['single']:.2f} x single; "
        f"{100 * share:.0f}% of the native step"
    )
    return floor_rate, share


def _driving(med: dict[str, float], label: str) -> dict[str, float]:
    """Print the random-action rates at N = 64 (``driving`` loops); return them."""
    drive = {name: med[f"driving {name}"] for name in ("native", "sync", "single")}
    print(
        f"{label}random actions (episodes end and reset), N=64: native "
        f"{drive['native']:,.0f}, sync {drive['sync']:,.0f}, single env "
        f"{drive['single']:,.0f}; native/single {drive['native'] / drive['single']:.2f}, "
        f"native/sync {drive['native'] / drive['sync']:.2f}"
    )
    return {
        **drive,
        "native_per_single": drive["native"] / drive["single"],
        "native_per_sync": drive["native"] / drive["sync"],
    }


def _loops(
    env_id: str, scene: dict[str, Any], sizes: tuple[int, ...], driving_scene: dict[str, Any]
) -> dict[str, tuple[Callable[[int], None], int]]:
    """The single env's, native and sync loops per N and the driving loops at N = 64."""
    loops: dict[str, tuple[Callable[[int], None], int]] = {
        "single": (env_loop(env_id, False, **scene), 1)
    }
    for n in sizes:
        loops[f"native {n}"] = (native_loop(n, env_id, scene), n)
        loops[f"sync {n}"] = (sync_loop(n, env_id, scene), n)
        loops[f"same {n}"] = (same_episodes_loop(n, env_id, scene), n)
    for name, loop in driving_loops(64, env_id, driving_scene).items():
        loops[f"driving {name}"] = (loop, 1 if name == "single" else 64)
    return loops


def throughput(steps: int, rounds: int, clock: Clock) -> dict[str, Any]:
    """Print the throughput table (see the module docstring); return its figures."""
    loops = _loops(ENV_ID, SCENE, SIZES, SCENE)
    loops["floor 64"] = (floor_loop(loops["native 64"][0]), 64)
    med = _medians(loops, rounds, steps, clock)
    one = med["single"]
    print(f"{ENV_ID}, 10 obstacles, robots still: env steps/s, medians of {rounds} rounds")
    rows = _curve(med, SIZES)
    floor_rate, share = _floor(med, "floor 64", "floor at N=64 (the copies' Chipmunk calls alone)")
    return {
        "driving_64": _driving(med, ""),
        "env_id": ENV_ID,
        "scene": {"n_obstacles_range": list(SCENE["n_obstacles_range"])},
        "rounds": rounds,
        "steps_per_loop": steps,
        "single": one,
        "rows": rows,
        "floor_64": {"chipmunk": floor_rate, "per_single": floor_rate / one, "share": share},
    }


def people_loop(n: int) -> Callable[[int], None]:
    """A function making k times only the people's part of one step of a native
    Crowd-v1 env of ``n`` copies: each copy's ``see_robot`` and people ``step`` (the
    single env's motion model and its own RVO2 simulator)."""
    envs = make_vector_env(CROWD_ID, n, NEVER, **CROWD_SCENE)
    envs.reset(seed=0)
    dt = envs.config.dt
    radius = envs.config.robot.radius
    people = [env._episode.motion for env in envs.envs]

    def run(k: int) -> None:
        for _ in range(k):
            for motion in people:
                motion.see_robot((0.0, -4.0), (0.0, 0.0), radius)
                motion.step(dt)

    return run


def crowd_throughput(steps: int, rounds: int, clock: Clock) -> dict[str, Any]:
    """Print Crowd-v1's throughput table (``--crowd``, see the module docstring); return
    its figures."""
    loops = _loops(CROWD_ID, CROWD_SCENE, CROWD_SIZES, {})
    loops["people 64"] = (people_loop(64), 64)
    med = _medians(loops, rounds, steps, clock)
    one = med["single"]
    print(
        f"{CROWD_ID}, 5 ORCA people who see the robots, robots still: env steps/s, "
        f"medians of {rounds} rounds"
    )
    rows = _curve(med, CROWD_SIZES)
    what = "people's floor at N=64 (each copy's people model alone, RVO2 included)"
    people_rate, share = _floor(med, "people 64", what)
    return {
        "env_id": CROWD_ID,
        "scene": dict(CROWD_SCENE),
        "rounds": rounds,
        "steps_per_loop": steps,
        "single": one,
        "rows": rows,
        "people_64": {"people": people_rate, "per_single": people_rate / one, "share": share},
        "driving_64": _driving(med, "default scene (people who do not see the robot), "),
    }


def training(ppo_steps: int, repeat: int, clock: Clock) -> dict[str, Any]:
    """Print PPO's 16-env training rates on the free env, Dummy and native Crossing: the
    three runs in turn ``repeat`` times, medians of the rates and of the per-round ratios."""
    from bench_training import null_env_class, sb3_ppo_seconds
    from stable_baselines3.common.vec_env import DummyVecEnv

    from vo_gym.rl.environments import make_training_env
    from vo_gym.rl.native import NativeVecEnv

    n, n_steps = 16, 256
    size = NativeVecEnv(ENV_ID, 1).observation_space.shape[0]
    rates: dict[str, list[float]] = {"free": [], "dummy": [], "native": []}
    for _ in range(repeat):
        free = sb3_ppo_seconds(null_env_class(size), ppo_steps, n_steps, n, timer=clock.now)
        rates["free"].append(ppo_steps / free)
        dummy_venv = DummyVecEnv([lambda: make_training_env(ENV_ID)] * n)
        dummy = sb3_ppo_seconds(None, ppo_steps, n_steps, n, dummy_venv, clock.now)
        rates["dummy"].append(ppo_steps / dummy)
        native = sb3_ppo_seconds(None, ppo_steps, n_steps, n, NativeVecEnv(ENV_ID, n), clock.now)
        rates["native"].append(ppo_steps / native)
    med = {key: statistics.median(values) for key, values in rates.items()}
    ratio = {
        key: statistics.median([r / f for r, f in zip(rates[key], rates["free"], strict=True)])
        for key in ("dummy", "native")
    }
    print(
        f"PPO MlpPolicy, {n} envs, {ppo_steps} steps (n_steps {n_steps}, 10 epochs, "
        f"updates included), env steps/s, medians of {repeat} rounds:"
    )
    print(f"  free env (SB3's loop, a step costing nothing): {med['free']:,.0f}")
    print(f"  {ENV_ID} DummyVecEnv: {med['dummy']:,.0f}  ratio to free {ratio['dummy']:.2f}")
    print(f"  {ENV_ID} native:      {med['native']:,.0f}  ratio to free {ratio['native']:.2f}")
    print("  per round (free, dummy, native):")
    for f, d, nat in zip(rates["free"], rates["dummy"], rates["native"], strict=True):
        print(f"    {f:,.0f}  {d:,.0f}  {nat:,.0f}")
    return {
        "n_envs": n,
        "ppo_steps": ppo_steps,
        "n_steps": n_steps,
        "repeat": repeat,
        "rates": rates,
        "median": med,
        "ratio_to_free": ratio,
    }


def shared_floor(copies: int, n_bodies: int) -> pymunk.Space:
    """One space holding ``copies`` copies of the floor's bodies (as
    :func:`bench_env.floor_bodies` places them), copy j filtered to category bit j."""
    space = pymunk.Space()
    for j in range(copies):
        group = pymunk.ShapeFilter(categories=1 << j, mask=1 << j)
        robot = pymunk.Body(1.0, float("inf"))
        shape = pymunk.Circle(robot, FLOOR_RADIUS)
        shape.sensor = True
        shape.filter = group
        space.add(robot, shape)
        for i in range(n_bodies):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body.position = (i * 2.0, 5.0)
            body.velocity = FLOOR_VELOCITY
            disc = pymunk.Circle(body, FLOOR_RADIUS)
            disc.filter = group
            space.add(body, disc)
    return space


def spaces_choice(rounds: int, clock: Clock, copies: int = 64, n_bodies: int = 10) -> None:
    """Print the physics step of ``copies`` copies: one space each against shared spaces
    of 32 copies with collision filtering (see the module docstring)."""
    separate = [floor_bodies(n_bodies)[0] for _ in range(copies)]
    for space in separate:
        for body in space.bodies:
            if body.body_type == pymunk.Body.KINEMATIC:
                body.velocity = FLOOR_VELOCITY
    shared = [shared_floor(32, n_bodies) for _ in range(copies // 32)]
    times: dict[str, list[float]] = {"one space per copy": [], "shared, filtered": []}
    for _ in range(rounds):
        for name, group in (("one space per copy", separate), ("shared, filtered", shared)):
            t = clock.now()
            for _ in range(200):
                for space in group:
                    space.step(0.1)
            times[name].append((clock.now() - t) / 200)
    print(f"physics of {copies} copies ({n_bodies} discs each), one step, medians of {rounds}:")
    for name, values in times.items():
        print(f"  {name:<20} {1e6 * statistics.median(values):8.1f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4096, help="env steps per loop per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="1024 steps, 3 rounds, PPO 4096")
    parser.add_argument("--wall", action="store_true", help="wall-clock time, not CPU time")
    parser.add_argument("--no-training", action="store_true", help="throughput only")
    parser.add_argument("--ppo-steps", type=int, default=16384)
    parser.add_argument("--repeat", type=int, default=3, help="rounds of the PPO runs")
    parser.add_argument("--spaces", action="store_true", help="only the pymunk spaces choice")
    parser.add_argument("--crowd", action="store_true", help="only Crowd-v1's throughput")
    parser.add_argument("--out", type=Path, help="write DIR/vector.json and DIR/provenance.json")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    if args.quick:
        args.steps, args.rounds, args.ppo_steps, args.repeat = 1024, 3, 4096, 1
    clock = Clock(args.wall)
    print(f"load before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    if args.spaces:
        spaces_choice(args.rounds, clock)
        print(f"load after: {os.getloadavg()[0]:.2f}")
        return
    load_before = os.getloadavg()[0]
    name = "vector_crowd.json" if args.crowd else "vector.json"
    if args.crowd:
        result: dict[str, Any] = {"crowd": crowd_throughput(args.steps, args.rounds, clock)}
    else:
        result = {"throughput": throughput(args.steps, args.rounds, clock)}
        if not args.no_training:
            result["training"] = training(args.ppo_steps, args.repeat, clock)
    load_after = os.getloadavg()[0]
    print(f"load after: {load_after:.2f}")
    if args.out is not None:
        write_result(args.out, result, load_before, load_after, args.wall, name)


def write_result(
    out: Path,
    result: dict[str, Any],
    load_before: float,
    load_after: float,
    wall: bool,
    name: str = "vector.json",
) -> None:
    """Write ``out/name`` (the figures, the machine and its load) and append the run to
    ``out/provenance.json``."""
    from vo_gym.evaluation.provenance import provenance, write_provenance

    out.mkdir(parents=True, exist_ok=True)
    record = {
        **provenance(),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}",
        "load_average": {"before": load_before, "after": load_after},
        "clock": "wall" if wall else "thread CPU time",
        **result,
    }
    (out / name).write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    write_provenance(out, record["command"], load_average=record["load_average"])
    print(f"wrote {out / name}")


if __name__ == "__main__":
    main()
