"""The native vector env as a stable-baselines3 ``VecEnv``, with the RL encoding.

:class:`NativeVecEnv` steps :class:`envs.vector.VoGymVectorEnv` (same-step autoreset)
and encodes the observations with :meth:`vo_gym.encoding.ObservationEncoder.encode_batch`.
It is a drop-in for ``DummyVecEnv([make_training_env(...)] * n)``: the same seeds give
the same observations, rewards, dones and infos (``TimeLimit.truncated``,
``terminal_observation`` and the env's own keys), so the same training run gives the
same model. ``VecMonitor``, ``VecNormalize`` and ``EvalCallback`` work on it as on any
``VecEnv``::

    from stable_baselines3 import PPO
    from vo_gym.rl.native import NativeVecEnv

    venv = NativeVecEnv("vo_gym/Crossing-v1", n_envs=16)
    model = PPO("MlpPolicy", venv, seed=0).learn(20_000)

``vo-gym train --vec-env native`` trains on it. Needs the ``rl`` extra.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from envs.vector import VECTOR_IDS, make_vector_env
from vo_gym.encoding import ObservationEncoder
from vo_gym.gbm_batch import count_nonzero

__all__ = ["NativeVecEnv"]

_NOT_ROWS = frozenset(("final_obs", "final_info"))
"""The batched info keys that are no copy's row (same-step autoreset's)."""
_ENCODED = ("robot", "goal", "obstacles", "obstacle_mask")
"""The observation keys that :meth:`ObservationEncoder.encode_batch` reads."""


Spec = tuple[Any, ...]
"""A row's keys in order: each a key, or a (key, spec) pair for a nested dict's."""


def _display(spec: Spec, names: Iterator[str]) -> str:
    """The dict display of ``spec``, its values the next of ``names`` in order."""
    pairs = []
    for key in spec:
        if type(key) is tuple:
            pairs.append(f"{key[0]!r}: {_display(key[1], names)}")
        else:
            pairs.append(f"{key!r}: {next(names)}")
    return "{" + ", ".join(pairs) + "}"


def _row_maker(spec: Spec) -> Callable[..., dict[str, Any]]:
    """A function of the values of ``spec``'s keys in order (a nested dict's inline)
    returning ``{key0: v0, key1: {key2: v1, ...}, ...}``: a dict display, compiled once
    (twice as fast as ``dict(zip(keys, row))``, and one call for a row's nested dicts)."""
    maker = _MAKERS.get(spec)
    if maker is None:
        if len(_MAKERS) >= _MAX_MAKERS:
            _MAKERS.clear()
        names = [f"v{j}" for j in range(sum(1 for _ in _leaves(spec)))]
        display = _display(spec, iter(names))  # (the keys: strings, as their reprs)
        maker = _MAKERS[spec] = eval(f"lambda {', '.join(names)}: {display}")
    return maker


def _leaves(spec: Spec) -> Iterator[str]:
    """The keys of ``spec`` that hold values (a nested dict's, in order)."""
    for key in spec:
        if type(key) is tuple:
            yield from _leaves(key[1])
        else:
            yield key


_MAKERS: dict[Spec, Callable[..., dict[str, Any]]] = {}  # by spec
_MAX_MAKERS = 64
Partial = list[tuple[str, np.ndarray, list[Any]]]
"""The keys that some copies hold: (key, mask, the n copies' values)."""


def _columns(infos: dict[str, Any], n: int) -> tuple[Spec, list[list[Any]], Partial]:
    """The keys every copy of a batched info holds (a nested info whose keys every copy
    holds as its (key, spec) pair) and their columns of ``n`` values in order, and the
    keys some copies hold, with their masks and values."""
    names = tuple(infos)
    plan = _PLANS.get(names)
    if plan is None:  # the keys that are rows, and their masks' keys
        if len(_PLANS) >= _MAX_MAKERS:
            _PLANS.clear()
        plan = _PLANS[names] = tuple(
            (key, "_" + key) for key in names if key[:1] != "_" and key not in _NOT_ROWS
        )
    spec: list[Any] = []
    columns: list[list[Any]] = []
    partial: Partial = []
    for key, mask_key in plan:
        value = infos[key]
        every = count_nonzero(infos[mask_key]) == n  # (cheaper than mask.all())
        if type(value) is dict:
            if every:
                inner, inner_columns, inner_partial = _columns(value, n)
                if not inner_partial:  # its keys inline in the row maker
                    spec.append((key, inner))
                    columns.extend(inner_columns)
                    continue
                values = _assembled(inner, inner_columns, inner_partial, n)
            else:
                values = _rows(value, n)
        else:
            values = value.tolist()
        if every:
            spec.append(key)
            columns.append(values)
        else:
            partial.append((key, infos[mask_key], values))
    return tuple(spec), columns, partial


def _assembled(
    spec: Spec, columns: list[list[Any]], partial: Partial, n: int
) -> list[dict[str, Any]]:
    """The ``n`` rows of :func:`_columns`'s answer: ``spec``'s keys (each row built by
    one call of :func:`_row_maker`'s function, mapped in C over the columns), then the
    partial keys in the rows that hold them."""
    out = list(map(_row_maker(spec), *columns)) if spec else [{} for _ in range(n)]
    for key, mask, values in partial:
        for i in np.flatnonzero(mask).tolist():
            out[i][key] = values[i]
    return out


def _rows(
    infos: dict[str, Any], n: int, last: tuple[str, list[Any]] | None = None
) -> list[dict[str, Any]]:
    """The ``n`` copies' info dicts out of a batched gymnasium info (its ``_key`` masks
    say which copies hold a key), values as Python objects (``tolist``).

    The keys every copy holds go in first, in the batch's order, then the others (a
    step's batch lists those last: outcome, collision_with), then ``last``, a key and
    its ``n`` values, if given (a column of the same row maker when every key is in
    every row).
    """
    spec, columns, partial = _columns(infos, n)
    if last is not None and not partial:
        return _assembled((*spec, last[0]), [*columns, last[1]], partial, n)
    out = _assembled(spec, columns, partial, n)
    if last is not None:
        key = last[0]
        for row, value in zip(out, last[1], strict=True):
            row[key] = value
    return out


_PLANS: dict[tuple[str, ...], tuple[tuple[str, str], ...]] = {}  # _rows's, by info keys


class NativeVecEnv(VecEnv):
    """``n_envs`` copies of a vo-gym id with a native vector env, as an SB3 ``VecEnv``.

    Args:
        env_id: an id of :data:`envs.vector.VECTOR_IDS`, e.g. "vo_gym/Crossing-v1".
        n_envs: number of copies, ≥ 1.
        env_kwargs: ``gymnasium.make`` overrides of the env config (``max_episode_steps``
            too: the registered one by default).
        encoder_kwargs: settings of the encoding (order, position_scale [m],
            radius_scale [m], clip), as :class:`envs.RobotCentricObservation` takes them.

    Raises:
        ValueError: an id without a native vector env, or a bad setting.
    """

    def __init__(
        self,
        env_id: str,
        n_envs: int,
        env_kwargs: dict[str, Any] | None = None,
        encoder_kwargs: dict[str, Any] | None = None,
    ) -> None:
        if env_id not in VECTOR_IDS:
            raise ValueError(
                f"env_id {env_id!r} has no native vector env; ids with one: "
                f"{sorted(VECTOR_IDS)} (use --vec-env dummy or subproc)"
            )
        self.env_id = env_id
        self.venv = make_vector_env(
            env_id, n_envs, autoreset_mode="same-step", **dict(env_kwargs or {})
        )
        self.encoder = ObservationEncoder.for_env(self.venv.envs[0], **dict(encoder_kwargs or {}))
        super().__init__(n_envs, self.encoder.observation_space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ VecEnv API

    def reset(self) -> np.ndarray:
        """Reset every copy with its pending seed and options (DummyVecEnv.reset)."""
        n = self.num_envs
        groups: dict[str, list[int]] = {}
        for i, options in enumerate(self._options):
            groups.setdefault(repr(sorted((options or {}).items())), []).append(i)
        obs: dict[str, np.ndarray] | None = None
        for members in groups.values():
            options = self._options[members[0]] or None
            mask = np.zeros(n, dtype=bool)
            mask[members] = True
            reset_options = {**(options or {}), "reset_mask": mask}
            obs, infos = self.venv.reset(seed=list(self._seeds), options=reset_options)
            rows = _rows(infos, n)
            for i in members:
                self.reset_infos[i] = rows[i]
        self._reset_seeds()
        self._reset_options()
        assert obs is not None
        return self.encoder.encode_batch(obs)

    def step_async(self, actions: np.ndarray) -> None:
        """Remember the actions of the next :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every copy; an ended copy is reset and its last observation is in
        ``info["terminal_observation"]`` (DummyVecEnv.step_wait)."""
        obs, rewards, terminated, truncated, infos = self.venv._step(self._actions, copy_obs=False)
        n = self.num_envs
        dones = terminated | truncated
        # (no copy truncated, the common step: every TimeLimit.truncated False)
        cut = (truncated & ~terminated).tolist() if count_nonzero(truncated) else [False] * n
        if not count_nonzero(dones):  # (TimeLimit.truncated: each row's last key, a column
            # of its maker)
            out = _rows(infos, n, ("TimeLimit.truncated", cut))
            return self.encoder.encode_batch(obs), rewards.astype(np.float32), dones, out
        ended = dones.nonzero()[0].tolist()
        out = _rows(infos, n)
        final = _rows(infos["final_info"], n)
        final_rows = [infos["final_obs"][i] for i in ended]
        stacked = {key: np.stack([row[key] for row in final_rows]) for key in _ENCODED}
        final_obs = self.encoder.encode_batch(stacked)
        for j, i in enumerate(ended):
            self.reset_infos[i] = out[i]  # the reset's info
            out[i] = final[i]
            out[i]["terminal_observation"] = final_obs[j]
        for row, flag in zip(out, cut, strict=True):
            row["TimeLimit.truncated"] = flag
        return self.encoder.encode_batch(obs), rewards.astype(np.float32), dones, out

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of each copy's single env (``encoder`` is the shared encoder)."""
        if attr_name == "encoder":
            return [self.encoder for _ in self._get_indices(indices)]
        if attr_name == "render_mode":
            return [None for _ in self._get_indices(indices)]
        return [getattr(self.venv.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute on each copy's single env."""
        for i in self._get_indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of each copy's single env (not its step or reset: the batch
        holds the episode)."""
        if method_name in ("step", "reset"):
            raise ValueError(
                f"env_method({method_name!r}) would bypass the batch; use the VecEnv's "
                "own step/reset"
            )
        return [
            getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """No copy is wrapped (the batch has no per-copy gymnasium wrappers)."""
        return [False for _ in self._get_indices(indices)]

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds of the next reset: ``seed + i`` for copy i (VecEnv.seed)."""
        return super().seed(seed)
