"""What the roadmap keeps of its edges' EKF steps: their geometry, from which the steps are recomputed.

A roadmap of 8,000 nodes on a 200 m site has ~90,000 directed edges and
~1.2 M EKF steps; storing every step's G, R, M (72 B each), states and
control (24 B each) and beacon-visibility row (one byte per beacon) costs
~0.5 GB, while the searches only ever read the edges' transfers. So the
roadmap keeps, per directed edge, the end points of its undirected pair (in
the orientation the steps were computed in), whether the edge drives the pair
backwards, and its step count (~41 B per edge), and recomputes the steps of
the edges that a trace, a companion bound, the collision bound or an
incremental update asks for.

Recomputation is exact: :func:`~brm_ros.planning.edges.discretise_edge_pairs`
computes every step from its own pair's end points only (the points k / n of
the way, the motion linearisation, line of sight per point and beacon, the
information summed over the visible beacons in beacon order), so the steps of
an edge are the same bits whichever other edges they are computed with; the
transfers of :func:`~brm_ros.planning.edges.edge_transfers` do not depend on
the batch either.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from brm_ros.core.validation import finite_array, positive
from brm_ros.planning.roadmap.edges import (EdgeSteps, _along, discretise_edge_pairs, edge_transfers,
                                            select_edges, straight_step_counts)
from brm_ros.planning.world.planning_world import PlanningWorld

#: Steps per chunk of :meth:`EdgeGeometry.transfers`: the steps, their layers and the star-product tree of a
#: chunk take ~2 KB per step (~64 MB), instead of all the roadmap's steps at once.
BUILD_CHUNK_STEPS = 32_768
#: Per-step arrays of :class:`~brm_ros.planning.edges.EdgeSteps`.
STEP_FIELDS = ("states_before", "controls", "states_after", "G", "R", "M", "visible")


@dataclass(frozen=True)
class EdgeGeometry:
    """Directed straight edges as the inputs of their EKF steps. ``E`` edges.

    Attributes
    ----------
    a, b : ndarray, shape (E, 2)
        End points (m) of each edge's undirected pair, in the orientation its
        steps are computed in (:func:`~brm_ros.planning.edges.discretise_edge_pairs`).
    reverse : ndarray of bool, shape (E,)
        The edge drives b → a (else a → b).
    lengths : ndarray of int, shape (E,)
        EKF steps per edge.
    offsets : ndarray of int, shape (E + 1,)
        Edge e's steps are ``offsets[e]:offsets[e + 1]`` of the flat step order.
    step_length : float
        Longest straight step (m).
    """

    a: np.ndarray
    b: np.ndarray
    reverse: np.ndarray
    lengths: np.ndarray
    offsets: np.ndarray
    step_length: float

    @classmethod
    def of_pairs(cls, a, b, step_length: float) -> "EdgeGeometry":
        """Both directions of the pairs ``a[p] – b[p]``: the P forward edges, then the P reverse ones.

        Parameters
        ----------
        a, b : array_like, shape (P, 2)
        step_length : float
        """
        a = finite_array("a", a, trailing_shape=(2,)).reshape(-1, 2)
        b = finite_array("b", b, trailing_shape=(2,)).reshape(-1, 2)
        positive("step_length", step_length)
        delta = b - a
        straight = straight_step_counts(np.hypot(delta[:, 0], delta[:, 1]), step_length)
        lengths = np.concatenate([straight, straight]).astype(np.int64)
        return cls(np.concatenate([a, a]), np.concatenate([b, b]),
                   np.concatenate([np.zeros(len(a), bool), np.ones(len(a), bool)]), lengths,
                   _offsets(lengths), float(step_length))

    @classmethod
    def empty(cls, step_length: float) -> "EdgeGeometry":
        return cls.of_pairs(np.empty((0, 2)), np.empty((0, 2)), step_length)

    @property
    def edge_count(self) -> int:
        return int(len(self.lengths))

    @property
    def step_count(self) -> int:
        return int(self.offsets[-1])

    def edge(self, index: int) -> slice:
        """Slice of edge ``index``'s steps in the flat step order."""
        return slice(int(self.offsets[index]), int(self.offsets[index + 1]))

    def select(self, order) -> "EdgeGeometry":
        """The edges ``order[0], order[1], ...`` (a reordering or subset)."""
        order = np.asarray(order, dtype=np.int64).reshape(-1)
        lengths = self.lengths[order]
        return EdgeGeometry(self.a[order], self.b[order], self.reverse[order], lengths, _offsets(lengths),
                            self.step_length)

    def concatenate(self, other: "EdgeGeometry") -> "EdgeGeometry":
        """These edges, then those of ``other``."""
        lengths = np.concatenate([self.lengths, other.lengths])
        return EdgeGeometry(np.concatenate([self.a, other.a]), np.concatenate([self.b, other.b]),
                            np.concatenate([self.reverse, other.reverse]), lengths, _offsets(lengths),
                            self.step_length)

    def nbytes(self) -> int:
        """Bytes kept."""
        return sum(int(x.nbytes) for x in (self.a, self.b, self.reverse, self.lengths, self.offsets))

    def points_after(self, edges) -> np.ndarray:
        """Mean positions after every step of ``edges`` (edge after edge), without sensing. Shape (T, 2).

        The same bits as ``steps(world, edges).states_after[:, :2]`` (the same
        formula on the same end points), for filters that need only the geometry.
        """
        edges = np.asarray(edges, dtype=np.int64).reshape(-1)
        a, b, n = self.a[edges], self.b[edges], self.lengths[edges]
        edge = np.repeat(np.arange(len(edges)), n)
        s = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n) + 1          # step 1..n
        k = np.where(self.reverse[edges][edge], n[edge] - s, s)
        return _along(a[edge], b[edge], (b - a)[edge], k, n[edge])

    def steps(self, world: PlanningWorld, edges=None) -> EdgeSteps:
        """The EKF steps of ``edges`` (all by default), in that order, computed on ``world``.

        Both directions of a pair asked for together share one line-of-sight
        evaluation of their common points.
        """
        edges = np.arange(self.edge_count) if edges is None else np.asarray(edges, np.int64).reshape(-1)
        pair_of, pair_edge = _unique_pairs(self.a[edges], self.b[edges])
        count = len(pair_edge)
        steps = discretise_edge_pairs(world, self.a[edges][pair_edge], self.b[edges][pair_edge], self.step_length)
        return select_edges(steps, pair_of + count * self.reverse[edges])

    def transfers(self, world: PlanningWorld, edges=None, *, chunk_steps: int = BUILD_CHUNK_STEPS,
                  progress=None) -> np.ndarray:
        """Transfer of every edge of ``edges`` (all by default), computed chunk by chunk. Shape (E, 6, 6).

        The steps of about ``chunk_steps`` steps at a time are computed and
        dropped, so the build never holds all of them. The same bits as
        ``edge_transfers(self.steps(world, edges))``.
        ``progress(fraction)`` is called after each chunk.
        """
        edges = np.arange(self.edge_count) if edges is None else np.asarray(edges, np.int64).reshape(-1)
        out = np.empty((len(edges), 6, 6))
        if not len(edges):
            return out
        pair_of, pair_edge = _unique_pairs(self.a[edges], self.b[edges])
        # Chunks of consecutive pairs of about chunk_steps steps (both directions count).
        pair_steps = 2 * self.lengths[edges][pair_edge]
        chunk = np.cumsum(pair_steps) // max(int(chunk_steps), 1)
        bounds = np.flatnonzero(np.concatenate([[True], chunk[1:] != chunk[:-1], [True]]))
        order = np.argsort(pair_of, kind="stable")
        sorted_pairs = pair_of[order]
        for first, last in zip(bounds[:-1], bounds[1:]):
            lo, hi = np.searchsorted(sorted_pairs, [first, last])
            members = order[lo:hi]                                   # positions in ``edges``
            chosen = pair_edge[first:last]
            steps = discretise_edge_pairs(world, self.a[edges][chosen], self.b[edges][chosen], self.step_length)
            local = (pair_of[members] - first) + (last - first) * self.reverse[edges][members]
            if len(local) == len(steps.lengths) and _is_permutation(local):
                # Both directions of every pair asked for (a full build): no copy of the steps.
                out[members] = edge_transfers(steps)[local]
            else:
                out[members] = edge_transfers(select_edges(steps, local))
            if progress is not None:
                progress(float(hi) / len(edges))
        return out


