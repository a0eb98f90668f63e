"""A crowd-aware features extractor: the obstacle slots as a set, pooled by attention.

:class:`CrowdAttention` is a stable-baselines3 ``BaseFeaturesExtractor`` for the flat
observation of :mod:`vo_gym.encoding` (``ROBOT_FEATURES`` robot/goal entries, then K
rows of ``OBSTACLE_FEATURES``). In the spirit of SARL (Chen et al., "Crowd-Robot
Interaction", ICRA 2019):

1. Each obstacle row's six features (relative position and velocity, radius, surface
   gap), joined with the robot/goal part (``pairwise``), go through one shared MLP,
   the embedding ``e_i``.
2. The attention score of slot i comes from ``e_i`` and the mean embedding of the real
   slots; a softmax over the real slots only gives the weights.
3. The pooled crowd feature is the weighted sum of ``h_i``, a second shared MLP of
   ``e_i``.
4. The output is ``[robot MLP(robot/goal part), pooled crowd feature]``.

The result does not depend on the order of the real slots (up to float rounding), and
empty slots have no effect at all: their contents never reach the output. With no real
slot the crowd feature is zero.

Which slots are real. The last entry of a row is 1 for a filled row and 0 for an empty
one. A slot is real when that entry is **positive**. This also holds behind
stable-baselines3's ``VecNormalize`` (PPO): the entry becomes ``(m - μ) / σ`` with μ
the running mean of a 0/1 column, which ``RunningMeanStd`` keeps strictly below 1 (its
prior count sits at mean 0), so a filled row stays positive and an empty one is ≤ 0.
The same holds for :class:`planners.rl.RLPolicy`, which applies the saved statistics.

This module imports torch and stable-baselines3 at its top: it is imported only when an
attention model is built or loaded.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from vo_gym.encoding import OBSTACLE_FEATURES, ROBOT_FEATURES

__all__ = ["MASK_COLUMN", "CrowdAttention", "obstacle_slots"]

MASK_COLUMN = OBSTACLE_FEATURES - 1
"""Index, within an obstacle row, of the filled (1) / empty (0) entry."""

_MASKED_SCORE = -1e9
"""Score given to empty slots before the softmax: exp of it underflows to exactly 0."""


def obstacle_slots(observation_space: gym.spaces.Space) -> int:
    """K, the obstacle slots of an encoded observation space (flat, 16 + 7K entries).

    Raises:
        ValueError: the space is not a flat Box of that length.
    """
    shape = getattr(observation_space, "shape", None)
    if not isinstance(observation_space, gym.spaces.Box) or shape is None or len(shape) != 1:
        raise ValueError(
            "observation_space must be the flat Box of vo_gym.encoding (16 + 7K floats), "
            f"got {observation_space}"
        )
    k, rest = divmod(shape[0] - ROBOT_FEATURES, OBSTACLE_FEATURES)
    if k < 1 or rest:
        raise ValueError(
            f"observation_space must have {ROBOT_FEATURES} + {OBSTACLE_FEATURES}K entries "
            f"with K ≥ 1 (vo_gym.encoding), got {shape[0]}"
        )
    return k


def _mlp(n_in: int, sizes: Sequence[int], name: str) -> tuple[nn.Sequential, int]:
    """ReLU MLP ``n_in -> sizes[0] -> ... -> sizes[-1]`` (ReLU after every layer)."""
    sizes = [int(s) for s in sizes]
    if not sizes or min(sizes) < 1:
        raise ValueError(f"{name} must be a non-empty list of layer sizes ≥ 1, got {sizes}")
    layers: list[nn.Module] = []
    for n_out in sizes:
        layers += [nn.Linear(n_in, n_out), nn.ReLU()]
        n_in = n_out
    return nn.Sequential(*layers), n_in


class CrowdAttention(BaseFeaturesExtractor):
    """Attention pooling over the obstacle slots (see the module docstring).

    Args:
        observation_space: the encoded observation's Box (16 + 7K floats).
        robot_sizes: layer sizes of the robot/goal MLP.
        embed_sizes: layer sizes of the shared per-obstacle embedding MLP (``e_i``).
        attention_sizes: hidden layer sizes of the score MLP on ``[e_i, mean e]``
            (a last linear layer gives the scalar score).
        feature_sizes: layer sizes of the shared MLP ``e_i -> h_i`` that is pooled.
        pairwise: feed each obstacle's MLP the robot/goal part too (SARL's joint state).

    ``features_dim`` is ``robot_sizes[-1] + feature_sizes[-1]``.
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        robot_sizes: Sequence[int] = (32,),
        embed_sizes: Sequence[int] = (64, 32),
        attention_sizes: Sequence[int] = (32,),
        feature_sizes: Sequence[int] = (32,),
        pairwise: bool = True,
    ) -> None:
        k = obstacle_slots(observation_space)
        robot_net, n_robot = _mlp(ROBOT_FEATURES, robot_sizes, "robot_sizes")
        n_obstacle = MASK_COLUMN + (ROBOT_FEATURES if pairwise else 0)
        embed_net, n_embed = _mlp(n_obstacle, embed_sizes, "embed_sizes")
        score_hidden, n_score = _mlp(2 * n_embed, attention_sizes, "attention_sizes")
        feature_net, n_feature = _mlp(n_embed, feature_sizes, "feature_sizes")
        super().__init__(observation_space, features_dim=n_robot + n_feature)
        self.slots = k
        self.pairwise = bool(pairwise)
        self.robot_net = robot_net
        self.embed_net = embed_net
        self.score_net = nn.Sequential(score_hidden, nn.Linear(n_score, 1))
        self.feature_net = feature_net

    def attend(self, observations: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(features (B, features_dim), attention weights (B, K)) of a batch.

        The weights are zero on empty slots and sum to 1 over the real ones (all zero
        when there is none).
        """
        robot = observations[:, :ROBOT_FEATURES]
        rows = observations[:, ROBOT_FEATURES:].reshape(-1, self.slots, OBSTACLE_FEATURES)
        real = rows[..., MASK_COLUMN] > 0.0  # (B, K)
        weight_real = real.to(observations.dtype)
        x = rows[..., :MASK_COLUMN]
        if self.pairwise:
            x = torch.cat([x, robot.unsqueeze(1).expand(-1, self.slots, -1)], dim=-1)
        e = self.embed_net(x)  # (B, K, E)
        # zero the empty slots' embeddings before anything reads them
        e = torch.where(real.unsqueeze(-1), e, torch.zeros_like(e))
        count = weight_real.sum(dim=1, keepdim=True).clamp(min=1.0)  # (B, 1)
        mean = e.sum(dim=1) / count  # (B, E), over the real slots
        scores = self.score_net(torch.cat([e, mean.unsqueeze(1).expand_as(e)], dim=-1))
        scores = scores.squeeze(-1).masked_fill(~real, _MASKED_SCORE)
        weights = torch.softmax(scores, dim=1) * weight_real  # all zero without a real slot
        h = self.feature_net(e)
        pooled = (weights.unsqueeze(-1) * h).sum(dim=1)
        return torch.cat([self.robot_net(robot), pooled], dim=-1), weights

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """The features of a batch of encoded observations, (B, features_dim)."""
        return self.attend(observations)[0]
