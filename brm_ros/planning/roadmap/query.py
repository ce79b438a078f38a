"""A planning query on a built roadmap: start and goal attached as two extra nodes.

The roadmap is not modified: the start's out-edges and the goal's in-edges are
computed for this query only (a handful of transfers), so a new start belief
or goal costs almost nothing beyond the search. Each end is attached on its
own (:class:`QueryEnd`), and an :class:`AttachCache` keeps recent ends: a
node replanning for every new belief towards one goal attaches only the start.
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from brm_ros.core.validation import finite_array
from brm_ros.planning.roadmap.query_transfers import query_edge_transfers
from brm_ros.planning.roadmap.edges import EdgeSteps, concatenate_steps, discretise_edges
from brm_ros.planning.errors import PlanningError
from brm_ros.planning.roadmap.belief_roadmap import BeliefRoadmap
from brm_ros.planning.roadmap.turns import propagate_turns, turn_angle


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
    #: Tables derived from this query by other modules, by name (the collision bound's edge table).
    caches: dict = field(default_factory=dict, repr=False, compare=False)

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
        return self._per_edge(self.roadmap.transfers, self.extra_transfers, edge_ids)

    def _per_edge(self, roadmap_values: np.ndarray, extra_values: np.ndarray, edge_ids) -> np.ndarray:
        """Values of the given edges from the roadmap's array (ids below its edge count) or the query's."""
        edge_ids = np.asarray(edge_ids, np.int64)
        base = self.roadmap.edge_count
        is_base = edge_ids < base
        out = np.empty(edge_ids.shape + roadmap_values.shape[1:])
        out[is_base] = roadmap_values[edge_ids[is_base]]
        out[~is_base] = extra_values[edge_ids[~is_base] - base]
        return out

    def edge_lengths(self, edge_ids: np.ndarray) -> np.ndarray:
        """(d,) length (m) of the given edges."""
        return self._per_edge(self.roadmap.edge_length, self.extra_length, edge_ids)

    def edge_length(self, edge_id: int) -> float:
        base = self.roadmap.edge_count
        return float(self.roadmap.edge_length[edge_id] if edge_id < base else self.extra_length[edge_id - base])

    def edge_steps(self, edge_id: int) -> tuple[EdgeSteps, slice]:
        """The step store holding ``edge_id`` and the slice of its steps."""
        base = self.roadmap.edge_count
        if edge_id < base:            # recomputed from the edge's geometry (the roadmap keeps no steps)
            steps = self.roadmap.steps.select([edge_id])
            return steps, steps.edge(0)
        return self.extra_steps, self.extra_steps.edge(edge_id - base)

    def headings(self, edge_ids: np.ndarray) -> np.ndarray:
        """(d,) heading (rad) of the given edges."""
        return self._per_edge(self.roadmap.edge_heading, self.extra_heading, edge_ids)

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


def _nearest_connectable(roadmap: BeliefRoadmap, xy: np.ndarray, towards: bool,
                         prefer: np.ndarray = np.empty(0, np.int64)) -> np.ndarray:
    """Up to k roadmap nodes nearest ``xy`` with a free straight segment to/from it.

    Candidates are the max(4k, 32) nearest nodes in ``xy``'s free-space region
    (nodes behind a wall, in another region, can never connect), ``prefer``
    (nodes of a bridge made for this end) first.
    """
    count = roadmap.node_count
    if count == 0:
        return np.empty(0, np.int64)
    k = int(roadmap.params.k)
    ask = min(count, max(4 * k, 32))
    _, candidates = roadmap.tree.query(xy, k=ask)
    candidates = np.atleast_1d(candidates)
    candidates = candidates[candidates < count]
    region = region_of(roadmap.world, xy)
    candidates = candidates[region_of(roadmap.world, roadmap.nodes[candidates]) == region]
    if len(prefer):
        candidates = np.concatenate([prefer, candidates[~np.isin(candidates, prefer)]])
    here = np.broadcast_to(xy, (len(candidates), 2))
    there = roadmap.nodes[candidates]
    free = roadmap.world.segments_free(there, here) if towards else roadmap.world.segments_free(here, there)
    # A node on the very point has no edge heading; its neighbours are connected instead.
    free &= np.any(there != here, axis=1)
    return candidates[free][:k]


def region_of(world, xy) -> np.ndarray:
    """Free-space region label of each point (0: blocked or outside the map). Shape (...)."""
    xy = np.asarray(xy, float)
    labels = world.free_regions()[0]
    rc = world.occupancy_map.world_to_cell(xy)
    inside = (rc[..., 0] >= 0) & (rc[..., 0] < labels.shape[0]) & (rc[..., 1] >= 0) & (rc[..., 1] < labels.shape[1])
    out = np.zeros(xy.shape[:-1], np.int64)
    out[inside] = labels[rc[inside][..., 0], rc[inside][..., 1]]
    return out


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


@dataclass(frozen=True)
class QueryEnd:
    """One end of a query attached to the roadmap: everything that does not depend on the other end.

    The start's end holds the edges start → its k nearest connectable nodes,
    the goal's the edges from the goal's k nearest connectable nodes → goal.
    Each edge's steps and transfer depend only on its own end points
    (:func:`~brm_ros.planning.roadmap.query_transfers.query_edge_transfers` composes
    each edge on its own), so a query assembled from two ends equals the one
    computed in one go.

    Attributes
    ----------
    which : str
        ``start`` or ``goal``.
    xy : ndarray, shape (2,)
    nodes : ndarray of int, shape (X,)
        The roadmap nodes connected to this end.
    steps : EdgeSteps
        The X edges' steps (away from the start, towards the goal).
    transfers : ndarray, shape (X, 6, 6)
    length, heading : ndarray, shape (X,)
    information : ndarray, shape (3, 3)
        M of one sweep at this end.
    visible : ndarray of bool, shape (B,)
    """

    which: str
    xy: np.ndarray
    nodes: np.ndarray
    steps: EdgeSteps
    transfers: np.ndarray
    length: np.ndarray
    heading: np.ndarray
    information: np.ndarray
    visible: np.ndarray


def attach_end(roadmap: BeliefRoadmap, xy: np.ndarray, which: str, *, checked: bool = False,
               prefer: np.ndarray = np.empty(0, np.int64)) -> QueryEnd:
    """Check and connect one end of a query (``which`` = ``start`` or ``goal``).

    Parameters
    ----------
    roadmap : BeliefRoadmap
    xy : array_like, shape (2,)
    which : str
    checked : bool
        The position has passed :func:`check_position` already.
    prefer : ndarray of int, optional
        Nodes tried first (a bridge made for this end, :func:`bridge_ends`).

    Raises
    ------
    PlanningError
        START_/GOAL_ OUTSIDE_MAP or OCCUPIED, NO_VALID_PATH when nothing can be connected.
    """
    xy = np.array(xy, float).reshape(2)
    if not checked:
        check_position(roadmap, xy, which)
    towards = which == "goal"
    nodes = _nearest_connectable(roadmap, xy, towards=towards, prefer=prefer).astype(np.int64)
    if not nodes.size:
        raise PlanningError("NO_VALID_PATH", f"the {which} cannot be connected to the roadmap")
    there = roadmap.nodes[nodes]
    here = np.broadcast_to(xy, there.shape)
    p0, p1 = (there, here) if towards else (here, there)
    steps = discretise_edges(roadmap.world, p0, p1, roadmap.params.step_length)
    delta = p1 - p0
    end = np.array([[xy[0], xy[1], 0.0]])
    visible = roadmap.world.visible(end)
    information = roadmap.world.information(end, visible)
    return QueryEnd(which, xy, nodes, steps, query_edge_transfers(steps), np.linalg.norm(delta, axis=1),
                    np.arctan2(delta[:, 1], delta[:, 0]), information[0], visible[0])


class AttachCache:
    """The query ends last attached to one roadmap, reused by :func:`attach_query`.

    A node replans for every new belief towards the same goal: the goal's end
    (its nearest connectable nodes, their edges' steps and transfers, the
    sweep there) is then computed once, and only the start's end per query;
    likewise the start's end for several goals from one start. Ends are keyed
    on the exact position (the bytes of the two float64 coordinates) and
    belong to one roadmap: used with another roadmap object, the cache starts
    over. Thread-safe (the node serves the service and the replans from two
    executor threads); a Query built from cached ends equals the uncached one
    bit for bit (``test_attach_cache.py``).

    Parameters
    ----------
    size : int
        Ends kept per kind (start, goal), least recently used dropped first.
    """

    def __init__(self, size: int = 4) -> None:
        if int(size) != size or size < 1:
            raise ValueError(f"size: must be a positive integer, got {size!r}")
        self.size = int(size)
        self._lock = threading.Lock()
        self._roadmap: Optional[BeliefRoadmap] = None
        self._ends: dict[str, OrderedDict] = {"start": OrderedDict(), "goal": OrderedDict()}
        self.hits = 0
        self.misses = 0

    @property
    def roadmap(self) -> Optional[BeliefRoadmap]:
        """The roadmap the cached ends belong to (None before the first use)."""
        return self._roadmap

    def clear(self) -> None:
        """Forget every cached end."""
        with self._lock:
            for ends in self._ends.values():
                ends.clear()

    def lookup(self, roadmap: BeliefRoadmap, xy: np.ndarray, which: str) -> Optional[QueryEnd]:
        """The cached ``which`` end at exactly ``xy`` on ``roadmap``, or None (counted as a miss)."""
        key = _position_key(xy)
        with self._lock:
            if self._roadmap is not roadmap:
                self._roadmap = roadmap
                for ends in self._ends.values():
                    ends.clear()
            ends = self._ends[which]
            cached = ends.get(key)
            if cached is None:
                self.misses += 1
                return None
            ends.move_to_end(key)
            self.hits += 1
            return cached

    def store(self, roadmap: BeliefRoadmap, end: QueryEnd) -> None:
        """Keep ``end`` (attached on ``roadmap``; ignored if the cache has moved on to another roadmap)."""
        key = _position_key(end.xy)
        with self._lock:
            if self._roadmap is not roadmap:
                return
            ends = self._ends[end.which]
            ends[key] = end
            ends.move_to_end(key)
            while len(ends) > self.size:
                ends.popitem(last=False)

    def end(self, roadmap: BeliefRoadmap, xy: np.ndarray, which: str) -> QueryEnd:
        """The end at ``xy`` on ``roadmap``: cached, or attached now (and cached)."""
        end = self.lookup(roadmap, xy, which)
        if end is None:
            end = attach_end(roadmap, xy, which)        # outside the lock: another thread may attach meanwhile
            self.store(roadmap, end)
        return end


def _position_key(xy) -> bytes:
    """Exact key of a position: the bytes of its two float64 coordinates."""
    return np.asarray(xy, np.float64).reshape(2).tobytes()


def attach_query(roadmap: BeliefRoadmap, start_pose, goal_xy, cache: Optional[AttachCache] = None) -> Query:
    """Attach start and goal to the roadmap for one query.

    Parameters
    ----------
    roadmap : BeliefRoadmap
    start_pose : array_like, shape (3,)
        Start mean pose (x, y, θ).
    goal_xy : array_like, shape (2,) or (3,)
        Goal position (a heading, if given, is ignored: the goal is a position).
    cache : AttachCache, optional
        Reuse the ends attached before at the same positions on this roadmap
        (:class:`AttachCache`); the Query is the same as without it.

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
        goal = np.asarray(goal_xy, float).reshape(-1)
        if goal.size not in (2, 3):
            raise ValueError(f"goal: expected (x, y) or (x, y, heading), got {goal.size} numbers")
        goal_xy = finite_array("goal", goal[:2], trailing_shape=(2,))
    except (TypeError, ValueError) as error:
        raise PlanningError("INVALID_POSE", str(error)) from None
    start_xy = start_pose[:2]
    start_end = None if cache is None else cache.lookup(roadmap, start_xy, "start")
    goal_end = None if cache is None else cache.lookup(roadmap, goal_xy, "goal")
    # Both positions are checked before either end is connected (a cached end has been checked).
    if start_end is None:
        check_position(roadmap, start_xy, "start")
    if goal_end is None:
        check_position(roadmap, goal_xy, "goal")
    if start_end is None or goal_end is None:
        check_connected_in_map(roadmap, start_xy, goal_xy)
    try:
        if start_end is None:
            start_end = attach_end(roadmap, start_xy, "start", checked=True)
            if cache is not None:
                cache.store(roadmap, start_end)
        if goal_end is None:
            goal_end = attach_end(roadmap, goal_xy, "goal", checked=True)
            if cache is not None:
                cache.store(roadmap, goal_end)
    except PlanningError as error:
        if error.code != "NO_VALID_PATH" or not roadmap.params.join_components:
            raise
        # An end no roadmap node can see: bridge nodes along a grid path, for this query only.
        roadmap, prefer = bridge_ends(roadmap, start_xy, goal_xy)
        start_end = attach_end(roadmap, start_xy, "start", checked=True, prefer=prefer["start"])
        goal_end = attach_end(roadmap, goal_xy, "goal", checked=True, prefer=prefer["goal"])
    # No direct start → goal edge: like every roadmap edge, the query's edges
    # are short hops to nearby nodes, so that the search sees the belief at
    # node resolution (a long direct edge would hide an uncertainty peak).
    n = roadmap.node_count
    source = np.concatenate([np.full(len(start_end.nodes), n, np.int64), goal_end.nodes])
    target = np.concatenate([start_end.nodes, np.full(len(goal_end.nodes), n + 1, np.int64)])
    return Query(roadmap, start_pose, goal_xy, source, target,
                 np.concatenate([start_end.length, goal_end.length]),
                 np.concatenate([start_end.transfers, goal_end.transfers]),
                 concatenate_steps(start_end.steps, goal_end.steps),
                 np.concatenate([start_end.heading, goal_end.heading]),
                 np.stack([start_end.information, goal_end.information]),
                 np.stack([start_end.visible, goal_end.visible]))


