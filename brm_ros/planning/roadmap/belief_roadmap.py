"""The belief roadmap: sampled mean poses, collision-free edges, one transfer per edge (paper Alg. 1).

Built once per map and beacon set; every later query (any start belief, any
goal) reuses the stored transfers. Start and goal are attached to the graph
per query (:func:`attach_query`) without touching what was built.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from typing import Any, Callable, Mapping, Optional

import numpy as np
from scipy.spatial import cKDTree

from brm_ros.core.validation import finite_array, nonnegative, positive
from brm_ros.planning.errors import PlanningError  # noqa: F401 - re-exported for older imports
from brm_ros.planning.roadmap.edge_geometry import EdgeGeometry, StepView
from brm_ros.planning.roadmap.sampling import DEFAULT_TILE_SIZE, SAMPLERS, TileSampling, sample_tiles
from brm_ros.planning.world.planning_world import PlanningWorld

#: ``progress(phase: str, fraction: float)`` callback for long builds.
Progress = Callable[[str, float], None]


#: Smallest step along an edge [m] and in a turn [rad] (see RoadmapParams).
MIN_STEP_LENGTH, MIN_TURN_STEP = 0.01, 0.01


@dataclass(frozen=True)
class RoadmapParams:
    """How the roadmap is built (``roadmap.*`` parameters).

    Attributes
    ----------
    samples : int
        Mean poses sampled in free space (exactly this many on a first build;
        it fixes the node density, nodes per m² of free area, that
        incremental updates keep: see :mod:`brm_ros.planning.roadmap.sampling`).
    sampler : str
        ``uniform``, ``medial_axis`` or ``beacon_biased``.
    k : int
        Connect each node to its k nearest neighbours (when ``connection_radius`` is 0).
    connection_radius : float
        If > 0, connect all pairs within this distance (m) instead.
    seed : int
        Random seed: same seed, same roadmap.
    step_length : float
        Distance driven between two UWB sweeps (m): the EKF step along an
        edge (the robot's speed divided by its range rate).
    turn_step : float
        Angle turned in place between two UWB sweeps (rad): the turn rate
        divided by the range rate (see :mod:`brm_ros.planning.roadmap.turns`).
    tile_size : float
        Side (m) of the sampling tiles: each tile has its own random generator
        and node count, so a map change resamples only the tiles it touches.
    join_components : bool
        After sampling and connecting, join every two roadmap components that
        share a free-space region with bridge nodes along a grid path
        (:mod:`brm_ros.planning.roadmap.connectivity`): the roadmap is then connected
        wherever the inflated free space is.
    """

    samples: int = 400
    sampler: str = "medial_axis"
    k: int = 10
    connection_radius: float = 0.0
    seed: int = 1
    step_length: float = 0.2
    turn_step: float = 0.4
    tile_size: float = DEFAULT_TILE_SIZE
    join_components: bool = True

    def __post_init__(self) -> None:
        if int(self.samples) != self.samples or self.samples < 1:
            raise ValueError(f"samples: must be a positive integer, got {self.samples!r}")
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler: unknown sampler {self.sampler!r} (choose from {', '.join(SAMPLERS)})")
        if int(self.k) != self.k or self.k < 1:
            raise ValueError(f"k: must be a positive integer, got {self.k!r}")
        nonnegative("connection_radius", self.connection_radius)
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed: must be an integer >= 0, got {self.seed!r}")
        # Lower bounds, not just > 0: a step of 1e-9 m or rad would ask for billions of EKF steps (memory
        # exhausted or a search that never ends); 1 cm / 0.01 rad is a 100 Hz range rate at 1 m/s or 1 rad/s.
        if positive("step_length", self.step_length) < MIN_STEP_LENGTH:
            raise ValueError(f"step_length: must be >= {MIN_STEP_LENGTH} m, got {self.step_length!r}")
        if positive("turn_step", self.turn_step) < MIN_TURN_STEP:
            raise ValueError(f"turn_step: must be >= {MIN_TURN_STEP} rad, got {self.turn_step!r}")
        positive("tile_size", self.tile_size)

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> "RoadmapParams":
        """From dotted ``roadmap.*`` parameters; world-level keys are ignored here."""
        known = {f.name for f in fields(cls)}
        values = {key[len("roadmap."):]: value for key, value in params.items()
                  if key.startswith("roadmap.") and key[len("roadmap."):] in known}
        return cls(**values)


@dataclass
class BeliefRoadmap:
    """Nodes, directed edges (sorted by source) and their transfers.

    Attributes
    ----------
    world : PlanningWorld
    params : RoadmapParams
    nodes : ndarray, shape (N, 2)
    edge_source, edge_target : ndarray of int, shape (E,)
        Directed edges, sorted by source; both directions of every connection.
    edge_length : ndarray, shape (E,)
    out_start : ndarray of int, shape (N + 1,)
        Out-edges of node n are ``out_start[n]:out_start[n + 1]``.
    transfers : ndarray, shape (E, 6, 6)
        Scattering matrix of each edge.
    geometry : EdgeGeometry
        What each edge's EKF steps are computed from (its pair's end points,
        direction and step count): the roadmap keeps this, not the steps.
    steps : StepView
        The per-step linearisation behind the transfers, recomputed on demand
        (``steps.select(edges)`` for a few edges; see
        :mod:`brm_ros.planning.roadmap.edge_geometry`).
    timing : dict
        Seconds spent per build phase.
    sampling : TileSampling or None
        How the nodes were sampled (tiles, density, counts); None when the
        nodes were given (``build_roadmap(..., nodes=...)``).
    bridge_nodes : int
        The last ``bridge_nodes`` nodes were added to join components
        (:mod:`brm_ros.planning.roadmap.connectivity`); the others were sampled (or given).
    caches : dict
        Tables derived from this roadmap by other modules, by name (e.g. the
        collision bound's edge tables); a new roadmap starts empty.
    """

    world: PlanningWorld
    params: RoadmapParams
    nodes: np.ndarray
    edge_source: np.ndarray
    edge_target: np.ndarray
    edge_length: np.ndarray
    out_start: np.ndarray
    transfers: np.ndarray
    geometry: EdgeGeometry
    timing: dict = field(default_factory=dict)
    _tree: Optional[cKDTree] = field(default=None, repr=False)
    sampling: Optional[TileSampling] = field(default=None, repr=False)
    _edge_heading: Optional[np.ndarray] = field(default=None, repr=False)
    _node_sweep: Optional[tuple] = field(default=None, repr=False)
    bridge_nodes: int = 0
    caches: dict = field(default_factory=dict, repr=False, compare=False)
    steps: StepView = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.steps = StepView(self.geometry, self.world)

    @property
    def node_count(self) -> int:
        return int(len(self.nodes))

    @property
    def edge_count(self) -> int:
        return int(len(self.edge_source))

    @property
    def tree(self) -> cKDTree:
        if self._tree is None:
            self._tree = cKDTree(self.nodes if len(self.nodes) else np.empty((0, 2)))
        return self._tree

    @property
    def edge_heading(self) -> np.ndarray:
        """Heading (rad) of every edge, atan2 of target − source. Shape (E,)."""
        if self._edge_heading is None:
            self._edge_heading = edge_headings(self.nodes, self.edge_source, self.edge_target)
        return self._edge_heading

    @property
    def node_information(self) -> np.ndarray:
        """M of one UWB sweep at every node (the sweeps taken while turning there). Shape (N, 3, 3)."""
        return self._sweep()[0]

    @property
    def node_visible(self) -> np.ndarray:
        """Beacons seen from every node. Shape (N, B), bool."""
        return self._sweep()[1]

    def _sweep(self) -> tuple:
        if self._node_sweep is None:
            poses = np.column_stack([self.nodes.reshape(-1, 2), np.zeros(self.node_count)])
            visible = self.world.visible(poses)
            self._node_sweep = (self.world.information(poses, visible), visible)
        return self._node_sweep

    @property
    def density(self) -> Optional[float]:
        """Nodes per m² of free area the nodes were sampled with (None for given nodes)."""
        return None if self.sampling is None else self.sampling.density

    def mean_steps_per_edge(self) -> float:
        return float(self.geometry.lengths.mean()) if self.edge_count else 0.0

    def components(self) -> np.ndarray:
        """Connected component of every node (edges are symmetric). Shape (N,), int."""
        from brm_ros.planning.roadmap.connectivity import roadmap_components

        return roadmap_components(self.node_count, self.edge_source, self.edge_target)

    def statistics(self) -> dict:
        """Counts a user reads: nodes, edges, EKF steps per edge, bridge nodes, components."""
        components = self.components()
        return {"nodes": self.node_count, "edges": self.edge_count,
                "mean_steps_per_edge": self.mean_steps_per_edge(), "bridge_nodes": int(self.bridge_nodes),
                "components": int(components.max()) + 1 if len(components) else 0}


def candidate_pairs(nodes: np.ndarray, k: int, radius: float) -> np.ndarray:
    """Undirected node pairs (i < j) to test for connection. Shape (P, 2).

    k nearest neighbours of every node (symmetrised), or every pair within
    ``radius`` when it is positive.
    """
    if len(nodes) < 2:
        return np.empty((0, 2), dtype=np.int64)
    tree = cKDTree(nodes)
    if radius > 0:
        pairs = tree.query_pairs(radius, output_type="ndarray")
    else:
        count = min(k + 1, len(nodes))
        _, neighbours = tree.query(nodes, k=count)
        source = np.repeat(np.arange(len(nodes)), count - 1)
        pairs = np.column_stack([source, neighbours[:, 1:].reshape(-1)])
        pairs = np.sort(pairs, axis=1)
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    # Unique rows in lexicographic order, via integer keys (np.unique(axis=0) sorts a slow void view).
    n = len(nodes)
    keys = np.unique(pairs[:, 0].astype(np.int64) * n + pairs[:, 1])
    return np.column_stack([keys // n, keys % n]).astype(np.int64)


def directed_order(pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directed edges of undirected pairs (i < j) in roadmap order: sorted by source, then target.

    Returns
    -------
    order : ndarray of int, shape (2P,)
        Position of each roadmap edge in ``[pairs, pairs reversed]`` (edge e is
        the forward direction of pair ``order[e]`` when ``order[e] < P``, else
        the reverse of pair ``order[e] - P``).
    source, target : ndarray of int, shape (2P,)
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    directed = np.concatenate([pairs, pairs[:, ::-1]])
    order = np.lexsort((directed[:, 1], directed[:, 0]))
    return order, directed[order, 0], directed[order, 1]


def build_roadmap(world: PlanningWorld, params: RoadmapParams = RoadmapParams(),
                  progress: Optional[Progress] = None, nodes: Optional[np.ndarray] = None,
                  *, density: Optional[float] = None) -> BeliefRoadmap:
    """Sample, connect, discretise and compute one transfer per edge (paper Alg. 1).

    Parameters
    ----------
    world : PlanningWorld
    params : RoadmapParams
    progress : callable, optional
        ``progress(phase, fraction)`` after each phase, and about once a second
        during a long transfer phase (``fraction`` is of the whole build).
    nodes : array_like, shape (N, 2), optional
        Use these node positions instead of sampling (tests, hand-made graphs).
    density : float, optional
        Sample at this node density (nodes per m² of free area) instead of the
        one that gives ``params.samples`` nodes: the density of an earlier
        build, kept by incremental updates (:mod:`brm_ros.planning.roadmap.incremental`).

    Returns
    -------
    BeliefRoadmap
    """
    report = progress or (lambda phase, fraction: None)
    timing: dict[str, float] = {}
    clock = time.perf_counter()
    sampling = None
    if nodes is None:
        nodes, sampling = sample_tiles(world, int(params.samples), params.sampler, int(params.seed),
                                       float(params.tile_size), density)
    else:
        nodes = finite_array("nodes", nodes, trailing_shape=(2,)).reshape(-1, 2)
    timing["sample"] = time.perf_counter() - clock
    report("sample", 1 / 3)

    clock = time.perf_counter()
    pairs = candidate_pairs(nodes, int(params.k), float(params.connection_radius))
    if len(pairs):
        pairs = pairs[world.segments_free(nodes[pairs[:, 0]], nodes[pairs[:, 1]])]
    pairs = pairs.reshape(-1, 2)
    order, source, target = directed_order(pairs)
    out_start = np.searchsorted(source, np.arange(len(nodes) + 1)).astype(np.int64)
    timing["connect"] = time.perf_counter() - clock
    report("connect", 2 / 3)

    clock = time.perf_counter()
    geometry = EdgeGeometry.of_pairs(nodes[pairs[:, 0]], nodes[pairs[:, 1]], params.step_length).select(order)
    during = _every_second(lambda fraction: report("transfers", 2 / 3 + fraction / 3))
    transfers = geometry.transfers(world, progress=during)
    timing["transfers"] = time.perf_counter() - clock
    report("transfers", 1.0)
    length = edge_lengths(nodes, source, target)
    roadmap = BeliefRoadmap(world, params, nodes, source, target, length, out_start, transfers, geometry, timing,
                            sampling=sampling)
    if params.join_components and sampling is not None:
        roadmap = join_components(roadmap)
    return roadmap


def _every_second(report: Callable[[float], None]) -> Callable[[float], None]:
    """``report`` throttled: called with the fraction done at most once a second, never for the last chunk."""
    last = [time.perf_counter()]

    def throttled(fraction: float) -> None:
        now = time.perf_counter()
        if fraction < 1.0 and now - last[0] >= 1.0:
            last[0] = now
            report(fraction)
    return throttled


def join_components(roadmap: BeliefRoadmap) -> BeliefRoadmap:
    """The roadmap with bridge nodes joining every two components that share a free-space region.

    See :mod:`brm_ros.planning.roadmap.connectivity`. Returns ``roadmap`` itself when
    nothing needs joining; the time spent is ``timing["join"]``.
    """
    from brm_ros.planning.roadmap.connectivity import bridge_extension, join_paths

    clock = time.perf_counter()
    bridges = join_paths(roadmap.world, roadmap.nodes, roadmap.components())
    if not bridges:
        roadmap.timing["join"] = time.perf_counter() - clock
        return roadmap
    extension = bridge_extension(roadmap.world, roadmap.nodes, bridges, int(roadmap.params.k), max_hop(roadmap))
    joined = extend_roadmap(roadmap, extension)
    joined.timing["join"] = time.perf_counter() - clock
    return joined


def max_hop(roadmap: BeliefRoadmap) -> float:
    """Longest bridge edge (m): the longest roadmap edge (the tile side on a roadmap without edges)."""
    return float(roadmap.edge_length.max()) if roadmap.edge_count else float(roadmap.params.tile_size)


def extend_roadmap(roadmap: BeliefRoadmap, extension) -> BeliefRoadmap:
    """``roadmap`` with the nodes and edges of a :class:`~brm_ros.planning.roadmap.connectivity.Extension` added.

    Existing edges keep their geometry and transfers; the new edges get theirs
    like any roadmap edge. The new nodes count as bridge nodes.
    """
    nodes = np.concatenate([roadmap.nodes, extension.nodes])
    source, target, geometry, transfers = (roadmap.edge_source, roadmap.edge_target, roadmap.geometry,
                                           roadmap.transfers)
    if len(extension.pairs):
        pairs = extension.pairs
        order, new_source, new_target = directed_order(pairs)
        fresh = EdgeGeometry.of_pairs(nodes[pairs[:, 0]], nodes[pairs[:, 1]], roadmap.params.step_length).select(order)
        # Every edge in roadmap order (by source, then target): the old ones keep their geometry and transfers.
        source, target = np.concatenate([source, new_source]), np.concatenate([target, new_target])
        merged = np.lexsort((target, source))
        source, target = source[merged], target[merged]
        geometry = geometry.concatenate(fresh).select(merged)
        transfers = np.concatenate([transfers, fresh.transfers(roadmap.world)])[merged]
    out_start = np.searchsorted(source, np.arange(len(nodes) + 1)).astype(np.int64)
    sweep = None
    if roadmap._node_sweep is not None and len(extension.nodes):
        poses = np.column_stack([extension.nodes, np.zeros(len(extension.nodes))])
        visible = roadmap.world.visible(poses)
        sweep = (np.concatenate([roadmap._node_sweep[0], roadmap.world.information(poses, visible)]),
                 np.concatenate([roadmap._node_sweep[1], visible]))
    return BeliefRoadmap(roadmap.world, roadmap.params, nodes, source, target, edge_lengths(nodes, source, target),
                         out_start, transfers, geometry, dict(roadmap.timing), sampling=roadmap.sampling,
                         _node_sweep=sweep, bridge_nodes=roadmap.bridge_nodes + len(extension.nodes))


def without_bridges(roadmap: BeliefRoadmap) -> BeliefRoadmap:
    """The roadmap with its bridge nodes and their edges removed (what sampling and connecting gave)."""
    if not roadmap.bridge_nodes:
        return roadmap
    base = roadmap.node_count - roadmap.bridge_nodes
    keep = np.flatnonzero((roadmap.edge_source < base) & (roadmap.edge_target < base))
    source, target = roadmap.edge_source[keep], roadmap.edge_target[keep]
    out_start = np.searchsorted(source, np.arange(base + 1)).astype(np.int64)
    sweep = None if roadmap._node_sweep is None else tuple(part[:base] for part in roadmap._node_sweep)
    return BeliefRoadmap(roadmap.world, roadmap.params, roadmap.nodes[:base], source, target,
                         roadmap.edge_length[keep], out_start, roadmap.transfers[keep],
                         roadmap.geometry.select(keep), dict(roadmap.timing), sampling=roadmap.sampling,
                         _node_sweep=sweep)


def edge_headings(nodes: np.ndarray, source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """atan2 of nodes[target] - nodes[source] per edge (rad). Shape (E,)."""
    if not len(source):
        return np.empty(0)
    delta = nodes[target] - nodes[source]
    return np.arctan2(delta[:, 1], delta[:, 0])


def edge_lengths(nodes: np.ndarray, source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """|nodes[target] - nodes[source]| per edge. Shape (E,)."""
    return np.linalg.norm(nodes[target] - nodes[source], axis=1) if len(source) else np.empty(0)
