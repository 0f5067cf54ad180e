"""selfexp: continual SAC on simulated robots and the persistent 'self' subnetwork analysis."""

import os

# OpenMP's idle threads sleep instead of spinning (read once, when torch loads libgomp, so it is set before any
# selfexp module imports torch): a spinning thread on a machine shared with other jobs holds a core while its
# partner waits to be scheduled, which made a loaded training job 10-25x slower (selfexp.cores)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"


def persistent_compile_cache() -> str | None:
    """Point PyTorch's compile caches (TORCHINDUCTOR_CACHE_DIR, unless the user set it) at the user's cache folder,
    `~/.cache/selfexp/torchinductor` (or under $XDG_CACHE_HOME), where torch's default is a folder in /tmp: the SAC
    loss's compile is then paid once per machine, not once per boot. Call before the first torch.compile; returns
    the folder in use, or None where it cannot be created (torch's default stays)."""
    if "TORCHINDUCTOR_CACHE_DIR" in os.environ:
        return os.environ["TORCHINDUCTOR_CACHE_DIR"]
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    path = os.path.join(root, "selfexp", "torchinductor")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = path
    return path
