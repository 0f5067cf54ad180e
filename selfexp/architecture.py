"""The actor's architecture as config: what the `network` group sets (NetworkConfig) and what a manifest records
about an actor (NetworkSpec).

Torch-free, so the training app checks a config before it loads PyTorch; selfexp.policy builds the networks.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

# activation name -> the class name of its torch.nn module (selfexp.policy.ACTIVATIONS holds the classes)
ACTIVATION_MODULES = {"relu": "ReLU", "elu": "ELU", "tanh": "Tanh", "leaky_relu": "LeakyReLU"}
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
        for key, choices in (("activation", tuple(ACTIVATION_MODULES)), ("head", HEADS), ("init", INITS)):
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