class StepView:
    """The EKF steps of a roadmap's edges, recomputed on demand from their :class:`EdgeGeometry`.

    ``select(edges)`` computes the steps of a few edges (a trace, the
    collision bound); the per-step attributes (``G``, ``R``, ``M``,
    ``states_before``, ``controls``, ``states_after``, ``visible``) compute
    the steps of every edge on first use and keep them (the sequential-EKF
    baseline ``brm-ekf``, tests): that is the memory the roadmap otherwise
    does not hold.

    Parameters
    ----------
    geometry : EdgeGeometry
    world : PlanningWorld
    """

    def __init__(self, geometry: EdgeGeometry, world: PlanningWorld) -> None:
        self.geometry = geometry
        self.world = world
        self._all: Optional[EdgeSteps] = None

    @property
    def lengths(self) -> np.ndarray:
        return self.geometry.lengths

    @property
    def offsets(self) -> np.ndarray:
        return self.geometry.offsets

    def edge(self, index: int) -> slice:
        return self.geometry.edge(index)

    def select(self, edges) -> EdgeSteps:
        """The steps of ``edges``, in that order (kept ones if all were computed, else computed now)."""
        if self._all is not None:
            return select_edges(self._all, edges)
        return self.geometry.steps(self.world, edges)

    def materialise(self) -> EdgeSteps:
        """The steps of every edge (computed once, then kept)."""
        if self._all is None:
            self._all = self.geometry.steps(self.world)
        return self._all

    def __getattr__(self, name: str):
        if name in STEP_FIELDS:
            return getattr(self.materialise(), name)
        raise AttributeError(name)


def _unique_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs with the same end points (bit for bit) numbered once, in order of first appearance.

    Returns ``pair_of`` (E,): the pair of each edge, and ``first`` (P,): an edge of each pair.
    """
    if not len(a):
        return np.empty(0, np.int64), np.empty(0, np.int64)
    keys = np.ascontiguousarray(np.column_stack([a, b])).view(np.dtype((np.void, 32))).reshape(-1)
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    rank = np.empty(len(first), np.int64)
    by_appearance = np.argsort(first, kind="stable")
    rank[by_appearance] = np.arange(len(first))
    return rank[inverse.reshape(-1)], first[by_appearance]


def _is_permutation(index: np.ndarray) -> bool:
    """``index`` holds each of 0 .. len(index) - 1 once."""
    seen = np.zeros(len(index), dtype=bool)
    seen[index] = True
    return bool(seen.all())


def _offsets(lengths: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


__all__ = ["EdgeGeometry", "STEP_FIELDS", "StepView"]
