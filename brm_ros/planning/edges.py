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
from ..core.star_product import edge_scattering_ragged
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


def edge_transfers(steps: EdgeSteps) -> np.ndarray:
    """Scattering transfer of every edge. Shape (E, 6, 6)."""
    if len(steps.lengths) == 0:
        return np.empty((0, 6, 6))
    return edge_scattering_ragged(steps.G, steps.R, steps.M, steps.lengths)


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
