"""The seed streams: each derivation is SeedSequence(entropy) with its documented spawn key, and no two collide."""

from __future__ import annotations

import numpy as np

from selfexp import seeds


def _raw(entropy: int, *key: int) -> int:
    return int(np.random.SeedSequence(entropy, spawn_key=key).generate_state(1, np.uint32)[0])


def test_each_stream_has_its_documented_key():
    assert seeds.phase_seed(3, 2, 1, 0) == _raw(3, 0, 2, 1, 0)
    assert seeds.baseline_seed(3, 2) == _raw(3, 1, 2)
    assert seeds.transfer_seed(3, 4, 1, 0) == _raw(3, 2, 4, 1, 0)
    assert seeds.lesion_seed(5, 4) == _raw(5, 2, 4)
    assert seeds.world_seed(9, 6) == _raw(9, 6)
    want = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(4, 1, 1))).permutation(50)
    assert (seeds.pick_generator(5, 4, 1, "task").permutation(50) == want).all()


def test_authors_rule_is_their_offsets():
    assert seeds.phase_seed(10, 2, 1, 3, "authors") == 10 + 2000 + 100 + 3
    assert seeds.baseline_seed(10, 2, "authors") == 17


def test_streams_of_one_seed_do_not_collide():
    drawn = [seeds.phase_seed(0, c, p, a) for c in range(4) for p in range(3) for a in range(3)]
    drawn += [seeds.baseline_seed(0, p) for p in range(3)]
    drawn += [seeds.transfer_seed(0, s, p, a) for s in range(4) for p in range(3) for a in range(3)]
    drawn += [seeds.lesion_seed(0, s) for s in range(4)]
    assert len(set(drawn)) == len(drawn)
