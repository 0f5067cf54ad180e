"""Subnetworks: connected components of the |R| >= tau graph, self = the largest, and the display order.

Tie rule for the largest block (stated because the authors' unstable argsort left it undefined): blocks are
ranked by size, descending, and equal sizes by their lowest alive-unit index, ascending. Label 1 is self.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, reverse_cuthill_mckee

SELF_LABEL = 1


def affinity(coact: np.ndarray) -> np.ndarray:
    """|R| symmetrised, clipped to [0, 1], diagonal zeroed: the graph's weighted adjacency."""
    a = np.abs(coact)
    a = np.clip(0.5 * (a + a.T), 0.0, 1.0)
    np.fill_diagonal(a, 0.0)
    return a


def block_labels(coact: np.ndarray, tau: float) -> np.ndarray:
    """Label each alive unit by its block's size rank (1 = largest) in the |R| >= tau graph."""
    n = coact.shape[0]
    if n < 3:
        # the authors' special case: fewer than three alive units form one block
        return np.ones(n, dtype=np.int64)
    graph = csr_matrix(affinity(coact) >= tau)
    n_comp, comp = connected_components(graph, directed=False)
    sizes = np.bincount(comp, minlength=n_comp)
    first_unit = np.full(n_comp, n, dtype=np.int64)
    np.minimum.at(first_unit, comp, np.arange(n))
    rank = np.lexsort((first_unit, -sizes))  # primary key last: size descending, then lowest unit index
    labels_of_comp = np.empty(n_comp, dtype=np.int64)
    labels_of_comp[rank] = np.arange(1, n_comp + 1)
    return labels_of_comp[comp]


def self_mask(labels: np.ndarray) -> np.ndarray:
    """True for units of the self subnetwork (label 1); the task subnetwork is every other unit."""
    return labels == SELF_LABEL


def block_sizes(labels: np.ndarray) -> np.ndarray:
    """Sizes of blocks 1..K, in label order (so descending)."""
    return np.bincount(labels, minlength=int(labels.max(initial=0)) + 1)[1:]


def display_order(coact: np.ndarray, labels: np.ndarray, tau: float) -> np.ndarray:
    """Alive-unit order for display: blocks by label, reverse Cuthill-McKee inside every block larger than 2."""
    graph = affinity(coact) >= tau
    order: list[np.ndarray] = []
    for lab in range(1, int(labels.max(initial=0)) + 1):
        members = np.flatnonzero(labels == lab)
        if members.size > 2:
            sub = csr_matrix(graph[np.ix_(members, members)])
            members = members[reverse_cuthill_mckee(sub, symmetric_mode=True)]
        order.append(members)
    return np.concatenate(order) if order else np.zeros(0, dtype=np.int64)
