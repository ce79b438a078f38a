"""The planner as one object: world + persistent roadmap + queries.

What the offline CLI and the ROS node share. A :class:`BeliefPlanner` is built
once per map and beacon set; :meth:`plan` answers any number of queries (any
start belief, any goal, any method) from the same transfers.
"""
from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional, Union

import numpy as np

from brm_ros.core.motion_model import ControlNoise, with_expected_steering
from brm_ros.core.nlos import NlosModel
from brm_ros.parameters.model import START_VARIANCES, control_noise_from, range_model_from
from brm_ros.parameters.covariance import covariance_from_list, covariance_matrix
from brm_ros.planning.schema import STEERING_PER_METER
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.roadmap.query import AttachCache, Query, attach_query
from brm_ros.planning.search import compiled_search
from brm_ros.planning.errors import PlanningError
from brm_ros.planning.roadmap.belief_roadmap import BeliefRoadmap, Progress, RoadmapParams, build_roadmap
from brm_ros.planning.search.plan import Plan, plan_steps, step_covariances
from brm_ros.planning.search.bounded_search import warm_up as bounded_warm_up
from brm_ros.planning.search.dispatch import METHODS, plan_query
from brm_ros.planning.search.search_params import SearchParams
from brm_ros.planning.world.planning_world import WORLD_PARAMETERS, PlanningWorld


def world_from_parameters(occupancy_map: OccupancyMap, beacons, params: Mapping[str, Any],
                          beacon_ids=None) -> PlanningWorld:
    """A :class:`PlanningWorld` with the models and obstacle settings of a parameter set."""
    obstacles = {name: params[f"roadmap.{name}"] for name in WORLD_PARAMETERS if f"roadmap.{name}" in params}
    return PlanningWorld(occupancy_map, np.asarray(beacons, float).reshape(-1, 2),
                         noise=planning_noise(params), range_model=range_model_from(params),
                         beacon_ids=beacon_ids, nlos=NlosModel(float(params.get("roadmap.nlos_bias_per_wall", 0.3)),
                                                               float(params.get("roadmap.nlos_std_per_wall", 0.1))),
                         **obstacles)


def planning_noise(params: Mapping[str, Any]) -> ControlNoise:
    """The ``motion.*`` law with the follower's expected steering (``roadmap.steering_per_meter``) folded in.

    The simulator and the localizer use ``motion.*`` as it is (they see the
    follower's real turns); the planner's straight edges charge the expected
    ones (:func:`~brm_ros.core.motion_model.with_expected_steering`).
    """
    return with_expected_steering(control_noise_from(params),
                                  float(params.get("roadmap.steering_per_meter", STEERING_PER_METER)))


def default_start_covariance(params: Mapping[str, Any]) -> np.ndarray:
    """``default_start_covariance`` as a 3 × 3 matrix (3 variances or 9 numbers)."""
    return covariance_from_list(params.get("default_start_covariance", START_VARIANCES), "default_start_covariance")


def _notice_on_stderr(line: str) -> None:
    print(f"brm_ros: {line}", file=sys.stderr)


