"""SARL as a vo-gym policy: the value network's one-step lookahead over an action set.

At each step (CrowdNav's ``MultiHumanRL.predict``, rewritten and batched):

1. the robot at its goal (within its radius) stops;
2. every candidate velocity v_k is propagated one step Δt with every person at its
   observed velocity (:func:`planners.sarl.core.lookahead`), giving the next joint
   states and CrowdNav's reward r_k of that step;
3. the candidate of largest r_k + γ^(Δt·v_pref)·V(next state_k) is commanded (all K
   next states in one forward pass); in training, with probability ε a uniformly random
   candidate instead.

Candidates. The holonomic robot (``kinematics="holonomic"``) takes CrowdNav's action set
(:func:`planners.sarl.core.action_set`, 81 velocities, v_pref = the spec's top speed)
and reaches the commanded velocity at once. The GBM robot cannot: in one step it reaches
only the annular sector R of :func:`vo_gym.reachable.observed_reach`. Its candidates are
the points of R closest to the 81 velocities of the action set (duplicates dropped), the
commanded velocity is the chosen point itself (commanding a point of R realises it: the
controller's fixed point), and the lookahead moves the robot at that velocity over the
step. Under ``rules="crowdnav"`` this is exact: the env updates the wheels, then moves
the robot kinematically at the velocity they reach (tests/test_sarl_torch.py checks the
predicted end position against the env's). Under ``rules="vo_gym"`` (pymunk) the wheels
ramp during the step and the prediction is an approximation.
"""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from planners.sarl.core import RewardConfig, action_set, lookahead, rotate
from vo_gym.interface import ControlSpec, Observation, parse_observation, velocity_to_action
from vo_gym.validation import check_real

__all__ = ["MODEL_SUFFIX", "SARLPolicy", "default_model_path", "robot_state"]

logger = logging.getLogger(__name__)

MODEL_SUFFIX = ".pt"
"""A SARL model is a torch ``state_dict`` ``<stem>.pt`` beside its metadata ``<stem>.json``."""

_FAR = 1.0e3  # [m] where a stand-in person sits when nobody is observed


def default_model_path(kinematics: str) -> Path:
    """The shipped model for a robot kinematics ("holonomic" or "gbm"):
    ``planners/models/sarl_Crowd-v1.pt``, ``planners/models/sarl_Crowd-v1-gbm.pt``."""
    from planners.rl import MODELS_DIR

    suffix = "" if kinematics == "holonomic" else "-gbm"
    return MODELS_DIR / f"sarl_Crowd-v1{suffix}{MODEL_SUFFIX}"


def robot_state(obs: Observation, spec: ControlSpec) -> np.ndarray:
    """CrowdNav's robot full state (9,): px, py, vx, vy, radius, gx, gy, v_pref, theta
    [m, m/s, rad], v_pref the spec's top speed."""
    return np.array(
        [*obs.position, *obs.velocity, spec.radius, *obs.goal, spec.max_speed, obs.heading]
    )


def human_states(obs: Observation) -> np.ndarray:
    """The observed people (N, 5): px, py, vx, vy, radius [m, m/s]; one far, still stand-in
    when nobody is observed (the network needs a person)."""
    if obs.obstacle_positions.shape[0] == 0:
        return np.array([[_FAR, _FAR, 0.0, 0.0, 0.3]])
    return np.concatenate(
        [obs.obstacle_positions, obs.obstacle_velocities, obs.obstacle_radii[:, None]], axis=1
    )


