"""Edges of the roadmap as EKF steps along the nominal trajectory (paper Alg. 1).

An edge from node p to node q is driven as "turn at the node, then straight":

* step 0 turns in place by ``turn_charge`` onto the edge heading
  θ = atan2(q - p). Charging every node turn at the same angle (default π, the
  worst case) is what keeps a transfer a property of its edge alone: with
  turn noise that grows with |T|, the real turn depends on the previous edge,
  and a fixed worst-case charge makes the prediction conservative for every
  arrival heading (with equal down- and cross-range floors, see ControlNoise);
* steps 1..n drive straight in ``n = ceil(|q - p| / step_length)`` equal
  steps, the last ending exactly on q.

After every step the robot takes the maximum-likelihood reading of every
visible beacon (information M at the step's end pose).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.motion_model import linearize_motion, wrap_angle
from ..core.composition import tree_reduce
from ..core.star_product import star, step_layer
from ..core.validation import finite_array, positive
from .world import World


@dataclass(frozen=True)
class EdgeSteps:
    """The EKF steps of E edges, stored edge after edge (``T = lengths.sum()``).

    Attributes
    ----------
    lengths : ndarray of int, shape (E,)
        Steps per edge (turn + straight steps).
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


def straight_step_counts(lengths_m: np.ndarray, step_length: float) -> np.ndarray:
    """Straight steps per edge: ceil(length / step_length), at least 1. Shape (E,)."""
    return np.maximum(1, np.ceil(np.asarray(lengths_m) / step_length - 1e-9)).astype(np.int64)


def discretise_edges(world: World, starts, ends, step_length: float, turn_charge: float) -> EdgeSteps:
    """EKF steps of the straight edges ``starts[e] → ends[e]``.

    Parameters
    ----------
    world : World
    starts, ends : array_like, shape (E, 2)
        Edge end points (m).
    step_length : float
        Longest straight step (m).
    turn_charge : float
        Turn charged at the start of every edge (rad).

    Returns
    -------
    EdgeSteps
    """
    starts = finite_array("starts", starts, trailing_shape=(2,)).reshape(-1, 2)
    ends = finite_array("ends", ends, trailing_shape=(2,)).reshape(-1, 2)
    positive("step_length", step_length)
    finite_array("turn_charge", turn_charge)
    delta = ends - starts
    length = np.hypot(delta[:, 0], delta[:, 1])
    heading = np.arctan2(delta[:, 1], delta[:, 0])
    straight = straight_step_counts(length, step_length)
    lengths = straight + 1
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    edge = np.repeat(np.arange(len(starts)), lengths)
    k = np.arange(offsets[-1]) - offsets[edge]            # 0 = turn, 1..n = straight
    n = straight[edge]
    fraction_before = np.maximum(k - 1, 0) / n
    fraction_after = k / n
    theta = heading[edge]
    turn = k == 0
    states_before = np.column_stack([
        starts[edge] + fraction_before[:, None] * delta[edge],
        np.where(turn, wrap_angle(theta - turn_charge), theta),
    ])
    states_after = np.column_stack([starts[edge] + fraction_after[:, None] * delta[edge], theta])
    controls = np.column_stack([
        np.where(turn, 0.0, length[edge] / n),
        np.zeros(len(edge)),
        np.where(turn, turn_charge, 0.0),
    ])
    _, G, R = linearize_motion(states_before, controls, world.noise)
    visible = world.visible(states_after)
    M = world.information(states_after, visible)
    return EdgeSteps(lengths, offsets, states_before, controls, states_after, G, R, M, visible)


