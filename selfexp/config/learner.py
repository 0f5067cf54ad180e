"""The SAC group (sac=...): the learner's hyperparameters, what a phase inherits and how the loss is compiled."""

from __future__ import annotations

from dataclasses import dataclass

from selfexp.config.checks import require_choice, require_range

CARRY_MODES = ("actor", "actor_critic")
COMPILE_BACKENDS = ("auto", "inductor", "aot_eager")


@dataclass
class SACConfig:
    """Soft Actor-Critic hyperparameters (paper Table S8, quadruped column)."""

    gamma: float = 0.99
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-3
    alpha_init: float = 0.2
    # null = -action_dim (the paper's -8 for the quadruped)
    target_entropy: float | None = None
    # Polyak factor of the target Q-nets per update
    target_tau: float = 0.003
    # gradient-norm clip for actor and critic (0 = off; the authors' rl_games ignored its 1.0)
    grad_clip: float = 1.0
    # what a phase inherits from the previous one: `actor` (the paper) or `actor_critic` (the authors' code)
    carry: str = "actor"
    # run the SAC loss and its backward through torch.compile (once per process: ~25 s with inductor, ~10 s with
    # aot_eager; inductor's cache makes later processes' inductor compile ~10 s)
    compile: bool = False
    # `inductor` generates fused C++ kernels (with selfexp's mask-free ReLU backwards: at or below plain
    # PyTorch's time per update on CPU, benchmarks/train_throughput.py) and needs a C++ compiler; `aot_eager`
    # traces away TorchRL's Python overhead and keeps PyTorch's own kernels; `auto`: inductor if g++/$CXX exists
    compile_backend: str = "auto"
    # the two Q-nets through torch.vmap (batched matmuls) or one after the other (eager on CPU ~10 % faster:
    # no expanded input copies, bias fused into the matmul); null = vmap exactly when compiled
    vmap_qnets: bool | None = None

    def __post_init__(self) -> None:
        require_choice("sac.carry", self.carry, CARRY_MODES)
        require_range("sac.gamma", self.gamma, low=0, high=1, open_low=True)
        for name in ("actor_lr", "critic_lr", "alpha_lr", "alpha_init"):
            require_range(f"sac.{name}", getattr(self, name), low=0, open_low=True)
        require_range("sac.target_entropy", self.target_entropy)
        require_range("sac.target_tau", self.target_tau, low=0, high=1, open_low=True)
        require_range("sac.grad_clip", self.grad_clip, low=0)
        if self.compile and self.vmap_qnets is False:
            raise ValueError(
                "sac.vmap_qnets=false with sac.compile=true: TorchRL's one-after-the-other Q-net path changes "
                "global pytree state, so torch.compile would retrace every update; use sac.vmap_qnets=null"
            )
        require_choice("sac.compile_backend", self.compile_backend, COMPILE_BACKENDS)

    @property
    def qnets_through_vmap(self) -> bool:
        """Whether SACLoss evaluates the two Q-nets through torch.vmap (`vmap_qnets`; null: when compiled)."""
        return self.compile if self.vmap_qnets is None else self.vmap_qnets
