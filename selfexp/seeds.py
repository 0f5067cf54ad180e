"""Every seed selfexp derives, and the SeedSequence spawn keys that keep their streams apart.

A derived seed is drawn from numpy's SeedSequence(entropy, spawn_key=key): streams with different entropy or
different keys are independent. The keys, by stream (their values are part of every recorded run: changing one
changes what a seed trains):

- phase attempt (curriculum runs): entropy `seed`, key (PHASE_KEY=0, cycle, position, attempt)
- random-policy baseline of a behaviour: entropy `seed`, key (BASELINE_KEY=1, position)
- transfer attempt: entropy `seed`, key (TRANSFER_KEY=2, source checkpoint index, target position, attempt)
- lesion draw of a transfer: entropy `intervention.pick_seed`, key (TRANSFER_KEY=2, source checkpoint index)
- unit pick of a transfer: entropy `intervention.pick_seed`, key (source checkpoint index, layer, SIDE[side]),
  used as a numpy Generator's seed (not a 32-bit seed); three words, so it never meets the lesion draw's two
- Meta-World world: entropy the phase attempt's seed, key (world,)

The `authors` rule (config `seeding=authors`) is the paper authors' offsets instead: seed + 1000 cycle +
100 position + attempt for a phase attempt, seed + 7 for every baseline.
"""

from __future__ import annotations

import numpy as np

# how phase attempts and baselines get their seeds: `sequence` (SeedSequence spawn keys) or `authors` (offsets,
# under which runs with neighbouring seeds share attempts: seed 1's attempt 0 is seed 0's attempt 1)
SEEDING = ("sequence", "authors")
SEED_LIMIT = 2**32  # numpy's legacy seeding and MuJoCo's take 32-bit seeds

# first spawn-key word of the streams drawn from `seed`: which kind of seed, so no two kinds share a key
PHASE_KEY, BASELINE_KEY, TRANSFER_KEY = 0, 1, 2
# last spawn-key word of a unit pick: which pool the units are drawn from
SIDE = {"self": 0, "task": 1}


def spawned_seed(entropy: int, *key: int) -> int:
    """A 32-bit seed of its own stream: SeedSequence(entropy) with a spawn key, independent across both."""
    return int(np.random.SeedSequence(entropy, spawn_key=key).generate_state(1, np.uint32)[0])


def phase_seed(seed: int, cycle: int, position: int, attempt: int, rule: str = "sequence") -> int:
    """The seed of one phase attempt (its env, collector, torch and reference episode) under `rule`."""
    if rule == "authors":
        return seed + 1000 * cycle + 100 * position + attempt
    return spawned_seed(seed, PHASE_KEY, cycle, position, attempt)


def baseline_seed(seed: int, position: int, rule: str = "sequence") -> int:
    """The seed of the random-policy baseline of the curriculum's `position`-th distinct behaviour."""
    if rule == "authors":
        return seed + 7
    return spawned_seed(seed, BASELINE_KEY, position)


def transfer_seed(seed: int, source_index: int, target_position: int, attempt: int) -> int:
    """The seed of one transfer attempt: the same for both conditions of a matched pair."""
    return spawned_seed(seed, TRANSFER_KEY, source_index, target_position, attempt)


def lesion_seed(pick_seed: int, source_index: int) -> int:
    """The seed of the lesion's weight redraw for one source checkpoint."""
    return spawned_seed(pick_seed, TRANSFER_KEY, source_index)


def pick_generator(pick_seed: int, source_index: int, layer: int, side: str) -> np.random.Generator:
    """The generator whose permutation of a pool picks one layer's units (a prefix serves any smaller N)."""
    return np.random.default_rng(
        np.random.SeedSequence(pick_seed, spawn_key=(source_index, layer, SIDE[side]))
    )


def world_seed(seed: int, world: int) -> int:
    """World `world`'s own 32-bit seed: SeedSequence(seed) with spawn key (world,), independent across worlds."""
    return spawned_seed(seed, world)


__all__ = [
    "BASELINE_KEY",
    "PHASE_KEY",
    "SEEDING",
    "SEED_LIMIT",
    "SIDE",
    "TRANSFER_KEY",
    "baseline_seed",
    "lesion_seed",
    "phase_seed",
    "pick_generator",
    "spawned_seed",
    "transfer_seed",
    "world_seed",
]