@dataclass
class BeliefPlanner:
    """The front door: a world, its persistent roadmap, and the default search settings.

    Build once, query many times: every :meth:`plan` (any start belief, any
    goal, any method) reuses the roadmap's transfers::

        from brm_ros import BeliefPlanner
        planner = BeliefPlanner.from_files("office.yaml", "office_beacons.yaml", seed=5)
        plan = planner.plan(start=(3.0, 12.0, 0.0), goal=(37.0, 12.0))
        plan.waypoints, plan.covariances, plan.goal_covariance, plan.length_m

    Attributes
    ----------
    roadmap : BeliefRoadmap
    search : SearchParams
    build_s : float
        Wall time of the roadmap build.
    start_covariance : ndarray, shape (3, 3)
        Σ0 used when :meth:`plan` is not given one (``default_start_covariance``).
    attach_cache : AttachCache
        Query ends reused by :meth:`attach` (same answers, see :class:`AttachCache`).
    """

    roadmap: BeliefRoadmap
    search: SearchParams = field(default_factory=SearchParams)
    build_s: float = 0.0
    start_covariance: np.ndarray = field(default_factory=lambda: np.diag([0.01, 0.01, 0.0025]))
    attach_cache: AttachCache = field(default_factory=AttachCache, repr=False, compare=False)

    @classmethod
    def build(cls, world: PlanningWorld, roadmap_params: RoadmapParams = RoadmapParams(),
              search: SearchParams = SearchParams(), progress: Optional[Progress] = None,
              start_covariance=None, notice: Optional[Callable[[str], None]] = None) -> "BeliefPlanner":
        """Sample and connect the roadmap and compute every edge transfer.

        ``notice`` is told one line if the compiled search has to be compiled
        (the first run after an install, several seconds; see
        :func:`~brm_ros.planning.search.compiled_search.warm_up`).
        """
        clock = time.perf_counter()
        roadmap = build_roadmap(world, roadmap_params, progress)
        planner = cls(roadmap, search, time.perf_counter() - clock)
        compiled_search.warm_up(notice)  # the first query must not pay for compiling the search
        if search.method == "bounded":          # nor for bounded's own loop (~9 s on a first run)
            bounded_warm_up()
        if start_covariance is not None:        # checked by every plan (INVALID_START_COVARIANCE)
            planner.start_covariance = np.asarray(start_covariance, float)
        return planner

    @classmethod
    def from_files(cls, map_yaml, beacons_yaml, params=None, *, progress: Optional[Progress] = None,
                   notice: Optional[Callable[[str], None]] = _notice_on_stderr, **overrides) -> "BeliefPlanner":
        """Load a Nav2 map and a beacon file and build the roadmap with the planner's parameters.

        Parameters
        ----------
        map_yaml : str or Path
            A map_server YAML (image, resolution, origin, thresholds).
        beacons_yaml : str or Path
            A beacon file (``beacons: [{id, x, y}, ...]``).
        params : str, Path or mapping, optional
            A ``brm_planner`` parameters file, or dotted parameters
            (``{"roadmap.samples": 800}``) applied over the shipped
            ``config/brm_planner.yaml``; the shipped file when omitted, so the
            defaults are those of ``brm-plan`` and the node.
        progress : callable, optional
            ``progress(phase, fraction)`` during the build.
        notice : callable or None
            Told one line when the search kernels must be compiled first (the
            first run after an install, several seconds); by default printed
            on stderr, None for silence.
        **overrides
            Parameters by name without their prefix where that is unambiguous
            (``seed=5``, ``samples=800``, ``method="minmax"``, ``max_range=8.0``)
            or with it spelled with ``__`` (``roadmap__seed=5``).

        Raises
        ------
        ValueError
            Unreadable files, unknown or ambiguous parameter names, bad values.
        """
        from brm_ros.planning.world.beacons import load_beacons_yaml
        from brm_ros.planning.world.occupancy_map import load_map_yaml

        values = resolve_parameters(params, overrides)
        beacon_ids, beacons = load_beacons_yaml(beacons_yaml)
        world = world_from_parameters(load_map_yaml(map_yaml), beacons, values, beacon_ids=beacon_ids)
        return cls.build(world, RoadmapParams.from_parameters(values), SearchParams.from_parameters(values),
                         progress, start_covariance=default_start_covariance(values), notice=notice)

    @property
    def world(self) -> PlanningWorld:
        return self.roadmap.world

    def attach(self, start_pose, goal_xy) -> Query:
        """Attach start and goal (see :func:`attach_query`), reusing the ends of recent queries."""
        return attach_query(self.roadmap, start_pose, goal_xy, cache=self.attach_cache)

    def plan(self, start, goal, start_covariance=None, search: Union[SearchParams, str, None] = None) -> Plan:
        """Plan from the start belief N(start, start_covariance) to a goal position.

        Everything is in the map's frame (``frame_id`` of the occupancy map, the
        frame of the beacons), metres and radians.

        Parameters
        ----------
        start : array_like, shape (3,)
            Start mean pose (x [m], y [m], θ [rad]): the robot turns from θ onto
            the first edge.
        goal : array_like, shape (2,) or (3,)
            Goal position (x, y) [m]; a third number (a heading) is accepted and
            ignored: the goal is a position.
        start_covariance : array_like, shape (3, 3) or (3,), optional
            Σ0 of (x, y, θ) [m², m², rad²], or its three variances;
            :attr:`start_covariance` when omitted.
        search : SearchParams or str, optional
            The search settings (method, measure, constraints, ``max_planning_time``
            in seconds, 0 = no limit), or a method name (``"brm"``, ``"shortest"``,
            ...) that replaces only the method of :attr:`search`; :attr:`search`
            when omitted.

        Returns
        -------
        Plan

        Raises
        ------
        PlanningError
            With a Nav2-style ``code`` (:class:`~brm_ros.planning.errors.FailureCode`):
            ``INVALID_POSE`` for a start that is not 3 numbers or a goal that is
            not 2 (or 3), ``INVALID_START_COVARIANCE``, ``UNKNOWN_METHOD``,
            ``INVALID_PARAMETER``, ``START_OUTSIDE_MAP``, ``GOAL_OCCUPIED`` and the like,
            ``NO_VALID_PATH``, ``TIMEOUT``, ...

        See Also
        --------
        plan_attached : the same from a query attached once (compare methods on one start and goal).
        """
        return self.plan_attached(self.attach(start, goal), start_covariance, search)

    def plan_attached(self, query: Query, start_covariance=None,
                      search: Union[SearchParams, str, None] = None) -> Plan:
        """:meth:`plan` from a query returned by :meth:`attach`, so several plans share one attachment.

        Parameters
        ----------
        query : Query
            From :meth:`attach` on this planner's current roadmap.
        start_covariance, search
            As in :meth:`plan`.

        Returns
        -------
        Plan
        """
        search = self._search_settings(search)
        covariance = self.start_covariance if start_covariance is None else _as_covariance(start_covariance)
        return plan_query(query, covariance, search.method, search.measure, search.measure_block,
                          max_planning_time=search.max_planning_time or None, **search.plan_options())

    def pareto(self, start, goal, start_covariance=None) -> list:
        """The plans on the (length, goal σ) trade-off curve from start to goal, shortest first.

        What ``brm-plan --pareto`` prints and draws: the plans no other
        candidate beats in both length [m] and goal σ = √tr Σxy [m]
        (:func:`brm_ros.planning.search.pareto.pareto_plans`; candidates
        ``shortest``, ``brm``, ``minmax`` and ``exact`` with length weights,
        each within :attr:`search`'s ``label_budget`` and ``max_planning_time``).

        Parameters
        ----------
        start, goal, start_covariance
            As in :meth:`plan`.

        Returns
        -------
        list of Plan
            The first is the shortest path, the last the least uncertain at the goal.
        """
        from brm_ros.planning.search.pareto import pareto_plans
        covariance = self.start_covariance if start_covariance is None else _as_covariance(start_covariance)
        return pareto_plans(self.attach(start, goal), covariance, label_budget=self.search.label_budget,
                            max_planning_time=self.search.max_planning_time or None)

    def _search_settings(self, search: Union[SearchParams, str, None]) -> SearchParams:
        """``search`` as SearchParams: None → :attr:`search`; a method name → :attr:`search` with that method."""
        if search is None:
            return self.search
        if isinstance(search, SearchParams):
            return search
        if isinstance(search, str):
            if search not in METHODS:
                raise PlanningError("UNKNOWN_METHOD", f"method {search!r} (choose from {', '.join(METHODS)})")
            return dataclasses.replace(self.search, method=search)
        raise PlanningError("INVALID_PARAMETER", f"plan: search must be a SearchParams or a method name, "
                                                 f"got {type(search).__name__}")

    def update_beacons(self, beacons, beacon_ids=None):
        """Replace the beacons; only the edges whose readings change get new transfers.

        Returns
        -------
        UpdateStats
            What was recomputed (:func:`brm_ros.planning.roadmap.incremental.update_beacons`).
        """
        from brm_ros.planning.roadmap.incremental import update_beacons

        self.roadmap, stats = update_beacons(self.roadmap, beacons, beacon_ids)
        return stats

    def update_map(self, occupancy_map):
        """Replace the map (an :class:`OccupancyMap` or a map_server YAML path); local changes stay local.

        Returns
        -------
        UpdateStats
            What was resampled and recomputed (:func:`brm_ros.planning.roadmap.incremental.update_map`).
        """
        from brm_ros.planning.roadmap.incremental import update_map
        from brm_ros.planning.world.occupancy_map import load_map_yaml

        if not isinstance(occupancy_map, OccupancyMap):
            occupancy_map = load_map_yaml(occupancy_map)
        self.roadmap, stats = update_map(self.roadmap, occupancy_map)
        return stats


