"""selfexp: continual SAC on simulated robots and the persistent 'self' subnetwork analysis."""

__version__ = "0.1.0"
