"""Continual SAC training: the curriculum runner, SAC parts, the plateau rule and the Hydra app glue."""
