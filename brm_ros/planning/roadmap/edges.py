"""Edges of the roadmap as EKF steps along the nominal trajectory (paper Alg. 1).

An edge from node p to node q is the straight drive of "turn at the node, then
drive straight": ``n = ceil(|q - p| / step_length)`` equal steps along the
edge heading θ = atan2(q - p), the last ending exactly on q. After every step
the robot takes the maximum-likelihood reading of every visible beacon
(information M at the step's end pose): ``step_length`` is the distance driven
between two UWB sweeps.

The turn at p onto θ is not part of the edge: it depends on the heading the
robot arrives with, so the searches apply it from each label's arrival heading
(:mod:`brm_ros.planning.roadmap.turns`), and one transfer per edge serves every
arrival.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from brm_ros.core.motion_model import linearize_motion
from brm_ros.core.composition import tree_reduce
from brm_ros.core.star_product import star, step_layer
from brm_ros.core.validation import finite_array, positive
from brm_ros.planning.world.planning_world import PlanningWorld


@dataclass(frozen=True)
class EdgeSteps:
    """The EKF steps of E edges, stored edge after edge (``T = lengths.sum()``).

    Attributes
    ----------
    lengths : ndarray of int, shape (E,)
        Steps per edge.
    offsets : ndarray of int, shape (E + 1,)
        Edge e's steps are ``offsets[e]:offsets[e + 1]``.
    states_before, controls, states_after : ndarray, shape (T, 3)
        Mean pose before the step, control (D, C, T), mean pose after.
    G, R, M : ndarray, shape (T, 3, 3)
        Motion Jacobian, process noise, and measurement information after the step.
    visible : ndarray of bool, shape (T, B)
        Beacons read after the step.
    """

    lengths: np.ndarray
    offsets: np.ndarray
    states_before: np.ndarray
    controls: np.ndarray
    states_after: np.ndarray
    G: np.ndarray
    R: np.ndarray
    M: np.ndarray
    visible: np.ndarray

    def edge(self, index: int) -> slice:
        """Slice of edge ``index``'s steps in the flat arrays."""
        return slice(int(self.offsets[index]), int(self.offsets[index + 1]))

    def select(self, edges) -> "EdgeSteps":
        """The steps of ``edges``, in that order (:func:`select_edges`)."""
        return select_edges(self, edges)


def straight_step_counts(lengths_m: np.ndarray, step_length: float) -> np.ndarray:
    """Straight steps per edge: ceil(length / step_length), at least 1. Shape (E,)."""
    return np.maximum(1, np.ceil(np.asarray(lengths_m) / step_length - 1e-9)).astype(np.int64)


def discretise_edges(world: PlanningWorld, starts, ends, step_length: float) -> EdgeSteps:
    """EKF steps of the straight edges ``starts[e] → ends[e]``.

    Parameters
    ----------
    world : PlanningWorld
    starts, ends : array_like, shape (E, 2)
        Edge end points (m).
    step_length : float
        Longest straight step (m).

    Returns
    -------
    EdgeSteps
    """
    starts = finite_array("starts", starts, trailing_shape=(2,)).reshape(-1, 2)
    ends = finite_array("ends", ends, trailing_shape=(2,)).reshape(-1, 2)
    positive("step_length", step_length)
    delta = ends - starts
    length = np.hypot(delta[:, 0], delta[:, 1])
    heading = np.arctan2(delta[:, 1], delta[:, 0])
    lengths = straight_step_counts(length, step_length)
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    edge = np.repeat(np.arange(len(starts)), lengths)
    k = np.arange(offsets[-1]) - offsets[edge] + 1          # 1..n: the point reached
    n = lengths[edge]
    theta = heading[edge]
    before = _along(starts[edge], ends[edge], delta[edge], k - 1, n)
    after = _along(starts[edge], ends[edge], delta[edge], k, n)
    states_before = np.column_stack([before, theta])
    states_after = np.column_stack([after, theta])
    controls = np.column_stack([length[edge] / n, np.zeros(len(edge)), np.zeros(len(edge))])
    _, G, R = linearize_motion(states_before, controls, world.noise)
    visible = world.visible(states_after)
    M = world.information(states_after, visible)
    return EdgeSteps(lengths, offsets, states_before, controls, states_after, G, R, M, visible)


