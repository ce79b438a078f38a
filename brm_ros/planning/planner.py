"""The planner as one object: world + persistent roadmap + queries.

What the offline CLI and the ROS node share. A :class:`BeliefPlanner` is built
once per map and beacon set; :meth:`plan` answers any number of queries (any
start belief, any goal, any method) from the same transfers.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Optional

import numpy as np

from ..config import control_noise_from, range_model_from
from .measures import make_measure
from .occupancy_map import OccupancyMap
from .query import AttachCache, Query, attach_query
from .roadmap import BeliefRoadmap, PlanningError, Progress, RoadmapParams, build_roadmap
from .search import METHODS, Plan, plan_query
from .turns import turn_steps
from .world import World


@dataclass(frozen=True)
class SearchParams:
    """``search.*`` parameters: which search, which uncertainty measure, which constraints.

    Attributes
    ----------
    method : str
        ``brm``, ``brm-ekf``, ``minmax``, ``shortest`` or ``exact``.
    measure, measure_block : str
        See :func:`brm_ros.planning.measures.make_measure`.
    max_planning_time : float
        Seconds (0 = no limit).
    max_collision_probability : float
        δ in (0, 1]: every EKF step's collision probability bound (1 = off).
    length_weight : float
        ``exact``: cost = measure at the goal + weight × length [1/m].
    max_uncertainty : float
        ``exact``: bound on the measure at every node (0 = none).
    dominance_tolerance : float
        ``exact``: ε of the PSD dominance test.
    label_budget : int
        ``exact``: labels before the best plan so far is returned.
    """

    method: str = "brm"
    measure: str = "trace"
    measure_block: str = "full"
    max_planning_time: float = 5.0
    max_collision_probability: float = 1.0
    length_weight: float = 0.0
    max_uncertainty: float = 0.0
    dominance_tolerance: float = 1e-5
    label_budget: int = 20_000

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"search.method: unknown method {self.method!r} (choose from {', '.join(METHODS)})")
        make_measure(self.measure, self.measure_block)
        if not np.isfinite(self.max_planning_time) or self.max_planning_time < 0:
            raise ValueError(f"search.max_planning_time: must be >= 0 s, got {self.max_planning_time!r}")
        if not 0.0 < float(self.max_collision_probability) <= 1.0:
            raise ValueError("search.max_collision_probability: must be in (0, 1], got "
                             f"{self.max_collision_probability!r}")
        for name in ("length_weight", "max_uncertainty", "dominance_tolerance"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"search.{name}: must be a finite number >= 0, got {getattr(self, name)!r}")
        if int(self.label_budget) != self.label_budget or self.label_budget < 1:
            raise ValueError(f"search.label_budget: must be a positive integer, got {self.label_budget!r}")

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> "SearchParams":
        values = {key[len("search."):]: value for key, value in params.items() if key.startswith("search.")}
        if "max_planning_time" in params:
            values["max_planning_time"] = float(params["max_planning_time"])
        unknown = set(values) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"search.{sorted(unknown)[0]}: unknown parameter")
        return cls(**values)

    def plan_options(self) -> dict:
        """Keyword arguments of :func:`plan_query` for the constraints and the exact search."""
        return {"max_collision_probability": float(self.max_collision_probability),
                "length_weight": float(self.length_weight),
                "max_uncertainty": float(self.max_uncertainty) or None,
                "dominance_tolerance": float(self.dominance_tolerance),
                "label_budget": int(self.label_budget)}


def world_from_parameters(occupancy_map: OccupancyMap, beacons, params: Mapping[str, Any],
                          beacon_ids=None) -> World:
    """A :class:`World` with the models and obstacle settings of a parameter set."""
    return World(occupancy_map, np.asarray(beacons, float).reshape(-1, 2),
                 noise=control_noise_from(params), range_model=range_model_from(params),
                 robot_radius=float(params.get("roadmap.robot_radius", 0.2)),
                 unknown_is_occupied=bool(params.get("roadmap.unknown_is_occupied", True)),
                 occupied_min=int(params.get("roadmap.occupied_min", 65)),
                 beacon_ids=beacon_ids)


def default_start_covariance(params: Mapping[str, Any]) -> np.ndarray:
    """``default_start_covariance`` as a 3 × 3 matrix (3 variances or 9 numbers)."""
    values = np.asarray(params.get("default_start_covariance", [0.01, 0.01, 0.0025]), float).reshape(-1)
    if values.size == 3:
        return np.diag(values)
    if values.size == 9:
        return values.reshape(3, 3)
    raise ValueError("default_start_covariance: expected 3 variances or 9 numbers")


@dataclass
class BeliefPlanner:
    """A built roadmap and the default search settings.

    Attributes
    ----------
    roadmap : BeliefRoadmap
    search : SearchParams
    build_s : float
        Wall time of the roadmap build.
    attach_cache : AttachCache
        Query ends reused by :meth:`attach` (same answers, see :class:`AttachCache`).
    """

    roadmap: BeliefRoadmap
    search: SearchParams = field(default_factory=SearchParams)
    build_s: float = 0.0
    attach_cache: AttachCache = field(default_factory=AttachCache, repr=False, compare=False)

    @classmethod
    def build(cls, world: World, roadmap_params: RoadmapParams = RoadmapParams(),
              search: SearchParams = SearchParams(), progress: Optional[Progress] = None) -> "BeliefPlanner":
        """Sample and connect the roadmap and compute every edge transfer."""
        clock = time.perf_counter()
        roadmap = build_roadmap(world, roadmap_params, progress)
        return cls(roadmap, search, time.perf_counter() - clock)

    @property
    def world(self) -> World:
        return self.roadmap.world

    def attach(self, start_pose, goal_xy) -> Query:
        """Attach start and goal (see :func:`attach_query`), reusing the ends of recent queries."""
        return attach_query(self.roadmap, start_pose, goal_xy, cache=self.attach_cache)

    def plan(self, start_pose, start_covariance, goal_xy, method: Optional[str] = None,
             measure: Optional[str] = None, block: Optional[str] = None,
             max_planning_time: Optional[float] = None, query: Optional[Query] = None,
             search: Optional[SearchParams] = None) -> Plan:
        """Plan from a start belief N(start_pose, start_covariance) to a goal position.

        Parameters
        ----------
        start_pose : array_like, shape (3,)
        start_covariance : array_like, shape (3, 3)
        goal_xy : array_like, shape (2,)
        method, measure, block : str, optional
            Override the defaults in :attr:`search`.
        max_planning_time : float, optional
            Seconds (0 or None: the default; the default 0 means no limit).
        query : Query, optional
            Reuse an attached query (same start and goal, e.g. to compare methods).
        search : SearchParams, optional
            Search settings instead of :attr:`search` (constraints, exact-search options).

        Returns
        -------
        Plan

        Raises
        ------
        PlanningError
            With a Nav2-style ``code``.
        """
        query = query or self.attach(start_pose, goal_xy)
        search = search or self.search
        limit = search.max_planning_time if max_planning_time is None else max_planning_time
        return plan_query(query, start_covariance, method or search.method,
                          measure or search.measure, block or search.measure_block,
                          max_planning_time=limit or None, **search.plan_options())


def plan_steps(query: Query, plan: Plan) -> list[dict]:
    """Every EKF step along a plan, one continuous trajectory, with what is needed to re-run the filter.

    From the requested start pose: at each waypoint the turn in place onto the
    next edge (:mod:`brm_ros.planning.turns`: steps with D = C = 0, a sweep
    after each when the turn takes sweeps), then the edge's straight steps.
    Every step's ``pose_before`` is the previous step's ``pose_after``.

    Returns
    -------
    list of dict
        Per step: ``leg`` (index into the plan's edges), ``kind`` (``turn`` or
        ``drive``), ``pose_before``, ``control`` (D, C, T), ``pose_after``,
        ``G``, ``R``, ``M``, ``visible_beacons`` (ids of the beacons read after
        the step) and ``covariance`` (after the step), as lists.
    """
    ids = query.roadmap.world.beacon_ids
    steps: list[dict] = []
    for record in _trajectory(query, plan):
        record = dict(record)
        record["visible_beacons"] = [ids[i] for i in np.flatnonzero(record.pop("visible"))]
        steps.append({key: value.tolist() if isinstance(value, np.ndarray) else value
                      for key, value in record.items()})
    return steps


def step_covariances(query: Query, plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """Mean positions (T, 2) and covariances (T, 3, 3) after every EKF step of a plan (turns included)."""
    records = list(_trajectory(query, plan))
    positions = np.array([r["pose_after"][:2] for r in records]).reshape(-1, 2)
    return positions, np.array([r["covariance"] for r in records]).reshape(-1, 3, 3)


def _trajectory(query: Query, plan: Plan):
    """Yield every EKF step of a plan (turns and drives) as a dict of arrays, with the covariance after it."""
    from ..core import ekf

    roadmap = query.roadmap
    covariance = plan.covariances[0]
    heading = float(query.start_pose[2])
    no_beacon = np.zeros(roadmap.world.beacons.shape[0], bool)
    for leg, (source, edge) in enumerate(zip(plan.nodes[:-1], plan.edges)):
        edge_heading = float(query.headings(np.array([edge]))[0])
        turn = turn_steps(query.position(source), heading, edge_heading,
                          query.sweep_information(np.array([source]))[0], roadmap.world.noise,
                          roadmap.params.turn_step)
        sweep_visible = query.sweep_visible(source)
        for t in range(len(turn.controls)):
            covariance = ekf.covariance_step(covariance, turn.G[t], turn.R[t], turn.M[t])
            yield {"leg": leg, "kind": "turn", "pose_before": turn.states_before[t], "control": turn.controls[t],
                   "pose_after": turn.states_after[t], "G": turn.G[t], "R": turn.R[t], "M": turn.M[t],
                   "visible": sweep_visible if turn.reads[t] else no_beacon, "covariance": covariance}
        store, run = query.edge_steps(edge)
        for t in range(run.start, run.stop):
            covariance = ekf.covariance_step(covariance, store.G[t], store.R[t], store.M[t])
            yield {"leg": leg, "kind": "drive", "pose_before": store.states_before[t],
                   "control": store.controls[t], "pose_after": store.states_after[t], "G": store.G[t],
                   "R": store.R[t], "M": store.M[t], "visible": store.visible[t], "covariance": covariance}
        heading = edge_heading


__all__ = ["BeliefPlanner", "PlanningError", "SearchParams", "default_start_covariance", "plan_steps",
           "step_covariances", "world_from_parameters"]