class SARLPolicy:
    """SARL (Chen, Liu, Kreiss, Alahi, ICRA 2019) driving a vo_gym robot.

    Args:
        spec: the env's control spec (velocity actions; holonomic or GBM kinematics).
        model: a :class:`planners.sarl.network.ValueNetwork`.
        gamma: the discount per second at v_pref = 1 m/s, γ in (0, 1] (CrowdNav: 0.9);
            a step is discounted by γ^(Δt·v_pref).
        epsilon: the probability of a random candidate, in [0, 1] (0 when testing).
        seed: seeds the ε-greedy draws.
        reward: CrowdNav's reward settings (default :class:`RewardConfig`).
    """

    name = "sarl"

    def __init__(
        self,
        spec: ControlSpec,
        model: Any,
        gamma: float = 0.9,
        epsilon: float = 0.0,
        seed: int | None = None,
        reward: RewardConfig | None = None,
    ) -> None:
        if spec.action_mode != "velocity":
            raise ValueError(
                f"SARL commands velocities: the env's action_mode must be 'velocity', "
                f"got {spec.action_mode!r}"
            )
        import torch

        self._torch = torch
        self.spec = spec
        self.model = model
        self.gamma = check_real("gamma", gamma, 0.0, 1.0, low_open=True)
        self.epsilon = check_real("epsilon", epsilon, 0.0, 1.0)
        self.reward = RewardConfig() if reward is None else reward
        self.actions = action_set(spec.max_speed)
        self.discount = self.gamma ** (spec.dt * spec.max_speed)
        self._rng = np.random.default_rng(seed)
        self.last_values: np.ndarray | None = None
        self.last_velocity = np.zeros(2)

    # ------------------------------------------------------------------ loading

    @classmethod
    def load(
        cls, env: Any, path: str | os.PathLike[str] | None = None, **options: Any
    ) -> SARLPolicy:
        """The policy of the model at ``path`` (default: the shipped model for the env's
        robot kinematics, :func:`default_model_path`; ``"shipped:<p>"`` is
        ``planners/models/<p>``).

        Args:
            env: the env (or its control spec) the policy drives.
            path: the model's ``.pt`` (its ``.json`` beside it), or None for the shipped
                model of the env's robot model.
            options: :class:`SARLPolicy`'s keywords (gamma, epsilon, seed); gamma
                defaults to the one the model was trained with.

        Raises:
            FileNotFoundError: no model file there.
            ValueError: a bad option (named in the message).
        """
        import torch

        from planners.base import control_spec_of
        from planners.rl import MODELS_DIR, SHIPPED
        from planners.sarl.network import NetworkConfig, ValueNetwork
        from vo_gym.artifacts import read_metadata

        spec = control_spec_of(env)
        if path is None:
            file = default_model_path(spec.kinematics)
        else:
            text = os.fspath(path)
            file = MODELS_DIR / text[len(SHIPPED) :] if text.startswith(SHIPPED) else Path(text)
        if not file.is_file():
            raise FileNotFoundError(
                f"no SARL model at {file}; train one with `vo-gym train --algo sarl --env "
                f"vo_gym/Crowd-v1` and pass path='<dir>/model.pt'"
            )
        meta = read_metadata(file) or {}
        network = meta.get("network") or {}
        cfg = NetworkConfig(**{k: tuple(v) if isinstance(v, list) else v
                               for k, v in network.items()})  # fmt: skip
        model = ValueNetwork(cfg)
        model.load_state_dict(torch.load(file, map_location="cpu", weights_only=True))
        model.eval()
        trained = meta.get("robot_model")
        if trained is not None and trained != spec.kinematics:
            logger.warning("SARL model %s was trained on the %s robot, runs on %s", file,
                           trained, spec.kinematics)  # fmt: skip
        options.setdefault("gamma", float(meta.get("gamma", 0.9)))
        return cls(spec, model, **options)

    # ------------------------------------------------------------------ acting

    def reset(self, seed: int | None = None) -> None:
        """Start an episode (``seed`` reseeds the ε-greedy draws when given)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def candidates(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """``(moving, commanded)`` (K, 2) [m/s]: the velocity that moves the robot during
        the step and the one commanded (and held at its end), per candidate."""
        if self.spec.kinematics == "holonomic":
            return self.actions, self.actions
        from vo_gym.reachable import observed_reach

        reach = observed_reach(obs, self.spec)
        commanded = np.array([reach.closest(v) for v in self.actions])
        commanded = np.unique(np.round(commanded, 9), axis=0)
        return commanded, commanded

    def values(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """``(scores, commanded)``: r_k + γ^(Δt·v_pref)·V(next_k) of every candidate (K,)
        and its commanded velocity (K, 2) [m/s]."""
        robot = robot_state(obs, self.spec)
        moving, commanded = self.candidates(obs)
        joint, rewards = lookahead(
            robot, human_states(obs), moving, self.spec.dt, self.reward, commanded
        )
        with self._torch.no_grad():
            v = self.model(self._torch.as_tensor(joint, dtype=self._torch.float32))
        return rewards + self.discount * v.numpy()[:, 0].astype(np.float64), commanded

    def joint_state(self, obs: dict[str, np.ndarray] | Observation) -> np.ndarray:
        """The rotated joint state (N, 13) of an observation (what the memory stores)."""
        parsed = obs if isinstance(obs, Observation) else parse_observation(obs)
        return rotate(robot_state(parsed, self.spec), human_states(parsed))

    def velocity(self, obs: Observation) -> np.ndarray:
        """The commanded world velocity (2,) [m/s] for a parsed observation."""
        to_goal = obs.goal - obs.position
        if math.hypot(to_goal[0], to_goal[1]) < self.spec.radius:
            self.last_values = None
            return np.zeros(2)
        if self.epsilon > 0.0 and self._rng.random() < self.epsilon:
            _, commanded = self.candidates(obs)
            self.last_values = None
            return commanded[self._rng.integers(len(commanded))]
        scores, commanded = self.values(obs)
        self.last_values = scores
        return commanded[int(np.argmax(scores))]

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The action (velocity mode, in [-1, 1]^2, float32) for an env observation."""
        velocity = self.velocity(parse_observation(obs))
        self.last_velocity = velocity
        return velocity_to_action(velocity, self.spec)

    def __repr__(self) -> str:
        return f"SARLPolicy(kinematics={self.spec.kinematics!r}, epsilon={self.epsilon})"
