"""The actor network, in plain PyTorch so every app can rebuild it from a checkpoint.

Hidden layers are named modules (`hidden_0`, `hidden_1`, ...) whose output is the post-activation
value the analysis reads; `head` maps the last hidden layer to the tanh-Gaussian's loc and scale (or, with
`head="log_std"`, the Continual World actor's separate `head_mu` and `head_log_std`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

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
# `softplus`: one head giving loc and a biased-softplus scale; `log_std`: separate loc and log-std heads, log std
# clipped to LOG_STD_RANGE (Continual World's actor, continualworld/sac/models.py)
HEADS = ("softplus", "log_std")
LOG_STD_RANGE = (-20.0, 2.0)
# `torch`: PyTorch's default init; `glorot`: glorot-uniform weights and zero biases (Keras' default, which the
# Continual World agent had)
INITS = ("torch", "glorot")


@dataclass
class Architecture:
    """The actor's architecture besides its input and output sizes, defined once: NetworkConfig (the `network`
    config group) adds how the critics are built, NetworkSpec (what a manifest records) the sizes."""

    depth: int = 2
    width: int = 150
    # relu | elu | tanh | leaky_relu
    activation: str = "relu"
    # LayerNorm -> tanh after the first linear layer (the Continual World actor)
    layernorm_tanh_first: bool = False
    # negative slope of leaky_relu (PyTorch's default 0.01; TensorFlow's 0.2 in the Continual World agent)
    leaky_relu_slope: float = 0.01
    # LayerNorm epsilon (PyTorch's default 1e-5; Keras' 1e-3 in the Continual World agent)
    layernorm_eps: float = 1e-5
    # softplus: one head, loc and a biased-softplus scale; log_std: separate loc and log-std heads, log std
    # clipped to [-20, 2] (Continual World)
    head: str = "softplus"
    # torch: PyTorch's default init; glorot: glorot-uniform weights and zero biases (Keras', Continual World)
    init: str = "torch"

    def __post_init__(self) -> None:
        if self.depth < 1:
            raise ValueError(f"network.depth={self.depth}: must be >= 1")
        if self.width < 1:
            raise ValueError(f"network.width={self.width}: must be >= 1")
        for key, choices in (("activation", ACTIVATIONS), ("head", HEADS), ("init", INITS)):
            if getattr(self, key) not in choices:
                raise ValueError(f"network.{key}={getattr(self, key)!r}: choose one of {', '.join(choices)}")
        if not self.leaky_relu_slope >= 0:
            raise ValueError(f"network.leaky_relu_slope={self.leaky_relu_slope}: must be >= 0")
        if not self.layernorm_eps > 0:
            raise ValueError(f"network.layernorm_eps={self.layernorm_eps}: must be > 0")

    def architecture(self) -> dict:
        """The Architecture fields and their values, in order."""
        return {f.name: getattr(self, f.name) for f in fields(Architecture)}

    @property
    def trunk(self) -> dict:
        """What the hidden layers are built from (the actor's, and the critics' of the same kind)."""
        return {
            "depth": self.depth,
            "width": self.width,
            "activation": self.activation,
            "layernorm_tanh_first": self.layernorm_tanh_first,
            "leaky_relu_slope": self.leaky_relu_slope,
            "layernorm_eps": self.layernorm_eps,
        }


@dataclass
class NetworkConfig(Architecture):
    """Actor and critic MLPs (the `network` config group)."""

    # critics built with the actor's trunk (its first layer and slope; Continual World); false: TorchRL's MLP
    critic_like_actor: bool = False


@dataclass
class NetworkSpec(Architecture):
    """What the manifest records about the actor: enough to rebuild it without the training code."""

    obs_dim: int = field(kw_only=True)
    act_dim: int = field(kw_only=True)

    @classmethod
    def of(cls, net: Architecture, obs_dim: int, act_dim: int) -> NetworkSpec:
        """The spec of an actor of `net`'s architecture from `obs_dim` observations to `act_dim` actions."""
        return cls(obs_dim=obs_dim, act_dim=act_dim, **net.architecture())

    @property
    def hidden_layer_names(self) -> list[str]:
        return [f"hidden_{i}" for i in range(self.depth)]

    def to_dict(self) -> dict:
        """The manifest's `network`: the sizes, the architecture and the hidden layers' names."""
        return {
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            **self.architecture(),
            "hidden_layers": self.hidden_layer_names,
        }

    @classmethod
    def from_dict(cls, d: dict) -> NetworkSpec:
        # a manifest written before a key existed gets the key's default, which is how that network was built
        keys = [f.name for f in fields(cls)]
        return cls(**{k: d[k] for k in keys if k in d})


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