def check_connected_in_map(roadmap: BeliefRoadmap, start_xy: np.ndarray, goal_xy: np.ndarray) -> None:
    """NO_VALID_PATH, saying so, when start and goal lie in different free-space regions of the map."""
    world = roadmap.world
    start_region, goal_region = region_of(world, np.stack([start_xy, goal_xy]))
    if start_region != goal_region:
        raise PlanningError(
            "NO_VALID_PATH",
            f"the goal ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}) is not connected to the start in the map: no "
            f"collision-free way leads there from ({start_xy[0]:.3f}, {start_xy[1]:.3f}) (obstacles inflated "
            f"by the robot radius {world.robot_radius:.2f} m)")


def bridge_ends(roadmap: BeliefRoadmap, start_xy: np.ndarray, goal_xy: np.ndarray):
    """A roadmap with bridge nodes towards every query end that no node can see (for one query).

    An end whose region holds nodes gets a grid path to the nearest of them;
    an end in a region without nodes (then the other end is in it too, see
    :func:`check_connected_in_map`) gets a grid path to the other end. The
    path's waypoints (:func:`~brm_ros.planning.roadmap.connectivity.shortcut`, at
    least one) become nodes, connected like the bridges of a build.

    Returns
    -------
    roadmap : BeliefRoadmap
        A new roadmap (``roadmap`` itself is not changed).
    prefer : dict
        ``{"start": ids, "goal": ids}``: the bridge node next to each end.
    """
    from brm_ros.planning.roadmap.connectivity import Bridge, bridge_extension, path_between, path_to_nearest_node
    from brm_ros.planning.roadmap.belief_roadmap import extend_roadmap, max_hop

    world = roadmap.world
    bridges, ends = [], []
    for xy, which, towards in ((start_xy, "start", False), (goal_xy, "goal", True)):
        if _nearest_connectable(roadmap, xy, towards=towards).size:
            continue
        bridge = path_to_nearest_node(world, xy, roadmap.nodes)
        if bridge is None:
            points = path_between(world, start_xy, goal_xy)
            if points is None:          # cannot happen after check_connected_in_map; a clear error all the same
                raise PlanningError("NO_VALID_PATH", f"the {which} cannot be connected to the roadmap")
            bridges, ends = [Bridge(points, -1, -1)], ["start", "goal"]
            break
        bridges.append(bridge)
        ends.append(which)
    extension = bridge_extension(world, roadmap.nodes, bridges, int(roadmap.params.k), max_hop(roadmap),
                                 query_ends=True)
    extended = extend_roadmap(roadmap, extension)
    prefer = {"start": np.empty(0, np.int64), "goal": np.empty(0, np.int64)}
    first = roadmap.node_count
    for which, bridge, added in zip(ends, bridges, extension.segments):
        interior = np.arange(first, first + added)
        first += added
        if bridge.last_node == -1:          # start to goal: the first node is the start's, the last the goal's
            prefer["start"], prefer["goal"] = interior[:1], interior[-1:]
        else:
            prefer[which] = interior[:1]
    return extended, prefer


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


__all__ = ["AttachCache", "Query", "QueryEnd", "attach_end", "attach_query", "bridge_ends",
           "check_connected_in_map", "check_position", "region_of",
           "turn_onto_edges"]