def _as_covariance(value) -> np.ndarray:
    """:func:`covariance_matrix`, with INVALID_START_COVARIANCE for what it refuses."""
    try:
        return covariance_matrix(value, "start_covariance")
    except ValueError as error:
        raise PlanningError("INVALID_START_COVARIANCE", str(error)) from None


def resolve_parameters(params=None, overrides: Optional[Mapping[str, Any]] = None) -> dict[str, Any]:
    """Dotted planner parameters: the shipped file (or ``params``), then ``overrides`` by short name.

    Parameters
    ----------
    params : str, Path or mapping, optional
        A parameters file, or dotted values applied over the shipped file.
    overrides : mapping, optional
        Short names (``seed``) resolved to the one dotted name ending in them
        (``roadmap.seed``), or ``prefix__name``.

    Raises
    ------
    ValueError
        An unknown or ambiguous name.
    """
    from brm_ros.parameters.files import read_node_files
    from brm_ros.planning import schema as planner_schema

    schema = planner_schema.PLANNER
    if params is None or isinstance(params, Mapping):
        values = schema.check(read_node_files("brm_planner")[0])        # the shipped model + planner files
        values.update(dict(params or {}))
    else:
        files = read_node_files("brm_planner", params)
        try:
            values = schema.check(files[0])
        except ValueError as error:
            raise ValueError(f"{error} (params files {files[1]}, {files[2]})") from None
    known = sorted(set(schema.names) | set(values))
    for name, value in (overrides or {}).items():
        dotted = name.replace("__", ".")
        if dotted not in known:
            matches = [key for key in known if key.rsplit(".", 1)[-1] == dotted]
            if len(matches) != 1:
                what = "ambiguous (" + ", ".join(matches) + ")" if matches else "unknown"
                raise ValueError(f"{name}: {what} parameter name")
            dotted = matches[0]
        values[dotted] = value
    return schema.check(values)


__all__ = ["BeliefPlanner", "PlanningError", "SearchParams", "default_start_covariance", "plan_steps",
           "planning_noise", "resolve_parameters", "step_covariances", "world_from_parameters"]
