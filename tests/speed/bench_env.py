"""Env steps per second without rendering, beside a bare pymunk loop as the floor.

Run: python tests/speed/bench_env.py [--steps N] [--rounds R] [--quick] [--pieces]

For 5, 10, 20 and 50 constant-velocity obstacles: the steps/s of
``gymnasium.make("vo_gym/Crossing-v1")`` (all wrappers), of the unwrapped env, and of a
bare pymunk loop holding the same bodies (one space.step per control step, velocities
set, no sensing, no rewards), and the ratio env / floor; beside them the skeleton, an
env with Crossing-v1's spaces and step contract that does only the floor's pymunk work
and what the contract asks (observation and info built, see :class:`SkeletonEnv`):
skeleton / floor is the share of the ratio the API alone takes. Then ``vo_gym/Crowd-v1`` with
10 and 20 ORCA people (through ``gymnasium.make``, the robot standing still), beside
the peers measured on this machine with 10 moving agents: IR-SIM (installed with the
``crowd`` extra) in the same run, in a subprocess of this interpreter (``--irsim
PYTHON`` for another one, ``--irsim none`` to skip it) with its own world file of 10
wandering RVO agents; CrowdNav and highway-env (and IR-SIM when it cannot run) as the
figures of an earlier measurement, labelled so.

The machine may be shared: each row runs ``--rounds`` rounds of ``--steps`` steps of
every loop in turn (env, unwrapped, floor, ...), so that the loops of a round see the
same load, and prints the median over the rounds of each rate and of the per-round
ratio. Rates are per CPU second of this thread (``time.thread_time``), which waiting for
the CPU does not inflate; ``--wall`` uses wall-clock time instead.

``--pieces`` times instead each piece of Crossing-v1's step at 10 obstacles in a loop of
its own, their sum, and the whole step (:func:`pieces`).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from typing import ClassVar

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import pymunk

import vo_gym  # noqa: F401

PEERS_EARLIER = {"IR-SIM": 1_046.0, "CrowdNav": 1_589.0, "highway-env": 43.0}
"""Peers' steps/s with 10 moving agents, headless, measured earlier on this machine
(issue #15); printed when a peer cannot be run here."""

IRSIM_WORLD = """\
world:
  height: 20
  width: 20
  step_time: 0.1
  sample_time: 0.1
  collision_mode: 'unobstructed'
robot:
  - kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.3}
    state: [1, 1, 0]
    goal: [19, 19, 0]
obstacle:
  - number: 10
    distribution: {name: 'random', range_low: [2, 2, -3.14], range_high: [18, 18, 3.14]}
    kinematics: {name: 'omni'}
    shape: {name: 'circle', radius: 0.3}
    behavior: {name: 'rvo', wander: True, range_low: [2, 2, -3.14],
               range_high: [18, 18, 3.14], vxmax: 1.0, vymax: 1.0, factor: 1.0}
    vel_max: [1.0, 1.0]
"""
"""IR-SIM's own world file for 10 ORCA (RVO) agents wandering around a robot."""

IRSIM_LOOP = """\
import sys, time
import irsim
env = irsim.make(sys.argv[1], display=False)
for _ in range(50):
    env.step()
t = time.thread_time() if sys.argv[3] == "cpu" else time.perf_counter()
for _ in range(int(sys.argv[2])):
    env.step()
now = time.thread_time() if sys.argv[3] == "cpu" else time.perf_counter()
print(int(sys.argv[2]) / (now - t))
"""


class Clock:
    """The timer of the run: thread CPU time (default) or wall-clock time [s]."""

    def __init__(self, wall: bool) -> None:
        self.now = time.perf_counter if wall else time.thread_time


def env_loop(env_id: str, unwrapped: bool, **options: object) -> Callable[[int], None]:
    """A function stepping one env (the robot standing still, no episode end) n times."""
    env = gym.make(env_id, max_episode_steps=10**9, **options)
    target = env.unwrapped if unwrapped else env
    env.reset(seed=0)
    action = np.zeros(2, dtype=np.float32)  # stand still: no episode ends
    for _ in range(200):
        target.step(action)

    def run(n: int) -> None:
        for _ in range(n):
            target.step(action)

    return run


FLOOR_RADIUS = 0.4
"""The floor's robot and discs' radius [m]."""


def floor_bodies(n_bodies: int) -> tuple[pymunk.Space, pymunk.Body, list[pymunk.Body]]:
    """The floor's bare pymunk space: a robot (a sensor disc) and ``n_bodies`` kinematic
    discs of radius :data:`FLOOR_RADIUS` in a row; returns (space, robot, discs)."""
    space = pymunk.Space()
    robot = pymunk.Body(1.0, float("inf"))
    shape = pymunk.Circle(robot, FLOOR_RADIUS)
    shape.sensor = True
    space.add(robot, shape)
    bodies = []
    for i in range(n_bodies):
        b = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        b.position = (i * 2.0, 5.0)
        space.add(b, pymunk.Circle(b, FLOOR_RADIUS))
        bodies.append(b)
    return space, robot, bodies


FLOOR_VELOCITY = (0.1, -0.1)
"""Every floor disc's velocity [m/s]."""


def pymunk_loop(n_bodies: int) -> Callable[[int], None]:
    """The floor: :func:`floor_bodies`, their velocities set and one space.step per
    control step."""
    space, robot, bodies = floor_bodies(n_bodies)
    vel = [FLOOR_VELOCITY] * n_bodies

    def run(n: int) -> None:
        for _ in range(n):
            robot.velocity = (0.0, 0.0)
            for b, v in zip(bodies, vel, strict=True):
                b.velocity = v
            space.step(0.1)

    return run


class SkeletonEnv(gym.Env):
    """The least a Python env with Crossing-v1's spaces and step contract can do.

    Its step is the floor's pymunk work (the robot's and the obstacles' velocities set,
    one ``space.step``) plus what the contract asks of any step: the action read, the
    Dict observation of Crossing-v1's keys, shapes and dtypes written into kept buffers
    (the robot's pose read from pymunk, the obstacles' positions advanced in one numpy
    operation, as an env that moves them itself knows them) and handed out as new
    arrays, a float reward, and the ``info`` keys of :mod:`vo_gym.interface`
    (``rewards`` with the five named terms, ``is_success``, ``clearance``, ``time``).
    No robot model, motion models, sensing, reward terms, termination or clearance are
    computed: the ratio skeleton / floor is what the API alone costs on top of pymunk.
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, n_bodies: int, observation_space: gym.spaces.Dict, dt: float) -> None:
        self.observation_space = observation_space
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.dt = dt
        self.space, self.robot, self.bodies = floor_bodies(n_bodies)
        self.vel = [FLOOR_VELOCITY] * n_bodies
        # one work buffer per dtype, every key a slice of it (as vo-gym's sensor keeps
        # them); a step hands out one copy per dtype, so each observation is new data
        self.groups: list[tuple[np.ndarray, list[tuple[str, slice]]]] = []
        for dtype in dict.fromkeys(sp.dtype for sp in observation_space.spaces.values()):
            keys = [
                (k, sp.shape[0]) for k, sp in observation_space.spaces.items() if sp.dtype == dtype
            ]
            ends = np.cumsum([size for _, size in keys])
            slices = [
                (k, slice(int(e - size), int(e))) for (k, size), e in zip(keys, ends, strict=True)
            ]
            self.groups.append((np.zeros(int(ends[-1]), dtype), slices))
        self.work = {k: buf[sl] for buf, slices in self.groups for k, sl in slices}
        self.work["obstacle_mask"][:n_bodies] = 1
        # rows (x, y, vx, vy, radius) of the obstacle table, a view of the work buffer
        self.table = self.work["obstacles"][: 5 * n_bodies].reshape(n_bodies, 5)
        self.table[:, 2:] = (*FLOOR_VELOCITY, FLOOR_RADIUS)
        self.positions = np.array([tuple(b.position) for b in self.bodies]).reshape(-1, 2)
        self.displacement = np.array(FLOOR_VELOCITY) * dt
        self.t = 0.0

    def _observation(self) -> dict[str, np.ndarray]:
        obs: dict[str, np.ndarray] = {}
        for buf, slices in self.groups:
            copy = buf.copy()
            for k, sl in slices:
                obs[k] = copy[sl]
        return obs

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.t = 0.0
        return self._observation(), {}

    def step(self, action: np.ndarray):
        ax, ay = float(action[0]), float(action[1])
        self.robot.velocity = (ax, ay)
        for b, v in zip(self.bodies, self.vel, strict=True):
            b.velocity = v
        self.space.step(self.dt)
        self.t += self.dt
        work = self.work
        x, y = self.robot.position
        work["robot"][:4] = (x, y, ax, ay)
        self.positions += self.displacement  # the obstacles' positions, known to the env
        self.table[:, :2] = self.positions
        info = {
            "rewards": dict.fromkeys(("progress", "goal", "collision", "time", "smoothness"), 0.0),
            "is_success": False,
            "clearance": 1.0,
            "time": self.t,
        }
        return self._observation(), 0.0, False, False, info


SKELETON_ID = "vo_gym_bench/Skeleton-v0"


def skeleton_loop(n_bodies: int, crossing_space: gym.spaces.Dict) -> Callable[[int], None]:
    """:class:`SkeletonEnv` through ``gymnasium.make``, with the wrappers of vo-gym's ids
    (``EpisodeOutcome`` after ``TimeLimit``)."""
    if SKELETON_ID not in gym.registry:
        outcome = gym.spec("vo_gym/Crossing-v1").additional_wrappers
        gym.register(SKELETON_ID, SkeletonEnv, additional_wrappers=outcome)
    return env_loop(SKELETON_ID, False, n_bodies=n_bodies, observation_space=crossing_space, dt=0.1)


def pieces(steps: int, rounds: int, clock: Clock) -> None:
    """Each piece of Crossing-v1's step at 10 obstacles timed in a loop of its own (hot:
    its code and data stay in the caches), beside the whole step.

    The pieces are the unwrapped env's own methods, called with the state of an episode
    200 steps in (the robot standing still); the motion model steps by 1 ns, so the
    obstacles stay where they are. Each round of a whole step starts from that state.
    The pieces' sum against the whole step shows what they cost when they run together
    (the glue between them, colder caches).
    """
    from envs.rewards import weighted_sum

    env = gym.make("vo_gym/Crossing-v1", max_episode_steps=10**9, n_obstacles_range=(10, 10))
    raw = env.unwrapped
    action = np.zeros(2, dtype=np.float32)

    def warm() -> None:  # the same episode, 200 steps in
        env.reset(seed=0)
        for _ in range(200):
            env.step(action)

    warm()
    ep, cfg = raw._episode, raw.config
    terms = raw._reward_terms((0.0, 0.0), False, False)
    here = ep.obstacle_positions
    calls: dict[str, Callable[[], object]] = {
        "action and wheel controller": lambda: raw._apply_action(action),
        "motion models": lambda: ep.motion.step(1e-9),
        "pymunk world (substeps)": lambda: ep.world.step(
            cfg.dt, ep.substeps, (0, 0), 0, here, here
        ),
        "route (goal reached?)": raw._update_route,
        "observation": raw._observe,
        "reward terms and sum": lambda: weighted_sum(
            raw._reward_terms((0.0, 0.0), False, False), cfg.reward_weights
        ),
        "info (with clearance)": lambda: raw._info(terms, False, [], False),
    }
    wholes = {
        "step, unwrapped": lambda: raw.step(action),
        "step, gymnasium.make": lambda: env.step(action),
    }

    def per_call(fn: Callable[[], object], advances: bool = False) -> float:
        times = []
        for _ in range(rounds):
            if advances:  # each round from the same state
                warm()
            t = clock.now()
            for _ in range(steps):
                fn()
            times.append((clock.now() - t) / steps * 1e6)
        return float(np.median(times))

    print("\nCrossing-v1, 10 obstacles: each piece of the step in a loop of its own [us]")
    total = 0.0
    for name, fn in calls.items():
        us = per_call(fn)
        total += us
        print(f"  {name:<30} {us:6.2f}")
    print(f"  {'sum of the pieces':<30} {total:6.2f}")
    for name, fn in wholes.items():
        print(f"  {name:<30} {per_call(fn, advances=True):6.2f}")


def interleaved(
    loops: dict[str, Callable[[int], None]], steps: int, rounds: int, clock: Clock
) -> dict[str, np.ndarray]:
    """Steps/s of each loop in each round (rounds, in turn): name -> (rounds,)."""
    rates: dict[str, list[float]] = {name: [] for name in loops}
    for _ in range(rounds):
        for name, run in loops.items():
            t = clock.now()
            run(steps)
            rates[name].append(steps / (clock.now() - t))
    return {name: np.array(r) for name, r in rates.items()}


def irsim_rate(python: str, steps: int, wall: bool) -> float | None:
    """IR-SIM's steps/s with 10 RVO agents, run by ``python`` (None if it fails)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        world = os.path.join(tmp, "world.yaml")
        with open(world, "w") as f:
            f.write(IRSIM_WORLD)
        try:
            out = subprocess.run(
                [python, "-c", IRSIM_LOOP, world, str(steps), "wall" if wall else "cpu"],
                capture_output=True,
                text=True,
                timeout=600,
                check=True,
                env={**os.environ, "MPLBACKEND": "Agg"},
            )
        except (OSError, subprocess.SubprocessError) as exc:
            print(f"  (IR-SIM did not run: {exc})", file=sys.stderr)
            return None
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2_000, help="steps per loop and round")
    parser.add_argument("--rounds", type=int, default=7, help="rounds per row (median)")
    parser.add_argument("--quick", action="store_true", help="500 steps x 3 rounds")
    parser.add_argument("--wall", action="store_true", help="wall-clock instead of CPU time")
    parser.add_argument(
        "--irsim",
        metavar="PYTHON",
        default=sys.executable if importlib.util.find_spec("irsim") else "none",
        help="the interpreter that runs IR-SIM ('none': skip; default: this one if it has irsim)",
    )
    parser.add_argument(
        "--pieces", action="store_true", help="only the step's pieces at 10 obstacles"
    )
    args = parser.parse_args()
    steps, rounds = (500, 3) if args.quick else (args.steps, args.rounds)
    clock = Clock(args.wall)
    if args.pieces:
        pieces(10 * steps, rounds, clock)
        return
    unit = "wall" if args.wall else "CPU"
    print(f"steps/s per {unit} second, median of {rounds} rounds of {steps} steps")
    print(
        f"{'obstacles':>9} {'make()':>9} {'unwrapped':>10} {'skeleton':>9} {'floor':>9} "
        f"{'make/floor':>11} {'skeleton/floor':>15}"
    )
    for n in (5, 10, 20, 50):
        options = {"n_obstacles_range": (n, n), "max_obstacles": max(n, 10)}
        space = gym.make("vo_gym/Crossing-v1", **options).observation_space
        loops = {
            "make": env_loop("vo_gym/Crossing-v1", False, **options),
            "raw": env_loop("vo_gym/Crossing-v1", True, **options),
            "skeleton": skeleton_loop(n, space),
            "floor": pymunk_loop(n),
        }
        r = interleaved(loops, steps, rounds, clock)
        ratio = float(np.median(r["floor"] / r["make"]))
        skeleton = float(np.median(r["floor"] / r["skeleton"]))
        med = {k: float(np.median(v)) for k, v in r.items()}
        rates = (
            f"{med['make']:>9,.0f} {med['raw']:>10,.0f} {med['skeleton']:>9,.0f} "
            f"{med['floor']:>9,.0f}"
        )
        print(f"{n:>9} {rates} {ratio:>10.2f}x {skeleton:>14.2f}x")
    print("\nvo_gym/Crowd-v1, ORCA people (gymnasium.make), beside peers with 10 agents")
    crowd = {}
    for n in (10, 20):
        options = {"n_people": n, "max_obstacles": max(n, 10)}
        crowd[n] = interleaved(
            {"crowd": env_loop("vo_gym/Crowd-v1", False, **options)}, steps, rounds, clock
        )["crowd"]
        print(f"  Crowd-v1, {n} ORCA people: {float(np.median(crowd[n])):,.0f} steps/s")
    ten = float(np.median(crowd[10]))
    irsim = None
    if args.irsim != "none":
        irsim = irsim_rate(args.irsim, max(steps // 4, 200), args.wall)
    peers = dict(PEERS_EARLIER)
    if irsim is not None:
        print(f"  IR-SIM, 10 RVO agents, this run: {irsim:,.0f} steps/s")
        print(f"  Crowd-v1 (10) / IR-SIM, this run: {ten / irsim:.1f}x")
        del peers["IR-SIM"]
    for name, rate in peers.items():
        note = textwrap.shorten(f"{name} (earlier measurement, 10 agents, not this run)", 60)
        print(f"  {note}: {rate:,.0f} steps/s; Crowd-v1 (10) / it: {ten / rate:.1f}x")


if __name__ == "__main__":
    main()
