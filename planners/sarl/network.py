"""SARL's value network (Chen et al., ICRA 2019, Section IV), in torch.

Imported only when a SARL model is built or loaded (torch is the ``[rl]`` extra).

For a batch of rotated joint states (B, N, 13) (:func:`planners.sarl.core.rotate`):

* e_i = MLP1(s_i) (13 → 150 → 100, ReLU after every layer), for every person i;
* h_i = MLP2(e_i) (100 → 100 → 50, no ReLU after the last);
* the global state ē = mean_i e_i; attention scores α_i = MLP_att([e_i, ē])
  (200 → 100 → 100 → 1), weights softmax over the people;
* the crowd feature c = Σ_i softmax(α)_i·h_i; value = MLP3([self state, c])
  (6 + 50 → 150 → 100 → 100 → 1), the self state the first 6 entries of s_0.

The sizes are CrowdNav's ``[sarl]`` section of ``policy.config``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import torch
from torch import nn

from planners.sarl.core import JOINT_STATE_DIM, SELF_STATE_DIM

__all__ = ["NetworkConfig", "ValueNetwork", "mlp"]


@dataclass(frozen=True)
class NetworkConfig:
    """Layer widths (CrowdNav's defaults)."""

    mlp1_dims: tuple[int, ...] = (150, 100)
    mlp2_dims: tuple[int, ...] = (100, 50)
    attention_dims: tuple[int, ...] = (100, 100, 1)
    mlp3_dims: tuple[int, ...] = (150, 100, 100, 1)
    with_global_state: bool = True

    def to_dict(self) -> dict[str, object]:
        """The widths as plain lists (JSON)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def mlp(input_dim: int, dims: Sequence[int], last_relu: bool = False) -> nn.Sequential:
    """Linear layers of widths ``dims`` with ReLU between them (and after the last if
    ``last_relu``)."""
    layers: list[nn.Module] = []
    widths = [input_dim, *dims]
    for i in range(len(dims)):
        layers.append(nn.Linear(widths[i], widths[i + 1]))
        if i < len(dims) - 1 or last_relu:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class ValueNetwork(nn.Module):
    """V(joint state): (B, N, 13) → (B, 1). See the module docstring."""

    def __init__(self, config: NetworkConfig = NetworkConfig()) -> None:
        super().__init__()
        self.config = config
        self.mlp1 = mlp(JOINT_STATE_DIM, config.mlp1_dims, last_relu=True)
        self.mlp2 = mlp(config.mlp1_dims[-1], config.mlp2_dims)
        width = config.mlp1_dims[-1] * (2 if config.with_global_state else 1)
        self.attention = mlp(width, config.attention_dims)
        self.mlp3 = mlp(SELF_STATE_DIM + config.mlp2_dims[-1], config.mlp3_dims)
        self.attention_weights: torch.Tensor | None = None

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        """The value of each of ``state`` (B, N, 13) → (B, 1)."""
        b, n, _ = state.shape
        self_state = state[:, 0, :SELF_STATE_DIM]
        e = self.mlp1(state)  # (B, N, 100)
        h = self.mlp2(e)  # (B, N, 50)
        if self.config.with_global_state:
            g = e.mean(dim=1, keepdim=True).expand(b, n, e.shape[-1])
            scores = self.attention(torch.cat([e, g], dim=-1)).squeeze(-1)
        else:
            scores = self.attention(e).squeeze(-1)
        weights = torch.softmax(scores, dim=1)  # (B, N)
        self.attention_weights = weights.detach()
        crowd = torch.sum(weights.unsqueeze(-1) * h, dim=1)
        return self.mlp3(torch.cat([self_state, crowd], dim=-1))
