"""A planning query on a built roadmap: start and goal attached as two extra nodes.

The roadmap is not modified: the start's out-edges and the goal's in-edges are
computed for this query only (a handful of transfers), so a new start belief
or goal costs almost nothing beyond the search.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.validation import finite_array
from .edges import EdgeSteps, discretise_edges, edge_transfers
from .errors import PlanningError
from .roadmap import BeliefRoadmap
from .turns import propagate_turns, turn_angle


@dataclass
class Query:
    """Roadmap plus start (node id N) and goal (node id N + 1).

    Edge ids below ``roadmap.edge_count`` are roadmap edges; the rest are this
    query's extra edges (start → its k nearest connectable nodes, the goal's k
    nearest connectable nodes → goal).
    """

    roadmap: BeliefRoadmap
    start_pose: np.ndarray          # (3,)
    goal_xy: np.ndarray             # (2,)
    extra_source: np.ndarray        # (X,)
    extra_target: np.ndarray        # (X,)
    extra_length: np.ndarray        # (X,)
    extra_transfers: np.ndarray     # (X, 6, 6)
    extra_steps: EdgeSteps
    extra_heading: np.ndarray       # (X,)
    end_information: np.ndarray     # (2, 3, 3): M of one sweep at the start and at the goal
    end_visible: np.ndarray         # (2, B)
    _out: dict = field(default_factory=dict, repr=False)

    @property
    def start(self) -> int:
        return self.roadmap.node_count

    @property
    def goal(self) -> int:
        return self.roadmap.node_count + 1

    @property
    def node_count(self) -> int:
        return self.roadmap.node_count + 2

    def position(self, node: int) -> np.ndarray:
        """(2,) position of a query node id."""
        if node == self.start:
            return self.start_pose[:2]
        if node == self.goal:
            return self.goal_xy
        return self.roadmap.nodes[node]

    def out_edges(self, node: int) -> tuple[np.ndarray, np.ndarray]:
        """(edge ids (d,), target nodes (d,)) leaving ``node``."""
        cached = self._out.get(node)
        if cached is None:
            roadmap = self.roadmap
            if node < roadmap.node_count:
                ids = np.arange(roadmap.out_start[node], roadmap.out_start[node + 1])
                targets = roadmap.edge_target[ids]
            else:
                ids = np.empty(0, np.int64)
                targets = np.empty(0, np.int64)
            extra = np.flatnonzero(self.extra_source == node)
            if extra.size:
                ids = np.concatenate([ids, roadmap.edge_count + extra])
                targets = np.concatenate([targets, self.extra_target[extra]])
            cached = (ids, targets)
            self._out[node] = cached
        return cached

    def transfers(self, edge_ids: np.ndarray) -> np.ndarray:
        """(d, 6, 6) scattering matrices of the given edges."""
        base = self.roadmap.edge_count
        # One node's out-edges are a run of consecutive ids: a view. (The first and last id spanning
        # edge_ids.size ids is not enough: the out-edges of several nodes can cover a run out of order.)
        if edge_ids.size and edge_ids[0] >= 0 and edge_ids[-1] < base and \
                edge_ids[-1] - edge_ids[0] + 1 == edge_ids.size and np.all(np.diff(edge_ids) == 1):
            return self.roadmap.transfers[edge_ids[0]:edge_ids[-1] + 1]
        out = np.empty((edge_ids.size, 6, 6))
        is_base = edge_ids < base
        out[is_base] = self.roadmap.transfers[edge_ids[is_base]]
        out[~is_base] = self.extra_transfers[edge_ids[~is_base] - base]
        return out

    def edge_lengths(self, edge_ids: np.ndarray) -> np.ndarray:
        """(d,) length (m) of the given edges."""
        edge_ids = np.asarray(edge_ids, np.int64)
        base = self.roadmap.edge_count
        is_base = edge_ids < base
        out = np.empty(edge_ids.shape)
        out[is_base] = self.roadmap.edge_length[edge_ids[is_base]]
        out[~is_base] = self.extra_length[edge_ids[~is_base] - base]
        return out

    def edge_length(self, edge_id: int) -> float:
        base = self.roadmap.edge_count
        return float(self.roadmap.edge_length[edge_id] if edge_id < base else self.extra_length[edge_id - base])

    def edge_steps(self, edge_id: int) -> tuple[EdgeSteps, slice]:
        """The step store holding ``edge_id`` and the slice of its steps."""
        base = self.roadmap.edge_count
        if edge_id < base:
            return self.roadmap.steps, self.roadmap.steps.edge(edge_id)
        return self.extra_steps, self.extra_steps.edge(edge_id - base)

    def headings(self, edge_ids: np.ndarray) -> np.ndarray:
        """(d,) heading (rad) of the given edges."""
        edge_ids = np.asarray(edge_ids, np.int64)
        base = self.roadmap.edge_count
        is_base = edge_ids < base
        out = np.empty(edge_ids.shape)
        out[is_base] = self.roadmap.edge_heading[edge_ids[is_base]]
        out[~is_base] = self.extra_heading[edge_ids[~is_base] - base]
        return out

    def sweep_information(self, nodes: np.ndarray) -> np.ndarray:
        """(d, 3, 3) M of one UWB sweep at each query node (the sweeps of a turn there)."""
        nodes = np.asarray(nodes, np.int64)
        count = self.roadmap.node_count
        out = np.empty(nodes.shape + (3, 3))
        is_base = nodes < count
        out[is_base] = self.roadmap.node_information[nodes[is_base]]
        out[~is_base] = self.end_information[nodes[~is_base] - count]
        return out

    def sweep_visible(self, node: int) -> np.ndarray:
        """(B,) beacons seen from a query node."""
        count = self.roadmap.node_count
        return self.roadmap.node_visible[node] if node < count else self.end_visible[node - count]


def _nearest_connectable(roadmap: BeliefRoadmap, xy: np.ndarray, towards: bool) -> np.ndarray:
    """Up to k roadmap nodes nearest ``xy`` with a free straight segment to/from it."""
    count = roadmap.node_count
    if count == 0:
        return np.empty(0, np.int64)
    k = int(roadmap.params.k)
    ask = min(count, max(4 * k, 32))
    _, candidates = roadmap.tree.query(xy, k=ask)
    candidates = np.atleast_1d(candidates)
    candidates = candidates[candidates < count]
    here = np.broadcast_to(xy, (len(candidates), 2))
    there = roadmap.nodes[candidates]
    free = roadmap.world.segments_free(there, here) if towards else roadmap.world.segments_free(here, there)
    # A node on the very point has no edge heading; its neighbours are connected instead.
    free &= np.any(there != here, axis=1)
    return candidates[free][:k]


def check_position(roadmap: BeliefRoadmap, xy: np.ndarray, which: str) -> None:
    """Raise START_/GOAL_ OUTSIDE_MAP or OCCUPIED for a bad position."""
    world = roadmap.world
    label = which.upper()
    if not bool(world.contains(xy)):
        raise PlanningError(f"{label}_OUTSIDE_MAP",
                            f"{which} ({xy[0]:.3f}, {xy[1]:.3f}) is outside the map")
    if not bool(world.is_free(xy)[0]):
        raise PlanningError(f"{label}_OCCUPIED",
                            f"{which} ({xy[0]:.3f}, {xy[1]:.3f}) is in an obstacle "
                            f"(inflated by the robot radius {world.robot_radius:.2f} m)")


def attach_query(roadmap: BeliefRoadmap, start_pose, goal_xy) -> Query:
    """Attach start and goal to the roadmap for one query.

    Parameters
    ----------
    roadmap : BeliefRoadmap
    start_pose : array_like, shape (3,)
        Start mean pose (x, y, θ).
    goal_xy : array_like, shape (2,) or (3,)
        Goal position (a heading, if given, is ignored: the goal is a position).

    Returns
    -------
    Query

    Raises
    ------
    PlanningError
        START_/GOAL_ OUTSIDE_MAP or OCCUPIED, or NO_VALID_PATH when start or goal
        cannot be connected to anything.
    """
    try:
        start_pose = finite_array("start", start_pose, trailing_shape=(3,)).reshape(3)
        goal_xy = finite_array("goal", np.asarray(goal_xy, float).reshape(-1)[:2], trailing_shape=(2,))
    except ValueError as error:
        raise PlanningError("INVALID_POSE", str(error)) from None
    check_position(roadmap, start_pose[:2], "start")
    check_position(roadmap, goal_xy, "goal")
    n = roadmap.node_count
    start, goal = n, n + 1
    from_start = _nearest_connectable(roadmap, start_pose[:2], towards=False)
    to_goal = _nearest_connectable(roadmap, goal_xy, towards=True)
    # No direct start → goal edge: like every roadmap edge, the query's edges
    # are short hops to nearby nodes, so that the search sees the belief at
    # node resolution (a long direct edge would hide an uncertainty peak).
    source = [np.full(len(from_start), start), to_goal]
    target = [from_start, np.full(len(to_goal), goal)]
    source = np.concatenate(source).astype(np.int64)
    target = np.concatenate(target).astype(np.int64)
    if not np.any(source == start):
        raise PlanningError("NO_VALID_PATH", "the start cannot be connected to the roadmap")
    if not np.any(target == goal):
        raise PlanningError("NO_VALID_PATH", "the goal cannot be connected to the roadmap")

    def where(ids: np.ndarray) -> np.ndarray:
        out = np.empty((len(ids), 2))
        is_node = ids < n
        out[is_node] = roadmap.nodes[ids[is_node]]
        out[ids == start] = start_pose[:2]
        out[ids == goal] = goal_xy
        return out

    p0, p1 = where(source), where(target)
    steps = discretise_edges(roadmap.world, p0, p1, roadmap.params.step_length)
    ends = np.array([[*start_pose[:2], 0.0], [*goal_xy, 0.0]])
    end_visible = roadmap.world.visible(ends)
    delta = p1 - p0
    return Query(roadmap, start_pose, goal_xy, source, target, np.linalg.norm(delta, axis=1),
                 edge_transfers(steps), steps, np.arctan2(delta[:, 1], delta[:, 0]),
                 roadmap.world.information(ends, end_visible), end_visible)


def turn_onto_edges(query: Query, edge_ids: np.ndarray, sources: np.ndarray, covariances: np.ndarray,
                    headings: np.ndarray) -> np.ndarray:
    """Beliefs after turning in place at each edge's source onto the edge (:mod:`.turns`).

    Parameters
    ----------
    query : Query
    edge_ids, sources : ndarray of int, shape (d,)
        Edges and their source nodes.
    covariances : ndarray, shape (d, 3, 3)
        Σ on arrival at the source.
    headings : ndarray, shape (d,)
        Arrival heading at the source (rad).

    Returns
    -------
    ndarray, shape (d, 3, 3)
    """
    roadmap = query.roadmap
    turn = turn_angle(headings, query.headings(edge_ids))
    return propagate_turns(covariances, headings, turn, query.sweep_information(sources), roadmap.world.noise,
                           roadmap.params.turn_step)


__all__ = ["Query", "attach_query", "check_position", "turn_onto_edges"]
