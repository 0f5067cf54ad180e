"""The actor network, in plain PyTorch so every app can rebuild it from a checkpoint.

Hidden layers are named modules (`hidden_0`, `hidden_1`, ...) whose output is the post-activation
value the analysis reads; `head` maps the last hidden layer to the tanh-Gaussian's loc and scale.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "elu": nn.ELU,
    "tanh": nn.Tanh,
    "leaky_relu": nn.LeakyReLU,
}
SCALE_MIN = 1e-4  # lower bound of the Gaussian's scale, as TorchRL's NormalParamExtractor(scale_lb)


@dataclass(frozen=True)
class NetworkSpec:
    """What the manifest records about the actor: enough to rebuild it without the training code."""

    obs_dim: int
    act_dim: int
    depth: int = 2
    width: int = 150
    activation: str = "relu"
    layernorm_tanh_first: bool = False

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {self.activation!r}; choose one of {sorted(ACTIVATIONS)}")
        if self.depth < 1 or self.width < 1:
            raise ValueError(
                f"network depth and width must be >= 1 (got depth={self.depth}, width={self.width})"
            )

    @property
    def hidden_layer_names(self) -> list[str]:
        return [f"hidden_{i}" for i in range(self.depth)]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden_layers"] = self.hidden_layer_names
        return d

    @classmethod
    def from_dict(cls, d: dict) -> NetworkSpec:
        keys = ("obs_dim", "act_dim", "depth", "width", "activation", "layernorm_tanh_first")
        return cls(**{k: d[k] for k in keys if k in d})


class HiddenLayer(nn.Module):
    """Linear, then the activation (or LayerNorm then tanh for the optional normalised first layer)."""

    def __init__(self, n_in: int, n_out: int, activation: str, layernorm_tanh: bool = False):
        super().__init__()
        self.linear = nn.Linear(n_in, n_out)
        self.norm = nn.LayerNorm(n_out) if layernorm_tanh else None
        self.act = nn.Tanh() if layernorm_tanh else ACTIVATIONS[activation]()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.linear(x)
        if self.norm is not None:
            x = self.norm(x)
        return self.act(x)


class PolicyNet(nn.Module):
    """MLP trunk of named hidden layers and a head giving (loc, scale) of the tanh-Gaussian policy."""

    def __init__(self, spec: NetworkSpec):
        super().__init__()
        self.spec = spec
        n_in = spec.obs_dim
        for i in range(spec.depth):
            layer = HiddenLayer(n_in, spec.width, spec.activation, spec.layernorm_tanh_first and i == 0)
            self.add_module(f"hidden_{i}", layer)
            n_in = spec.width
        self.head = nn.Linear(n_in, 2 * spec.act_dim)

    def hidden_layers(self) -> list[HiddenLayer]:
        return [getattr(self, name) for name in self.spec.hidden_layer_names]

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = obs
        for layer in self.hidden_layers():
            h = layer(h)
        loc, raw_scale = self.head(h).chunk(2, dim=-1)
        # biased softplus: scale is 1 when the raw output is 0 (TorchRL's "biased_softplus_1.0")
        scale = F.softplus(raw_scale + 0.5413248546129181) + SCALE_MIN
        return loc, scale

    @torch.no_grad()
    def act_deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        """The policy's deterministic action tanh(loc), used for reference states and tapes."""
        loc, _ = self(obs)
        return torch.tanh(loc)

    @torch.no_grad()
    def hidden_activations(self, obs: torch.Tensor) -> dict[str, torch.Tensor]:
        """Post-activation output of every hidden layer, keyed by layer name."""
        out = {}
        h = obs
        for name, layer in zip(self.spec.hidden_layer_names, self.hidden_layers(), strict=True):
            h = layer(h)
            out[name] = h
        return out
