"""The actor network, in plain PyTorch so every app can rebuild it from a checkpoint.

Hidden layers are named modules (`hidden_0`, `hidden_1`, ...) whose output is the post-activation
value the analysis reads; `head` maps the last hidden layer to the tanh-Gaussian's loc and scale (or, with
`head="log_std"`, the Continual World actor's separate `head_mu` and `head_log_std`).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from selfexp.architecture import (
    ACTIVATION_MODULES,
    HEADS,
    INITS,
    LOG_STD_RANGE,
    Architecture,
    NetworkConfig,
    NetworkSpec,
)

__all__ = [
    "ACTIVATIONS",
    "HEADS",
    "INITS",
    "LOG_STD_RANGE",
    "SCALE_MIN",
    "Architecture",
    "HiddenLayer",
    "NetworkConfig",
    "NetworkSpec",
    "PolicyNet",
    "QNet",
    "add_hidden_layers",
    "glorot_init_",
]

ACTIVATIONS: dict[str, type[nn.Module]] = {name: getattr(nn, cls) for name, cls in ACTIVATION_MODULES.items()}
SCALE_MIN = 1e-4  # lower bound of the Gaussian's scale, as TorchRL's NormalParamExtractor(scale_lb)


class HiddenLayer(nn.Module):
    """Linear, then the activation (or LayerNorm then tanh for the optional normalised first layer)."""

    def __init__(
        self,
        n_in: int,
        n_out: int,
        activation: str,
        layernorm_tanh: bool = False,
        *,
        leaky_relu_slope: float = 0.01,
        layernorm_eps: float = 1e-5,
    ):
        super().__init__()
        self.linear = nn.Linear(n_in, n_out)
        self.norm = nn.LayerNorm(n_out, eps=layernorm_eps) if layernorm_tanh else None
        if layernorm_tanh:
            self.act: nn.Module = nn.Tanh()
        elif activation == "leaky_relu":
            self.act = nn.LeakyReLU(leaky_relu_slope)
        else:
            self.act = ACTIVATIONS[activation]()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.linear(x)
        if self.norm is not None:
            x = self.norm(x)
        return self.act(x)


def add_hidden_layers(module: nn.Module, n_in: int, trunk: dict) -> int:
    """Add `hidden_0` .. `hidden_{depth-1}` to `module` (NetworkSpec.trunk settings); returns their width."""
    for i in range(trunk["depth"]):
        layer = HiddenLayer(
            n_in,
            trunk["width"],
            trunk["activation"],
            trunk["layernorm_tanh_first"] and i == 0,
            leaky_relu_slope=trunk["leaky_relu_slope"],
            layernorm_eps=trunk["layernorm_eps"],
        )
        module.add_module(f"hidden_{i}", layer)
        n_in = trunk["width"]
    return n_in


def glorot_init_(module: nn.Module) -> None:
    """Glorot-uniform weights and zero biases for every Linear (Keras' Dense defaults)."""
    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)


class PolicyNet(nn.Module):
    """MLP trunk of named hidden layers and a head giving (loc, scale) of the tanh-Gaussian policy."""

    def __init__(self, spec: NetworkSpec):
        super().__init__()
        self.spec = spec
        n_in = add_hidden_layers(self, spec.obs_dim, spec.trunk)
        if spec.head == "log_std":
            self.head_mu = nn.Linear(n_in, spec.act_dim)
            self.head_log_std = nn.Linear(n_in, spec.act_dim)
        else:
            self.head = nn.Linear(n_in, 2 * spec.act_dim)
        if spec.init == "glorot":
            glorot_init_(self)

    def hidden_layers(self) -> list[HiddenLayer]:
        return [getattr(self, name) for name in self.spec.hidden_layer_names]

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = obs
        for layer in self.hidden_layers():
            h = layer(h)
        if self.spec.head == "log_std":
            log_std = self.head_log_std(h).clamp(*LOG_STD_RANGE)
            return self.head_mu(h), log_std.exp()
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


class QNet(nn.Module):
    """A Q-net with the actor's kind of trunk on (observation, action), then one linear output (Continual World's
    critics share the actor's LayerNorm -> tanh first layer and leaky ReLUs)."""

    def __init__(self, obs_dim: int, act_dim: int, spec: NetworkSpec):
        super().__init__()
        self.depth = spec.depth
        n_in = add_hidden_layers(self, obs_dim + act_dim, spec.trunk)
        self.out = nn.Linear(n_in, 1)
        if spec.init == "glorot":
            glorot_init_(self)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        h = torch.cat([obs, action], dim=-1)
        for i in range(self.depth):
            h = getattr(self, f"hidden_{i}")(h)
        return self.out(h)
