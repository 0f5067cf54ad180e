"""Other people's checkpoint files as flat state dicts, by format: Stable-Baselines3 zips, PyTorch files, safetensors.

The format is detected from the file's bytes, never its name. Nothing is unpickled: SB3's `policy.pth` and PyTorch
files go through `torch.load(weights_only=True)`, SB3's `data` member is read as JSON, safetensors as safetensors.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from pickle import UnpicklingError  # the error type of torch's weights-only unpickler; nothing here unpickles

import torch

from selfexp.subnet.errors import AnalysisError

# SB3's activation_fn defaults (stable_baselines3 2.x): SAC and TD3 policies ReLU, the on-policy ActorCriticPolicy Tanh
SB3_DEFAULT_ACTIVATION = {"sac": "relu", "td3": "relu", "common": "tanh"}
TORCH_ACTIVATION_NAMES = {"ReLU": "relu", "Tanh": "tanh", "ELU": "elu", "LeakyReLU": "leaky_relu"}


def refused(path: Path, why: str) -> AnalysisError:
    """The one-line refusal of a file: its path, then why."""
    return AnalysisError(f"{path}: {why}")


def detect_format(path: Path) -> str:
    """`sb3`, `torch` or `safetensors`, from the file's bytes (never its name)."""
    if not path.is_file():
        raise refused(path, "no such checkpoint file")
    with path.open("rb") as f:
        head = f.read(16)
    if zipfile.is_zipfile(path):
        try:
            with zipfile.ZipFile(path) as z:
                names = z.namelist()
        except (zipfile.BadZipFile, OSError) as exc:
            raise refused(path, f"a damaged zip archive ({exc})") from None
        if "policy.pth" in names and "data" in names:
            return "sb3"
        if any(n == "data.pkl" or n.endswith("/data.pkl") for n in names):
            return "torch"
        raise refused(
            path,
            "a zip archive that is neither a Stable-Baselines3 model (data + policy.pth) nor a PyTorch file "
            f"(.../data.pkl); members: {', '.join(names[:6])}",
        )
    if len(head) >= 9:
        n = int.from_bytes(head[:8], "little")
        if head[8:9] == b"{" and 0 < n <= path.stat().st_size - 8:
            return "safetensors"
    if head[:1] == b"\x80":  # a pickle stream: PyTorch's legacy format, read by the weights-only unpickler
        return "torch"
    raise refused(
        path,
        f"not a Stable-Baselines3 .zip, a PyTorch state dict (.pt/.pth) or a safetensors file "
        f"(it starts with {head[:8]!r})",
    )


def _weights_only_load(data: bytes | Path, path: Path):
    try:
        src = io.BytesIO(data) if isinstance(data, bytes) else str(data)
        with (
            warnings.catch_warnings()
        ):  # torch warns about pickle protocols; the file is refused or read either way
            warnings.simplefilter("ignore", UserWarning)
            return torch.load(src, weights_only=True, map_location="cpu")
    except (UnpicklingError, RuntimeError, AttributeError, ValueError, EOFError) as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        why = next(
            (ln for ln in lines if "Unsupported global" in ln), lines[0] if lines else type(exc).__name__
        )
        raise refused(
            path,
            f"refused: reading it would need arbitrary unpickling ({why[:160]}); save the actor's "
            "state_dict() (torch.save(actor.state_dict(), path)) or safetensors instead",
        ) from None


def flatten_tensors(obj, prefix: str = "") -> dict[str, torch.Tensor]:
    """Tensors of a state dict, or of nested dicts / tuples of state dicts (CleanRL saves tuples), by dotted key."""
    out: dict[str, torch.Tensor] = {}
    if isinstance(obj, torch.Tensor):
        out[prefix.rstrip(".")] = obj
    elif isinstance(obj, Mapping):
        for k, v in obj.items():
            out |= flatten_tensors(v, f"{prefix}{k}.")
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            out |= flatten_tensors(v, f"{prefix}{i}.")
    return out


def _sb3_hints(data: dict) -> tuple[str | None, str | None]:
    """(algorithm family, activation) from an SB3 zip's `data` JSON: policy_class's module and policy_kwargs."""
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    family = next((f for f in SB3_DEFAULT_ACTIVATION if f".{f}." in f"{module}."), None)
    kwargs = data.get("policy_kwargs") or {}
    act = kwargs.get("activation_fn") if isinstance(kwargs, dict) else None
    if act is None:
        return family, SB3_DEFAULT_ACTIVATION.get(family) if family else None
    name = re.search(r"\.(\w+)'?>?$", str(act))
    cls = name.group(1) if name else str(act)
    if cls not in TORCH_ACTIVATION_NAMES:
        raise AnalysisError(
            f"activation_fn {act} is not one the analysis rebuilds ({', '.join(TORCH_ACTIVATION_NAMES)})"
        )
    return family, TORCH_ACTIVATION_NAMES[cls]


def read_state_dict(path: Path) -> tuple[str, dict[str, torch.Tensor], str | None]:
    """(format, flat tensors, activation the file states or None), without executing pickled code."""
    fmt = detect_format(path)
    said = None
    if fmt == "sb3":
        try:
            with zipfile.ZipFile(path) as z:
                raw, data_text = z.read("policy.pth"), z.read("data")
        except (zipfile.BadZipFile, OSError) as exc:
            raise refused(path, f"a damaged Stable-Baselines3 zip ({exc})") from None
        try:
            data = json.loads(data_text)
        except ValueError as exc:
            raise refused(path, f"its `data` member is not JSON ({exc})") from None
        try:
            _, said = _sb3_hints(data if isinstance(data, dict) else {})
        except AnalysisError as exc:
            raise refused(path, str(exc)) from None
        tensors = flatten_tensors(_weights_only_load(raw, path))
    elif fmt == "torch":
        tensors = flatten_tensors(_weights_only_load(path, path))
    else:
        from safetensors import SafetensorError, safe_open

        try:
            with safe_open(str(path), framework="pt") as f:
                tensors = {k: f.get_tensor(k) for k in f.keys()}
                said = (f.metadata() or {}).get("activation")
        except (SafetensorError, OSError, ValueError) as exc:
            raise refused(path, f"corrupt safetensors file ({exc})") from None
    if not tensors:
        raise refused(path, f"holds no tensors (read as {fmt}); a state dict of the actor is needed")
    return fmt, tensors, said


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
