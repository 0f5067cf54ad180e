"""Each analysis stage on hand-made inputs whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from selfexp.subnet.activations import LayerState, cross_cosine, layer_state
from selfexp.subnet.blocks import block_labels, block_sizes, display_order, self_mask
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.matching import combine_neighbours, match_layers, percent_change
from selfexp.subnet.states import sample_states
from selfexp.subnet.structure import needed_pairs, pairings_of


def block_diagonal(sizes: list[int], within: float = 0.9, between: float = 0.1) -> np.ndarray:
    """A co-activation matrix with blocks of the given sizes (in unit order)."""
    n = sum(sizes)
    r = np.full((n, n), between)
    start = 0
    for s in sizes:
        r[start : start + s, start : start + s] = within
        start += s
    np.fill_diagonal(r, 1.0)
    return r


def test_block_diagonal_coactivation_gives_its_blocks():
    r = block_diagonal([3, 5, 2, 1])
    labels = block_labels(r, tau=0.7)
    # sizes rank the blocks: the 5-block is self (1), then the 3-block, the 2-block, the singleton
    assert labels.tolist() == [2, 2, 2, 1, 1, 1, 1, 1, 3, 3, 4]
    assert block_sizes(labels).tolist() == [5, 3, 2, 1]
    assert self_mask(labels).sum() == 5


def test_blocks_use_absolute_correlation_and_threshold_inclusively():
    r = block_diagonal([4, 4], within=-0.7)  # anti-correlated units belong together; |R| = tau is an edge
    labels = block_labels(r, tau=0.7)
    assert block_sizes(labels).tolist() == [4, 4]
    assert block_sizes(block_labels(r, tau=0.71)).tolist() == [1] * 8


def test_permuted_blocks_are_found_wherever_the_units_sit():
    rng = np.random.default_rng(3)
    r = block_diagonal([6, 3, 3])
    perm = rng.permutation(12)
    labels = block_labels(r[np.ix_(perm, perm)], tau=0.5)
    assert sorted(np.flatnonzero(labels == 1).tolist()) == sorted(np.flatnonzero(perm < 6).tolist())


def test_tie_rule_is_the_lowest_alive_unit_index():
    r = block_diagonal([2, 2, 2])
    order = np.array([4, 2, 0, 5, 3, 1])  # blocks {0,1},{2,3},{4,5} land at positions {2,5},{1,4},{0,3}
    labels = block_labels(r[np.ix_(order, order)], tau=0.5)
    # the block holding position 0 wins the tie, then the one holding position 1
    assert labels.tolist() == [1, 2, 3, 1, 2, 3]


def test_fewer_than_three_units_form_one_block():
    assert block_labels(np.eye(2), tau=0.7).tolist() == [1, 1]
    assert block_labels(np.eye(1), tau=0.7).tolist() == [1]


def test_display_order_groups_blocks_by_rank():
    rng = np.random.default_rng(0)
    r = block_diagonal([2, 5, 4])
    perm = rng.permutation(11)
    rp = r[np.ix_(perm, perm)]
    labels = block_labels(rp, tau=0.5)
    order = display_order(rp, labels, tau=0.5)
    assert sorted(order.tolist()) == list(range(11))
    assert labels[order].tolist() == sorted(labels.tolist())


def test_dead_units_are_excluded_and_counted():
    rng = np.random.default_rng(1)
    acts = torch.from_numpy(np.maximum(rng.standard_normal((400, 6)), 0)).float()
    acts[:, 2] = 0.0  # a dead ReLU
    acts[:, 4] = 3.0  # constant: no variance either
    acts[:, 5] = 0.0
    acts[:5, 5] = 1e-7  # varies, but below min_std
    st = layer_state(acts.clone(), min_std=1e-5, where="test")
    assert st.alive.tolist() == [0, 1, 3]
    assert (st.width, st.n_alive, st.n_dead) == (6, 3, 3)
    assert st.coact.shape == (3, 3)
    # dead units keep a zero trace, so they can never be matched to anything
    assert torch.all(st.zhat[:, [2, 4, 5]] == 0)
    assert layer_state(acts.clone(), min_std=0.0, where="test").alive.tolist() == [0, 1, 3, 5]


def test_a_layer_whose_every_unit_is_dead_is_refused():
    with pytest.raises(AnalysisError, match="every unit is dead"):
        layer_state(torch.zeros(50, 4), min_std=1e-5, where="run/p000 layer hidden_1")


def test_coactivation_is_the_pearson_correlation():
    rng = np.random.default_rng(2)
    x = rng.standard_normal((500, 5)) @ rng.standard_normal((5, 5)) + 4.0
    st = layer_state(torch.from_numpy(x).float(), min_std=1e-5, where="test")
    np.testing.assert_allclose(st.coact, np.corrcoef(x.T), atol=1e-5)
    assert np.all(np.diag(st.coact) == 1.0)
    # the unit-norm traces give the same correlations, within a checkpoint and across two
    np.testing.assert_allclose(cross_cosine(st, st), np.corrcoef(x.T), atol=1e-5)
    np.testing.assert_allclose(st.zhat.norm(dim=0).numpy(), 1.0, atol=1e-5)


def _state(x: np.ndarray) -> LayerState:
    return layer_state(torch.from_numpy(x).float(), min_std=1e-5, where="test")


def test_a_permuted_copy_is_matched_back_exactly_with_persistence_one():
    rng = np.random.default_rng(4)
    x = np.maximum(rng.standard_normal((2000, 12)) @ rng.standard_normal((12, 12)), 0)
    perm = rng.permutation(12)
    pm = match_layers(_state(x), _state(x[:, perm]))
    # source unit i sits at target position where perm == i
    np.testing.assert_array_equal(perm[pm.cols], pm.rows)
    np.testing.assert_allclose(pm.persistence, 1.0, atol=1e-5)
    np.testing.assert_allclose(percent_change(pm.persistence), 0.0, atol=1e-3)


def test_rectangular_matching_leaves_extra_units_unscored():
    rng = np.random.default_rng(5)
    x = rng.standard_normal((1000, 6))
    src, tgt = _state(x[:, :4]), _state(x)
    pm = match_layers(src, tgt)
    assert pm.rows.tolist() == [0, 1, 2, 3] and pm.cols.tolist() == [0, 1, 2, 3]
    scores = pm.per_unit("target")
    assert np.isnan(scores[4:]).all() and np.allclose(scores[:4], 1.0, atol=1e-5)


def test_persistence_terms_on_a_known_pair():
    rng = np.random.default_rng(6)
    a = rng.standard_normal((20_000, 4)) @ np.array(
        [[1.0, 0.5, 0.0, 0.2], [0.0, 1.0, 0.6, 0.0], [0.0, 0.0, 1.0, 0.4], [0.0, 0.0, 0.0, 1.0]]
    )
    b = a.copy()
    b[:, 3] += 0.7 * rng.standard_normal(20_000)  # one unit changes, the rest are the same units
    pm = match_layers(_state(a), _state(b))
    assert pm.rows.tolist() == pm.cols.tolist() == [0, 1, 2, 3]
    ca, cb = np.corrcoef(a.T), np.corrcoef(b.T)
    act = [abs(np.corrcoef(a[:, i], b[:, i])[0, 1]) for i in range(4)]
    np.fill_diagonal(ca, 0.0)
    np.fill_diagonal(cb, 0.0)
    conn = [abs(ca[i] @ cb[i]) / (np.linalg.norm(ca[i]) * np.linalg.norm(cb[i])) for i in range(4)]
    np.testing.assert_allclose(pm.act_sim, act, atol=1e-4)
    np.testing.assert_allclose(pm.conn_sim, conn, atol=1e-4)
    np.testing.assert_allclose(pm.persistence, 0.5 * (np.array(act) + np.array(conn)), atol=1e-4)
    assert pm.act_sim[3] < 0.9 and np.all(pm.act_sim[:3] > 0.999)


def test_neighbour_pairings_follow_the_authors_end_rule():
    assert needed_pairs(4, two_neighbour=False) == [(0, 1), (1, 2), (2, 3)]
    assert needed_pairs(4, two_neighbour=True) == [(0, 1), (1, 2), (2, 3), (0, 2), (1, 3)]
    assert pairings_of(0, 4, True) == [((0, 1), "source"), ((0, 2), "source")]
    assert pairings_of(3, 4, True) == [((2, 3), "target"), ((1, 3), "target")]
    assert pairings_of(2, 4, True) == [((1, 2), "target"), ((2, 3), "source")]
    assert pairings_of(0, 4, False) == [((0, 1), "source")]
    assert pairings_of(2, 4, False) == [((1, 2), "target")]


def test_neighbour_scores_average_act_and_conn_where_matched():
    rng = np.random.default_rng(7)
    x = rng.standard_normal((3000, 4))
    noisy = x + 0.8 * rng.standard_normal(x.shape)
    pm_same = match_layers(_state(x), _state(x))
    pm_noisy = match_layers(_state(x), _state(noisy))
    both = combine_neighbours([(pm_same, "source"), (pm_noisy, "source")], 4)
    np.testing.assert_allclose(
        both, 0.5 * (pm_same.per_unit("source") + pm_noisy.per_unit("source")), atol=1e-9
    )
    assert np.all(both < 1.0) and np.all(both > pm_noisy.per_unit("source"))


def test_state_sampling_is_seeded_and_without_replacement_when_possible():
    pool = np.arange(100, dtype=np.float32)[:, None]
    a, rep_a = sample_states(pool, 60, seed=3)
    b, _ = sample_states(pool, 60, seed=3)
    np.testing.assert_array_equal(a, b)
    assert not rep_a and np.unique(a).size == 60
    c, rep_c = sample_states(pool, 150, seed=3)
    assert rep_c and c.shape == (150, 1)
