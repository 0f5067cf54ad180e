"""selfexp: continual SAC on simulated robots and the persistent 'self' subnetwork analysis."""

import logging
import os

# OpenMP's idle threads sleep instead of spinning (read once, when torch loads libgomp, so it is set before any
# selfexp module imports torch): a spinning thread on a machine shared with other jobs holds a core while its
# partner waits to be scheduled, which made a loaded training job 10-25x slower (selfexp.cores)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# the project's cache folder (.ci/run keeps its virtual environments there too)
CACHE_DIR = os.path.join(os.path.expanduser("~"), ".cache", "selfexp")
# PyTorch's compile caches (inductor's FX graphs, AOTAutograd's, the kernels they build) live there, so the SAC
# loss's and the envs' compiles are paid once per machine and survive a reboot that empties /tmp, torch's default
# (docs/performance_notes.md); a TORCHINDUCTOR_CACHE_DIR of the user's wins. Set before any selfexp module imports
# torch._dynamo, which reads it once at import for its own cache.
COMPILE_CACHE_DIR = os.path.join(CACHE_DIR, "torchinductor")
os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", COMPILE_CACHE_DIR)
# jax's persistent compilation cache, for the same reason: the MJX backend's jitted physics step is compiled once per
# machine, not once per process; a JAX_COMPILATION_CACHE_DIR of the user's wins (read when jax is imported)
JAX_CACHE_DIR = os.path.join(CACHE_DIR, "jax")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", JAX_CACHE_DIR)

# torch's C++ extension helper warns "No CUDA runtime is found, using CUDA_HOME=..." when inductor loads it on a
# machine with a CUDA toolkit but no GPU (into the first progress bar): only that message is dropped
logging.getLogger("torch.utils.cpp_extension").addFilter(
    lambda record: not str(record.msg).startswith("No CUDA runtime is found")
)

__version__ = "0.1.0"