def discretise_edge_pairs(world: World, a, b, step_length: float, turn_charge: float) -> EdgeSteps:
    """EKF steps of both directions of undirected edges: ``a[p] → b[p]`` then ``b[p] → a[p]``.

    The two directions pass through the same n + 1 points, so beacon visibility
    and information (the expensive part: line of sight through the grid) are
    computed once per point and shared, and both directions see bit-identical
    positions.

    Parameters
    ----------
    world : World
    a, b : array_like, shape (P, 2)
    step_length, turn_charge : float

    Returns
    -------
    EdgeSteps
        2P edges: the P forward edges first, then the P reverse edges.
    """
    a = finite_array("a", a, trailing_shape=(2,)).reshape(-1, 2)
    b = finite_array("b", b, trailing_shape=(2,)).reshape(-1, 2)
    positive("step_length", step_length)
    finite_array("turn_charge", turn_charge)
    pairs = len(a)
    delta = b - a
    length = np.hypot(delta[:, 0], delta[:, 1])
    straight = straight_step_counts(length, step_length)
    # Shared points: fraction k / n of the way from a to b, k = 0..n.
    point_offsets = np.concatenate([[0], np.cumsum(straight + 1)])
    point_pair = np.repeat(np.arange(pairs), straight + 1)
    point_k = np.arange(point_offsets[-1]) - point_offsets[point_pair]
    points = a[point_pair] + (point_k / straight[point_pair])[:, None] * delta[point_pair]
    visible_at = world.visible(points)
    information_at = world.information(np.column_stack([points, np.zeros(len(points))]), visible_at)

    # Directed edges: forward (a→b) then reverse (b→a).
    lengths = np.concatenate([straight, straight]) + 1
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    edge = np.repeat(np.arange(2 * pairs), lengths)
    pair = edge % pairs
    reverse = edge >= pairs
    s = np.arange(offsets[-1]) - offsets[edge]              # 0 = turn, 1..n = straight
    n = straight[pair]
    turn = s == 0
    # Point index (k) reached after the step and the one left before it.
    k_after = np.where(reverse, n - s, s)
    k_before = np.where(turn, k_after, np.where(reverse, k_after + 1, k_after - 1))
    heading_forward = np.arctan2(delta[:, 1], delta[:, 0])
    heading_reverse = np.arctan2(-delta[:, 1], -delta[:, 0])
    theta = np.where(reverse, heading_reverse[pair], heading_forward[pair])
    after_index = point_offsets[pair] + k_after
    before_index = point_offsets[pair] + k_before
    states_before = np.column_stack([points[before_index],
                                     np.where(turn, wrap_angle(theta - turn_charge), theta)])
    states_after = np.column_stack([points[after_index], theta])
    controls = np.column_stack([np.where(turn, 0.0, length[pair] / n), np.zeros(len(edge)),
                                np.where(turn, turn_charge, 0.0)])
    _, G, R = linearize_motion(states_before, controls, world.noise)
    return EdgeSteps(lengths, offsets, states_before, controls, states_after, G, R,
                     information_at[after_index], visible_at[after_index])


#: Fewest matrices per batched star product / step layer. Below 16 matrices the star
#: product's 3 × 3 inverse switches from the adjugate formula to LAPACK, which
#: rounds differently; keeping every batch at least this large makes an edge's
#: transfer independent of which other edges it is computed with.
MIN_BATCH = 16
#: Padded steps per vectorised batch of :func:`edge_transfers` (memory bound).
CHUNK_STEPS = 200_000


def edge_transfers(steps: EdgeSteps, *, chunk_steps: int = CHUNK_STEPS) -> np.ndarray:
    """Scattering transfer of every edge. Shape (E, 6, 6).

    Bit-reproducible per edge: the transfer of an edge depends only on its
    own steps (G, R, M), not on the other edges of ``steps`` nor on their
    number. Edges are composed as balanced trees of star products
    (:func:`~brm_ros.core.composition.tree_reduce`), batched by length; a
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
    begin = 0
    while begin < E:
        end = begin + 1
        while end < E and (end + 1 - begin) * int(lengths[order[end]]) <= chunk_steps:
            end += 1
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


def concatenate_steps(parts: list[EdgeSteps]) -> EdgeSteps:
    """Join the steps of several edge batches (edge order preserved)."""
    lengths = np.concatenate([p.lengths for p in parts])
    return EdgeSteps(
        lengths, np.concatenate([[0], np.cumsum(lengths)]),
        *(np.concatenate([getattr(p, name) for p in parts])
          for name in ("states_before", "controls", "states_after", "G", "R", "M", "visible")))
