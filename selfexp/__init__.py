"""selfexp: continual SAC on simulated robots and the persistent 'self' subnetwork analysis."""

import os

# OpenMP's idle threads sleep instead of spinning (read once, when torch loads libgomp, so it is set before any
# selfexp module imports torch): a spinning thread on a machine shared with other jobs holds a core while its
# partner waits to be scheduled, which made a loaded training job 10-25x slower (selfexp.cores)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
