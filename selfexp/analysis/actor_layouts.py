"""Which tensors of a flat state dict are the actor: its hidden Linear chain and its head, per source layout
(Stable-Baselines3 SAC / TD3 / PPO, selfexp's PolicyNet, CleanRL's actors, TorchRL or any one nn.Sequential)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import torch

from selfexp.subnet.errors import AnalysisError

# how a head's output becomes an env action: tanh-squashed to the action bounds (SAC, TD3, TorchRL's TanhNormal /
# TanhDelta) or the Gaussian mean clipped to them (PPO)
SQUASH, CLIP = "squash", "clip"
SB3_FEATURES = ("features_extractor.", "pi_features_extractor.", "actor.features_extractor.")


@dataclass
class Layout:
    """Which modules of a state dict are the actor: the hidden Linear chain, the head, and what else belongs to it."""

    name: str
    hidden: list[str]
    head: str
    scope: list[str]  # key prefixes owned by the actor: every tensor under them must be accounted for
    extras: list[str] = field(default_factory=list)  # keys under the scope that are not part of the MLP
    action: str = SQUASH


def _is_linear(sd: Mapping[str, torch.Tensor], name: str) -> bool:
    w, b = sd.get(f"{name}.weight"), sd.get(f"{name}.bias")
    return w is not None and w.ndim == 2 and b is not None and b.ndim == 1 and b.shape[0] == w.shape[0]


def _numbered(sd: Mapping[str, torch.Tensor], prefix: str) -> list[str]:
    """The Linear modules `prefix0`, `prefix2`, ... of an nn.Sequential, by index."""
    idx = {int(m.group(1)) for k in sd if (m := re.fullmatch(re.escape(prefix) + r"(\d+)\.weight", k))}
    return [f"{prefix}{i}" for i in sorted(idx) if _is_linear(sd, f"{prefix}{i}")]


def _chain(sd: Mapping[str, torch.Tensor], prefix: str) -> list[str]:
    """A Sequential's Linear modules, refused when there are none."""
    chain = _numbered(sd, prefix)
    if not chain:
        raise AnalysisError(f"no Linear layers under {prefix or '(top level)'}")
    return chain


def _prefixes(sd: Mapping[str, torch.Tensor], suffix: str) -> list[str]:
    """Every key prefix P with P + suffix in the state dict (P empty or ending with a dot), sorted."""
    return sorted(
        k[: -len(suffix)] for k in sd if k.endswith(suffix) and (k == suffix or k[-len(suffix) - 1] == ".")
    )


def _prefix_of(sd: Mapping[str, torch.Tensor], suffix: str) -> str | None:
    hits = _prefixes(sd, suffix)
    return hits[0] if hits else None


def find_layout(sd: Mapping[str, torch.Tensor], fmt: str) -> Layout:
    """Recognise the actor in a flat state dict, or refuse with what was found."""
    if fmt == "sb3":
        return sb3_layout(sd)
    for family in (selfexp_layout, cleanrl_layout, cleanrl_ppo_layout):
        layout = family(sd)
        if layout is not None:
            return layout
    return sequential_layout(sd)


def sb3_layout(sd: Mapping[str, torch.Tensor]) -> Layout:
    """A Stable-Baselines3 policy's actor: SAC, TD3 or PPO, refused with a features extractor that has weights."""
    extractor = sorted({k.split(".")[0] for k in sd if k.startswith(SB3_FEATURES)})
    if extractor:
        raise AnalysisError(
            f"the policy has a features extractor with weights ({', '.join(extractor)}: a CNN or custom "
            "network), not an MLP on the observations"
        )
    if "actor.latent_pi.0.weight" in sd and _is_linear(sd, "actor.mu"):
        return Layout("sb3_sac", _numbered(sd, "actor.latent_pi."), "actor.mu", ["actor."],
                      ["actor.log_std.weight", "actor.log_std.bias", "actor.log_std"])  # fmt: skip
    if "actor.mu.0.weight" in sd:
        chain = _chain(sd, "actor.mu.")
        return Layout("sb3_td3", chain[:-1], chain[-1], ["actor."])
    if "mlp_extractor.policy_net.0.weight" in sd and _is_linear(sd, "action_net"):
        return Layout("sb3_ppo", _numbered(sd, "mlp_extractor.policy_net."), "action_net",
                      ["mlp_extractor.policy_net.", "action_net.", "log_std"], ["log_std"], CLIP)  # fmt: skip
    raise AnalysisError(
        "a Stable-Baselines3 policy whose actor is none of SAC (actor.latent_pi + actor.mu), TD3 (actor.mu) or "
        f"PPO (mlp_extractor.policy_net + action_net); keys: {', '.join(list(sd)[:6])}"
    )


