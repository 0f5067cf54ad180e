"""SAC from TorchRL's parts: tanh-Gaussian ProbabilisticActor over selfexp's PolicyNet, two Q-nets,
SACLoss, SoftUpdate, Adam optimisers grouped into one (group_optimizers) and a fresh TensorDictReplayBuffer per
phase.

An update never waits for the device (with its fused Adam, on a CPU or CUDA device): whether its losses were
finite is kept on the device and read by `SACAgent.raise_if_nonfinite` at the phase's host checks
(selfexp.training.phase). Compiled (`sac.compile`), the update reads no tensor on the host at all; in eager mode
TorchRL's TanhNormal checks its bounds on the host each time it is built."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate, group_optimizers

from selfexp.config import NetworkConfig, SACConfig
from selfexp.policy import ACTIVATIONS, NetworkSpec, PolicyNet, QNet
from selfexp.training.compile import compile_loss


class NonFiniteLoss(RuntimeError):
    """A SAC loss became NaN or infinite: the phase attempt stops and counts as failed."""


def _skips_steps_on_device(optimizer: torch.optim.Optimizer) -> bool:
    """Whether `optimizer` takes `found_inf`: fused Adam skips its step when that tensor is 1, the protocol
    torch.amp.GradScaler uses, so a non-finite update leaves the weights as they were without a host sync."""
    return all(g.get("fused", False) for g in getattr(optimizer, "param_groups", ()))


def network_spec(net: NetworkConfig, obs_dim: int, act_dim: int) -> NetworkSpec:
    return NetworkSpec.of(net, obs_dim, act_dim)


def make_actor(spec: NetworkSpec, action_spec, device: torch.device) -> ProbabilisticActor:
    """The tanh-Gaussian actor; `actor.module[0].module` is the plain PolicyNet that checkpoints hold."""
    net = PolicyNet(spec).to(device)
    module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
    low = torch.as_tensor(action_spec.space.low, device=device).reshape(-1, spec.act_dim)[0]
    high = torch.as_tensor(action_spec.space.high, device=device).reshape(-1, spec.act_dim)[0]
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high},
        return_log_prob=False,
    )


def policy_net(actor: ProbabilisticActor) -> PolicyNet:
    """The PolicyNet inside a ProbabilisticActor made by make_actor."""
    net = actor.module[0].module
    assert isinstance(net, PolicyNet)
    return net


def make_qvalue(net: NetworkConfig, obs_dim: int, act_dim: int, device: torch.device) -> ValueOperator:
    """One Q-net template (SACLoss makes the two independent copies and their targets)."""
    if net.critic_like_actor:
        qnet = QNet(obs_dim, act_dim, network_spec(net, obs_dim, act_dim)).to(device)
        return ValueOperator(qnet, in_keys=["observation", "action"])
    mlp = MLP(
        in_features=obs_dim + act_dim,
        out_features=1,
        num_cells=[net.width] * net.depth,
        activation_class=ACTIVATIONS[net.activation],
        device=device,
    )
    return ValueOperator(mlp, in_keys=["observation", "action"])


@dataclass
class SACAgent:
    """Everything one phase attempt trains: loss module (actor, Q-nets, targets, alpha) and its optimiser."""

    actor: ProbabilisticActor
    loss: SACLoss
    target_updater: SoftUpdate
    # one Adam over three parameter groups, in this order: actor, Q-nets, log_alpha (each with its own lr)
    optimizer: torch.optim.Optimizer
    grad_clip: float
    loss_fn: object = None
    # updates so far (a host count)
    updates: int = 0
    # device-side record of the losses, read only by raise_if_nonfinite: all finite so far; how many updates
    # had finite losses before the first that had not; that update's (q, actor, alpha) losses
    _finite: torch.Tensor = field(init=False, repr=False)
    _finite_updates: torch.Tensor = field(init=False, repr=False)
    _first_bad: torch.Tensor = field(init=False, repr=False)
    # 1.0 from the first non-finite loss on: the fused optimiser's found_inf, so it skips every later step
    _skip: torch.Tensor = field(init=False, repr=False)

    def __post_init__(self) -> None:
        device = self.loss.log_alpha.device
        self._finite = torch.ones((), dtype=torch.bool, device=device)
        self._finite_updates = torch.zeros((), dtype=torch.long, device=device)
        self._first_bad = torch.zeros(3, device=device, dtype=self.loss.log_alpha.dtype)
        self._skip = torch.zeros((), device=device)

    @property
    def policy(self) -> PolicyNet:
        return policy_net(self.actor)

    def update(self, batch: TensorDict) -> dict[str, torch.Tensor]:
        """One SAC update (critic, actor, temperature, Polyak target), without a host sync. From the first NaN or
        infinite loss on, the optimiser skips its steps and raise_if_nonfinite raises NonFiniteLoss."""
        out = (self.loss if self.loss_fn is None else self.loss_fn)(batch)
        loss_q, loss_pi, loss_alpha = out["loss_qvalue"], out["loss_actor"], out["loss_alpha"]
        total = loss_q + loss_pi + loss_alpha
        losses = torch.stack([loss_q, loss_pi, loss_alpha]).detach()
        # while all are finite, _first_bad follows the losses; it keeps those of the first non-finite update
        torch.where(self._finite, losses, self._first_bad, out=self._first_bad)
        self._finite &= torch.isfinite(losses).all()
        self._finite_updates += self._finite
        self.updates += 1
        skips = _skips_steps_on_device(self.optimizer)
        if not skips:  # an unfused optimiser cannot skip a step on the device: check on the host
            self.raise_if_nonfinite()
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        if self.grad_clip > 0:
            nn.utils.clip_grad_norm_(
                self.loss.actor_network_params.values(True, True), self.grad_clip, foreach=True
            )
            nn.utils.clip_grad_norm_(
                self.loss.qvalue_network_params.values(True, True), self.grad_clip, foreach=True
            )
        if skips:
            self._skip.copy_(~self._finite)
            self.optimizer.found_inf = self._skip
        self.optimizer.step()
        self.target_updater.step()
        return {
            "loss_qvalue": loss_q.detach(),
            "loss_actor": loss_pi.detach(),
            "loss_alpha": loss_alpha.detach(),
            "alpha": out["alpha"].detach(),
            "entropy": out["entropy"].detach(),
        }

    def raise_if_nonfinite(self) -> None:
        """Raise NonFiniteLoss if any update so far had a NaN or infinite loss (one read of the device)."""
        if bool(self._finite):
            return
        q, pi, alpha = self._first_bad.tolist()
        bad = int(self._finite_updates) + 1
        raise NonFiniteLoss(
            f"non-finite SAC loss (q={q:.3g}, actor={pi:.3g}, alpha={alpha:.3g}) at update {bad}, found after "
            f"update {self.updates}; the optimiser skipped the steps from update {bad} on"
        )

    # --------------------------------------------------------------- carrying weights between phases
    def actor_state(self) -> dict[str, torch.Tensor]:
        return {k: v.detach().clone() for k, v in self.policy.state_dict().items()}

    def critic_state(self) -> dict[str, torch.Tensor]:
        """Q-nets, target Q-nets and log_alpha as a flat dict (safetensors keys)."""
        out = {}
        for prefix, params in (
            ("qvalue.", self.loss.qvalue_network_params),
            ("target_qvalue.", self.loss.target_qvalue_network_params),
        ):
            for k, v in params.flatten_keys(".").items():
                out[prefix + k] = v.detach().clone()
        out["log_alpha"] = self.loss.log_alpha.detach().clone().reshape(1)
        return out

    def load_actor_state(self, state: Mapping[str, torch.Tensor]) -> None:
        self.policy.load_state_dict(state, strict=True)

    def load_critic_state(self, state: Mapping[str, torch.Tensor]) -> None:
        """Load Q-nets and targets (log_alpha stays fresh, as the authors reset it every phase)."""
        for prefix, params in (
            ("qvalue.", self.loss.qvalue_network_params),
            ("target_qvalue.", self.loss.target_qvalue_network_params),
        ):
            flat = params.flatten_keys(".")
            for k in flat.keys():
                flat[k].data.copy_(state[prefix + k])


def make_agent(
    net_cfg: NetworkConfig,
    sac: SACConfig,
    spec: NetworkSpec,
    action_spec,
    device: torch.device,
) -> SACAgent:
    """A fresh SAC agent: new actor, Q-nets, temperature and optimisers."""
    actor = make_actor(spec, action_spec, device)
    qvalue = make_qvalue(net_cfg, spec.obs_dim, spec.act_dim, device)
    # initialise lazy shapes with one forward pass
    fake = TensorDict(
        {
            "observation": torch.zeros(2, spec.obs_dim, device=device),
            "action": torch.zeros(2, spec.act_dim, device=device),
        },
        batch_size=[2],
    )
    qvalue(fake)
    loss = SACLoss(
        actor_network=actor,
        qvalue_network=qvalue,
        num_qvalue_nets=2,
        loss_function="l2",
        alpha_init=sac.alpha_init,
        target_entropy=sac.target_entropy if sac.target_entropy is not None else -float(spec.act_dim),
        action_spec=action_spec,
        delay_actor=False,
        delay_qvalue=True,
        deactivate_vmap=not sac.qnets_through_vmap,
    )
    loss.make_value_estimator(gamma=sac.gamma)
    updater = SoftUpdate(loss, tau=sac.target_tau)
    actor_params = list(loss.actor_network_params.flatten_keys().values())
    critic_params = list(loss.qvalue_network_params.flatten_keys().values())
    # fused Adam: one kernel per parameter group instead of a Python loop over tensors (~7 % faster updates)
    fused = device.type in ("cpu", "cuda")
    # grouped as TorchRL's SAC does: each optimiser's group keeps its lr and `fused`, and one step steps all three
    optimizer = group_optimizers(
        torch.optim.Adam(actor_params, lr=sac.actor_lr, fused=fused),
        torch.optim.Adam(critic_params, lr=sac.critic_lr, fused=fused),
        torch.optim.Adam([loss.log_alpha], lr=sac.alpha_lr, fused=fused),
    )
    return SACAgent(
        actor=actor,
        loss=loss,
        target_updater=updater,
        optimizer=optimizer,
        grad_clip=sac.grad_clip,
        loss_fn=compile_loss(loss, sac.compile_backend) if sac.compile else None,
    )


def replay_buffer_bytes(size: int, obs_dim: int, act_dim: int) -> int:
    """What make_replay_buffer's storage takes when full: per transition the observation, the next observation,
    the action and the reward (float32) and the done, terminated and truncated flags (bool), the keys
    selfexp.training.phase stores."""
    return size * (4 * (2 * obs_dim + act_dim + 1) + 3)


def make_replay_buffer(size: int, batch_size: int, device: torch.device) -> TensorDictReplayBuffer:
    """A fresh uniform replay buffer for one phase."""
    return TensorDictReplayBuffer(
        # compilable: the storage keeps its write cursor as a tensor (one process), where the default reads
        # it back to the host (a device sync) at every extend
        storage=LazyTensorStorage(size, device=device, compilable=True),
        sampler=RandomSampler(),
        batch_size=batch_size,
    )
