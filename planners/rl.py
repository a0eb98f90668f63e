"""Trained stable-baselines3 models (PPO, SAC, TD3) as vo-gym policies.

``planners.make("ppo", env)`` (likewise "sac", "td3") calls :meth:`RLPolicy.load`::

    import gymnasium as gym, vo_gym, planners
    env = gym.make("vo_gym/SCurve-v1")
    policy = planners.make("ppo", env)                       # the shipped model
    policy = planners.make("sac", env, path="runs/sac/model.zip")

The policy maps the env's raw Dict observation to an action itself: it applies the
observation encoding the model was trained with (:class:`vo_gym.encoding.ObservationEncoder`,
rebuilt from the env's :class:`~vo_gym.interface.ControlSpec` and the encoder settings
saved with the model) and, for models trained under ``VecNormalize``, the saved
observation normalization. It needs no access to the env after loading.

Files. A model ``<stem>.zip`` comes with ``<stem>.json`` (metadata written by
:func:`vo_gym.rl.train`: algorithm, env id, encoder settings, observation
normalization) and possibly ``<stem>_vecnormalize.pkl`` (see :mod:`vo_gym.artifacts`).
The shipped models live in ``planners/models/`` as ``<algo>_<EnvName>.zip``, e.g.
``ppo_SCurve-v0.zip``. For an id with no model of its own version, the model of the
newest earlier version of the same scenario is used (its metadata names the id it was
trained on, and loading it on another id logs a warning).

Torch and stable-baselines3 (the ``[rl]`` extra) are imported only when a model loads.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.artifacts import (
    ALGOS,
    algo_class,
    detect_algo,
    load_obs_normalization,
    metadata_path,
    read_metadata,
)
from vo_gym.encoding import EncoderConfig, ObservationEncoder
from vo_gym.interface import ControlSpec

__all__ = [
    "MODELS_DIR",
    "POLICIES",
    "SHIPPED",
    "RLPolicy",
    "default_model_path",
    "model_file",
    "planner_name",
]

logger = logging.getLogger(__name__)

MODELS_DIR = Path(__file__).resolve().parent / "models"
"""Where the shipped pretrained models live."""


POLICIES = ("mlp", "attention")
"""The policy networks of the shipped models: the flat MLP and the set-attention extractor."""


def planner_name(algo: str, policy: str = "mlp") -> str:
    """The ``planners.make`` name of a trained model, and its shipped files' stem:
    ``"ppo"`` for the MLP, ``"ppo-attention"`` for the attention policy."""
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {list(POLICIES)}, got {policy!r}")
    return algo if policy == "mlp" else f"{algo}-{policy}"


def default_model_path(algo: str, env_id: str, policy: str = "mlp") -> Path:
    """Path of the shipped model for ``algo`` (and ``policy``) on ``env_id`` (which may not exist).

    ``<algo>_<Name>-vN.zip`` (``<algo>-attention_<Name>-vN.zip`` for the attention
    policy) if shipped, else the newest such file of version M < N (a model trained on an
    earlier version of the scenario), else the first path.
    """
    stem = planner_name(algo, policy)
    name = env_id.split("/")[-1]
    exact = MODELS_DIR / f"{stem}_{name}.zip"
    base, sep, version = name.rpartition("-v")
    if exact.is_file() or not (sep and version.isdigit()):
        return exact
    for older in range(int(version) - 1, -1, -1):
        path = MODELS_DIR / f"{stem}_{base}-v{older}.zip"
        if path.is_file():
            return path
    return exact


SHIPPED = "shipped:"
"""Prefix of a model path inside :data:`MODELS_DIR`, whatever the working directory:
``"shipped:runs/ppo_attention_Crowd-v0-gbm/seed_1/best_model.zip"``."""


def model_file(path: str | os.PathLike[str]) -> Path:
    """The file a model ``path`` names: ``shipped:<p>`` is ``MODELS_DIR / <p>``, any other
    path is taken as it is (relative to the working directory); ``.zip`` is added when
    the path has no suffix and names no file."""
    text = os.fspath(path)
    given = MODELS_DIR / text[len(SHIPPED) :] if text.startswith(SHIPPED) else Path(text)
    if given.suffix != ".zip" and not given.is_file():
        return given.with_suffix(".zip")
    return given


RUNS = "runs/"
"""The training seeds' models under :data:`MODELS_DIR`: in the repository, not in the
wheel (``shipped:runs/<cell>/seed_<s>/best_model.zip``)."""


def _is_repository_run(path: str | os.PathLike[str] | None) -> bool:
    """``path`` names a training seed's model (``shipped:runs/...``) and this install has
    none of them (a wheel: only the models ``planners.make`` loads are packaged)."""
    if path is None:
        return False
    text = os.fspath(path)
    return text.startswith(SHIPPED + RUNS) and not (MODELS_DIR / RUNS).is_dir()


def _env_id_of(env: Any) -> str | None:
    spec = getattr(env, "spec", None)
    return getattr(spec, "id", None)


class RLPolicy:
    """A trained SB3 model behind the Policy protocol (``reset``, ``act``, ``predict``).

    Build one with :meth:`load`. Attributes: ``algo``, ``path`` (the model file),
    ``model`` (the SB3 model), ``encoder`` (the observation encoder), ``metadata``
    (the model's JSON, or {}), ``deterministic``.
    """

    def __init__(
        self,
        algo: str,
        model: Any,
        encoder: Any,
        path: Path,
        metadata: dict[str, Any] | None = None,
        obs_normalization: dict[str, Any] | None = None,
        deterministic: bool = True,
    ) -> None:
        self.algo = algo
        self.model = model
        self.encoder = encoder
        self.path = path
        self.metadata = dict(metadata or {})
        self.deterministic = bool(deterministic)
        self.action_space = model.action_space
        self._low = np.asarray(self.action_space.low, dtype=np.float32)
        self._high = np.asarray(self.action_space.high, dtype=np.float32)
        self._norm: tuple[np.ndarray, np.ndarray, float] | None = None
        if obs_normalization is not None:
            mean = np.asarray(obs_normalization["mean"], dtype=np.float64)
            var = np.asarray(obs_normalization["var"], dtype=np.float64)
            eps = float(obs_normalization.get("epsilon", 1e-8))
            if mean.shape != (encoder.size,) or var.shape != (encoder.size,):
                raise ValueError(
                    f"the observation normalization saved with {path} has shape {mean.shape}, "
                    f"but the encoded observation has shape ({encoder.size},)"
                )
            self._norm = (mean, 1.0 / np.sqrt(var + eps), float(obs_normalization["clip_obs"]))

    # ------------------------------------------------------------------ loading

    @classmethod
    def load(
        cls,
        algo: str,
        env_or_spec_or_env_id: Any,
        path: str | os.PathLike[str] | None = None,
        deterministic: bool = True,
        device: str = "cpu",
        policy: str = "mlp",
    ) -> RLPolicy:
        """Load a trained model for an env.

        Args:
            algo: "ppo", "sac" or "td3": the algorithm that trained the model.
            env_or_spec_or_env_id: a vo_gym env (wrapped or not), a registered env id, or
                a :class:`ControlSpec` (then ``path`` is required). K, the number of
                obstacle slots, is the spec's ``obstacle_slots``; for a spec without it,
                the model's metadata.
            path: the model zip; ``"shipped:<p>"`` is ``planners/models/<p>`` (the
                shipped training seeds, e.g.
                ``"shipped:runs/ppo_attention_Crossing-v1/seed_1/best_model.zip"``,
                :func:`model_file`); None takes the shipped model for ``algo`` and the
                env's id (``planners/models/<algo>_<EnvName>.zip``).
            deterministic: act with the policy's mean/mode action (else sample).
            device: torch device.
            policy: with ``path=None``, which shipped network: "mlp" or "attention"
                (``planners.make("ppo-attention", env)`` passes "attention"). A model
                given by ``path`` is loaded whatever its network.

        Raises:
            ValueError: unknown algo; the zip was saved by another algorithm; the
                model's observation or action space does not fit the env's encoding.
            FileNotFoundError: the model file does not exist (the message says how to
                train one).
            ImportError: stable-baselines3 is not installed.
        """
        if algo not in ALGOS:
            raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
        spec, k, env_id = cls._resolve_env(env_or_spec_or_env_id)
        if path is None:
            if env_id is None:
                raise ValueError(
                    "path is required when the policy is built from a ControlSpec (no env id "
                    "to find the shipped model by)"
                )
            model_path = default_model_path(algo, env_id, policy)
        else:
            model_path = model_file(path)
        if not model_path.is_file() and _is_repository_run(path):
            raise FileNotFoundError(
                f"{path} is a training seed's model (the rl-baselines suite's), kept in the "
                f"vo-gym repository and not in the installed package ({MODELS_DIR} has no "
                "runs/): run it from a checkout (git clone "
                "https://github.com/vo-gym/vo-gym && pip install -e ./vo-gym), or pass "
                "the path of a copy of the file"
            )
        if not model_path.is_file():
            shipped = sorted(p.name for p in MODELS_DIR.glob("*.zip"))
            option = "" if policy == "mlp" else f" --policy {policy}"
            argument = "" if policy == "mlp" else f", policy={policy!r}"
            raise FileNotFoundError(
                f"no {algo} model at {model_path}. Train one with "
                f"`vo-gym train {algo} {env_id or '<env_id>'}{option} --out <dir>` (or "
                f"vo_gym.rl.train({algo!r}, {env_id or '<env_id>'!r}{argument}, ...)) and pass "
                f"path='<dir>/model.zip'; shipped models: {shipped or 'none'}"
            )
        found = detect_algo(model_path)
        if found is not None and found != algo:
            raise ValueError(
                f"{model_path} holds a {found.upper()} model, but it was loaded as {algo!r}; "
                f"use planners.make({found!r}, env, path=...)"
            )
        metadata = read_metadata(model_path) or {}
        settings = dict(metadata.get("encoder", {}))
        if k is None:
            if "max_obstacles" not in settings:
                raise ValueError(
                    f"cannot tell the number of obstacle slots K: pass an env or env id, or a "
                    f"model whose metadata ({metadata_path(model_path)}) records it"
                )
            k = int(settings["max_obstacles"])
        settings["max_obstacles"] = k
        encoder = ObservationEncoder(spec, EncoderConfig.from_dict(settings))

        model_class = algo_class(algo, what=f"planner {algo!r}")
        try:
            model = model_class.load(str(model_path), device=device, print_system_info=False)
        except (KeyError, TypeError, AttributeError) as exc:
            raise ValueError(
                f"{model_path} could not be loaded as a {algo.upper()} model ({exc}); was it "
                "saved by another algorithm?"
            ) from exc
        keys = getattr(model.observation_space, "spaces", None)
        if keys is not None:  # a Dict space: MultiInputPolicy on the raw observation
            raise ValueError(
                f"{model_path} was trained on a Dict observation (keys {sorted(keys)}, "
                f"{type(model.policy).__name__}), e.g. the raw vo_gym observation; RLPolicy "
                "feeds a model the flat encoding of vo_gym.encoding "
                f"({encoder.observation_space.shape[0]} floats here). Train with vo-gym train "
                "/ vo_gym.rl.train (which encodes the observation), or drive this model "
                "yourself: model.predict(obs) on the env it was trained on"
            )
        obs_shape = tuple(model.observation_space.shape or ())
        if obs_shape != encoder.observation_space.shape:
            trained = ""
            if metadata.get("env_id"):
                trained = f"; it was trained on {metadata['env_id']}" + (
                    f" with {metadata['env_kwargs']}" if metadata.get("env_kwargs") else ""
                )
            raise ValueError(
                f"incompatible observation space: {model_path} expects observations of shape "
                f"{obs_shape}, but this env's encoded observation has shape "
                f"{encoder.observation_space.shape} (K={k} obstacle slots, encoder "
                f"version {encoder.config.version}){trained}"
            )
        n_act = spec.action_size
        act_shape = tuple(model.action_space.shape or ())
        if act_shape != (n_act,):
            raise ValueError(
                f"incompatible action space: {model_path} outputs actions of shape {act_shape}, "
                f"but the env's action_mode {spec.action_mode!r} takes ({n_act},)"
            )
        norm = metadata.get("obs_normalization")
        if norm is None:
            norm = load_obs_normalization(model_path)
        if metadata.get("env_id") and env_id and metadata["env_id"] != env_id:
            logger.warning(
                "%s was trained on %s and is used on %s", model_path, metadata["env_id"], env_id
            )
        return cls(algo, model, encoder, model_path, metadata, norm, deterministic)

    @staticmethod
    def _resolve_env(target: Any) -> tuple[ControlSpec, int | None, str | None]:
        """(control spec, K or None, env id or None) of an env, env id or ControlSpec."""
        if isinstance(target, ControlSpec):
            return target, target.obstacle_slots, None
        if isinstance(target, str):
            import gymnasium as gym  # the ids are registered: vo_gym is imported above

            env = gym.make(target)
            try:
                spec, k, _ = RLPolicy._resolve_env(env)
            finally:
                env.close()
            return spec, k, target
        from planners.base import control_spec_of

        spec = control_spec_of(target)
        space = getattr(target, "observation_space", None)
        spaces_ = getattr(space, "spaces", None)
        if spaces_ is None or "obstacle_mask" not in spaces_:
            raise ValueError(
                "RLPolicy needs the raw vo_gym env (Dict observation with 'obstacle_mask'), "
                f"got observation space {space}; do not wrap it in RobotCentricObservation"
            )
        return spec, spec.obstacle_slots, _env_id_of(target)

    # ------------------------------------------------------------------ Policy protocol

    def reset(self, seed: int | None = None) -> None:
        """Start an episode. With ``deterministic=False`` and a seed, seeds the sampling."""
        if seed is not None and not self.deterministic:
            self.model.set_random_seed(int(seed))

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The model's action for a raw env observation, float32, inside the action space."""
        x = self._prepare(self.encoder.encode(obs))
        action, _ = self.model.predict(x, deterministic=self.deterministic)
        return self._clip(np.asarray(action).reshape(self._low.shape))

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool | None = None,
    ) -> tuple[np.ndarray, Any]:
        """stable-baselines3-style ``predict`` (for ``evaluate_policy``) on raw observations.

        Accepts one observation or a batch (leading axis, as from a VecEnv of raw vo_gym
        envs); ``deterministic=None`` uses the policy's own setting.
        """
        det = self.deterministic if deterministic is None else bool(deterministic)
        robot = np.asarray(observation["robot"])
        if robot.ndim == 1:
            x = self._prepare(self.encoder.encode(observation))
            action, _ = self.model.predict(x, deterministic=det)
            return self._clip(np.asarray(action).reshape(self._low.shape)), state
        x = self._prepare(self.encoder.encode_batch(observation))
        action, _ = self.model.predict(x, deterministic=det)
        return self._clip(np.asarray(action).reshape(robot.shape[0], -1)), state

    # ------------------------------------------------------------------ helpers

    def _prepare(self, x: np.ndarray) -> np.ndarray:
        if self._norm is None:
            return x
        mean, inv_std, clip = self._norm
        return np.clip((x - mean) * inv_std, -clip, clip).astype(np.float32)

    def _clip(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, self._low, self._high).astype(np.float32)

    def __repr__(self) -> str:
        return f"RLPolicy(algo={self.algo!r}, path={str(self.path)!r})"
