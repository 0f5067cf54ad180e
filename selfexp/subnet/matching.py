"""Neuron families by Hungarian matching between checkpoints, and their persistence scores."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from selfexp.subnet.activations import LayerState, cross_cosine

# denominator guard of the connectivity cosine in the authors' notebooks
CONN_EPS = 1e-8


@dataclass
class PairMatch:
    """Families between a source and a target layer: alive-unit positions and per-family scores."""

    rows: np.ndarray  # matched positions among the source's alive units
    cols: np.ndarray  # their partners among the target's alive units
    act_sim: np.ndarray  # |cos| of the matched activation traces
    conn_sim: np.ndarray  # |cos| of the matched rows of the family-restricted co-activation matrices
    n_source: int
    n_target: int

    @property
    def persistence(self) -> np.ndarray:
        """Per-family persistence, the mean of activation and connectivity similarity."""
        return 0.5 * (self.act_sim + self.conn_sim)

    def per_unit(self, side: str, values: np.ndarray | None = None) -> np.ndarray:
        """Scores laid out over one side's alive units (`source` or `target`), NaN where unmatched."""
        n, idx = (self.n_source, self.rows) if side == "source" else (self.n_target, self.cols)
        out = np.full(n, np.nan)
        out[idx] = self.persistence if values is None else values
        return out


def hungarian(sim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one assignment maximising the summed signed similarity (rectangular allowed)."""
    rows, cols = linear_sum_assignment(-sim)
    return rows, cols


def connectivity_similarity(
    coact_a: np.ndarray, coact_b: np.ndarray, rows: np.ndarray, cols: np.ndarray
) -> np.ndarray:
    """|cos| between each family's row of R^A[I, I] and of R^B[pi(I), pi(I)], diagonals zeroed."""
    ra = coact_a[np.ix_(rows, rows)].copy()
    rb = coact_b[np.ix_(cols, cols)].copy()
    np.fill_diagonal(ra, 0.0)
    np.fill_diagonal(rb, 0.0)
    num = np.einsum("ij,ij->i", ra, rb)
    den = np.linalg.norm(ra, axis=1) * np.linalg.norm(rb, axis=1) + CONN_EPS
    return np.abs(np.clip(num / den, -1.0, 1.0))


def match_layers(source: LayerState, target: LayerState) -> PairMatch:
    """Match the alive units of two checkpoints' layer and score every family's persistence."""
    sim = cross_cosine(source, target)
    rows, cols = hungarian(sim)
    return PairMatch(
        rows=rows,
        cols=cols,
        act_sim=np.abs(sim[rows, cols]),
        conn_sim=connectivity_similarity(source.coact, target.coact, rows, cols),
        n_source=source.n_alive,
        n_target=target.n_alive,
    )


def combine_neighbours(scores: Sequence[tuple[PairMatch, str]], n_units: int) -> np.ndarray:
    """A checkpoint's per-unit persistence over several pairings: mean act and mean conn where matched."""
    act = np.zeros(n_units)
    conn = np.zeros(n_units)
    count = np.zeros(n_units)
    for pair, side in scores:
        a = pair.per_unit(side, pair.act_sim)
        c = pair.per_unit(side, pair.conn_sim)
        hit = ~np.isnan(a)
        act[hit] += a[hit]
        conn[hit] += c[hit]
        count[hit] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, 0.5 * (act / count + conn / count), np.nan)


def percent_change(persistence: np.ndarray) -> np.ndarray:
    """Per-family percent change, 100 (1 - p)."""
    return 100.0 * (1.0 - persistence)
