"""Continual SAC training: run plans, the experiment that runs them, the phase loop and its callbacks, SAC parts, the plateau rule and the Hydra app glue."""