def _along(start: np.ndarray, end: np.ndarray, delta: np.ndarray, k: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Point k / n of the way from ``start`` to ``end``; exactly ``end`` at k = n. Shape (T, 2)."""
    point = start + (k / n)[:, None] * delta
    return np.where((k == n)[:, None], end, point)


def discretise_edge_pairs(world: PlanningWorld, a, b, step_length: float) -> EdgeSteps:
    """EKF steps of both directions of undirected edges: ``a[p] → b[p]`` then ``b[p] → a[p]``.

    The two directions pass through the same n + 1 points, so beacon visibility
    and information (the expensive part: line of sight through the grid) are
    computed once per point and shared, and both directions see bit-identical
    positions.

    Parameters
    ----------
    world : PlanningWorld
    a, b : array_like, shape (P, 2)
    step_length : float

    Returns
    -------
    EdgeSteps
        2P edges: the P forward edges first, then the P reverse edges.
    """
    a = finite_array("a", a, trailing_shape=(2,)).reshape(-1, 2)
    b = finite_array("b", b, trailing_shape=(2,)).reshape(-1, 2)
    positive("step_length", step_length)
    pairs = len(a)
    delta = b - a
    length = np.hypot(delta[:, 0], delta[:, 1])
    straight = straight_step_counts(length, step_length)
    # Shared points: fraction k / n of the way from a to b, k = 0..n (k = n is b exactly).
    point_offsets = np.concatenate([[0], np.cumsum(straight + 1)])
    point_pair = np.repeat(np.arange(pairs), straight + 1)
    point_k = np.arange(point_offsets[-1]) - point_offsets[point_pair]
    points = _along(a[point_pair], b[point_pair], delta[point_pair], point_k, straight[point_pair])
    visible_at = world.visible(points)
    information_at = world.information(np.column_stack([points, np.zeros(len(points))]), visible_at)

    # Directed edges: forward (a→b) then reverse (b→a).
    lengths = np.concatenate([straight, straight])
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    edge = np.repeat(np.arange(2 * pairs), lengths)
    pair = edge % pairs
    reverse = edge >= pairs
    s = np.arange(offsets[-1]) - offsets[edge] + 1          # step 1..n
    n = straight[pair]
    # Point index (k) reached after the step and the one left before it.
    k_after = np.where(reverse, n - s, s)
    k_before = np.where(reverse, k_after + 1, k_after - 1)
    heading_forward = np.arctan2(delta[:, 1], delta[:, 0])
    heading_reverse = np.arctan2(-delta[:, 1], -delta[:, 0])
    theta = np.where(reverse, heading_reverse[pair], heading_forward[pair])
    after_index = point_offsets[pair] + k_after
    before_index = point_offsets[pair] + k_before
    states_before = np.column_stack([points[before_index], theta])
    states_after = np.column_stack([points[after_index], theta])
    controls = np.column_stack([length[pair] / n, np.zeros(len(edge)), np.zeros(len(edge))])
    # G and R depend on the heading and the control only, which are the same for every step of an
    # edge: linearise once per edge (its first step) and repeat — the same bits as per step, 1/n the work.
    first = offsets[:-1]
    _, G_edge, R_edge = linearize_motion(states_before[first], controls[first], world.noise)
    G, R = np.repeat(G_edge, lengths, axis=0), np.repeat(R_edge, lengths, axis=0)
    return EdgeSteps(lengths, offsets, states_before, controls, states_after, G, R,
                     information_at[after_index], visible_at[after_index])


#: Fewest matrices per batched star product / step layer. Below 16 matrices the star
#: product's 3 × 3 inverse switches from the adjugate formula to LAPACK, which
#: rounds differently; keeping every batch at least this large makes an edge's
#: transfer independent of which other edges it is computed with.
MIN_BATCH = 16
#: Padded steps per vectorised batch of :func:`edge_transfers` (memory bound).
CHUNK_STEPS = 200_000
#: Most identity padding per batch of :func:`edge_transfers`, as a fraction of its real steps: edges of
#: 1 to 60 steps padded to the longest would compose ~2-4 times the star products they need.
PAD_FRACTION = 0.25


def edge_transfers(steps: EdgeSteps, *, chunk_steps: int = CHUNK_STEPS) -> np.ndarray:
    """Scattering transfer of every edge. Shape (E, 6, 6).

    Bit-reproducible per edge: the transfer of an edge depends only on its
    own steps (G, R, M), not on the other edges of ``steps`` nor on their
    number. Edges are composed as balanced trees of star products
    (:func:`~brm_ros.core.composition.tree_reduce`), batched by length (edges
    sorted by step count, at most :data:`PAD_FRACTION` padding per batch); a
    shorter edge is padded at its end with identity layers, which the star
    product passes through exactly (S ⋆ I = S bit for bit: every product with
    the identity's 0 and 1 entries is exact), so the padded tree equals the
    unpadded one. Every batch holds at least :data:`MIN_BATCH` matrices (dummy
    identity edges are added to small batches), so every 3 × 3 inverse uses
    the same (adjugate) formula. This is what lets an incremental roadmap
    update recompute a few transfers and still match a full build exactly.
    """
    E = len(steps.lengths)
    if E == 0:
        return np.empty((0, 6, 6))
    layers = _step_layers(steps.G, steps.R, steps.M)
    identity = np.eye(layers.shape[-1])
    lengths = np.asarray(steps.lengths, dtype=np.int64)
    starts = np.asarray(steps.offsets[:-1], dtype=np.int64)
    out = np.empty((E, 6, 6))
    order = np.argsort(lengths, kind="stable")
    sorted_lengths = lengths[order]
    real = np.concatenate([[0], np.cumsum(sorted_lengths)])   # real steps of sorted edges [0, i)
    begin = 0
    while begin < E:
        end = _batch_end(sorted_lengths, real, begin, chunk_steps)
        chunk = order[begin:end]
        longest = int(lengths[chunk[-1]])
        index = starts[chunk][:, None] + np.arange(longest)
        valid = np.arange(longest) < lengths[chunk][:, None]
        block = np.where(valid[..., None, None], layers[np.minimum(index, len(layers) - 1)], identity)
        if len(chunk) < MIN_BATCH:
            pad = np.broadcast_to(identity, (MIN_BATCH - len(chunk), longest) + identity.shape)
            block = np.concatenate([block, pad])
        out[chunk] = tree_reduce(block, star)[:len(chunk)]
        begin = end
    return out


def _batch_end(sorted_lengths: np.ndarray, real: np.ndarray, begin: int, chunk_steps: int) -> int:
    """End of the batch of length-sorted edges starting at ``begin``.

    A batch grows while its padded steps (count × longest) stay within
    ``chunk_steps`` (memory) and within :data:`PAD_FRACTION` over its real steps
    (time: an identity layer costs a star product like a real one), but it
    takes at least :data:`MIN_BATCH` edges where there are (fewer would be
    padded with dummy edges anyway). The batching does not change any bits.
    """
    candidate = np.arange(begin + 1, len(sorted_lengths))       # the edge that would join the batch
    count = candidate + 1 - begin
    padded = count * sorted_lengths[candidate]
    stop = (padded > chunk_steps) | ((count > MIN_BATCH)
                                     & (padded > (1.0 + PAD_FRACTION) * (real[candidate + 1] - real[begin])))
    first = int(np.argmax(stop)) if stop.any() else len(candidate)
    return begin + 1 + first


def _step_layers(G: np.ndarray, R: np.ndarray, M: np.ndarray) -> np.ndarray:
    """:func:`step_layer` of every step, in batches of at least :data:`MIN_BATCH` steps."""
    count = len(G)
    if count >= MIN_BATCH:
        return step_layer(G, R, M)
    pad = MIN_BATCH - count
    eye, zero = np.broadcast_to(np.eye(3), (pad, 3, 3)), np.zeros((pad, 3, 3))
    return step_layer(np.concatenate([G, eye]), np.concatenate([R, zero]), np.concatenate([M, zero]))[:count]


def select_edges(steps: EdgeSteps, order: np.ndarray) -> EdgeSteps:
    """The steps of edges ``order[0], order[1], ...`` (a reordering or subset)."""
    order = np.asarray(order, dtype=np.int64)
    lengths = steps.lengths[order]
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    edge = np.repeat(np.arange(len(order)), lengths)
    index = steps.offsets[order][edge] + (np.arange(offsets[-1]) - offsets[edge])
    return EdgeSteps(lengths, offsets, *(getattr(steps, name)[index] for name in
                                         ("states_before", "controls", "states_after", "G", "R", "M", "visible")))


def concatenate_steps(a: EdgeSteps, b: EdgeSteps) -> EdgeSteps:
    """The edges of ``a`` then those of ``b`` in one store."""
    lengths = np.concatenate([a.lengths, b.lengths])
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    return EdgeSteps(lengths, offsets, *(np.concatenate([getattr(a, name), getattr(b, name)]) for name in
                                         ("states_before", "controls", "states_after", "G", "R", "M", "visible")))