def selfexp_layout(sd: Mapping[str, torch.Tensor]) -> Layout | None:
    """selfexp's own PolicyNet (hidden_i.linear, head or head_mu), under any prefix; None when absent."""
    p = _prefix_of(sd, "hidden_0.linear.weight")
    if p is None:
        return None
    norms = [k for k in sd if k.startswith(p) and ".norm." in k]
    if norms:
        raise AnalysisError(f"{norms[0]}: a LayerNorm inside the hidden layers; only plain MLPs are read")
    hidden, i = [], 0
    while _is_linear(sd, f"{p}hidden_{i}.linear"):
        hidden.append(f"{p}hidden_{i}.linear")
        i += 1
    head = f"{p}head" if _is_linear(sd, f"{p}head") else f"{p}head_mu"
    return Layout(
        "selfexp", hidden, head, [p] if p else [""], [f"{p}head_log_std.weight", f"{p}head_log_std.bias"]
    )


def cleanrl_layout(sd: Mapping[str, torch.Tensor]) -> Layout | None:
    """CleanRL's SAC / TD3 Actor (fc1, fc2, ... then fc_mean or fc_mu), alone or first of the tuple CleanRL saves."""
    heads = [
        q for q in _prefixes(sd, "fc1.weight") if any(_is_linear(sd, f"{q}{h}") for h in ("fc_mean", "fc_mu"))
    ]
    if not heads:
        return None
    p = heads[0]
    hidden, i = [], 1
    while _is_linear(sd, f"{p}fc{i}"):
        hidden.append(f"{p}fc{i}")
        i += 1
    head = f"{p}fc_mean" if _is_linear(sd, f"{p}fc_mean") else f"{p}fc_mu"
    extras = [f"{p}fc_logstd.weight", f"{p}fc_logstd.bias", f"{p}action_scale", f"{p}action_bias"]
    return Layout("cleanrl", hidden, head, [p] if p else [""], extras)


def cleanrl_ppo_layout(sd: Mapping[str, torch.Tensor]) -> Layout | None:
    """CleanRL's PPO agent (actor_mean, a Sequential, and actor_logstd); None when absent."""
    p = _prefix_of(sd, "actor_mean.0.weight")
    if p is None:
        return None
    chain = _chain(sd, f"{p}actor_mean.")
    return Layout("cleanrl_ppo", chain[:-1], chain[-1], [f"{p}actor_mean.", f"{p}actor_logstd"],
                  [f"{p}actor_logstd"], CLIP)  # fmt: skip


def sequential_layout(sd: Mapping[str, torch.Tensor]) -> Layout:
    """Anything else (TorchRL's TensorDictModule / ProbabilisticActor, a bare nn.Sequential): one Sequential of
    Linears, its last the head; refused when the Linears are not one numbered Sequential."""
    linears = sorted({k[: -len(".weight")] for k in sd if k.endswith(".weight") and _is_linear(sd, k[:-7])})
    groups = sorted({m.rsplit(".", 1)[0] if "." in m else "" for m in linears})
    if len(groups) != 1 or not linears:
        found = ", ".join(f"{g or '(top level)'}" for g in groups) or "no Linear layers"
        raise AnalysisError(
            f"no known actor layout (SB3, CleanRL fc1..fc_mean, TorchRL module.0..., selfexp hidden_i) and not one "
            f"nn.Sequential of Linear layers (found Linear layers under: {found}); save the actor's state dict alone"
        )
    chain = _chain(sd, f"{groups[0]}." if groups[0] else "")
    if len(chain) != len(linears):
        raise AnalysisError(
            f"Linear layers {', '.join(linears)} are not numbered like an nn.Sequential, so their order is unknown"
        )
    name = "torchrl" if next(iter(sd)).startswith("module.") else "sequential"
    return Layout(name, chain[:-1], chain[-1], [""])
