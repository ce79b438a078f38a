"""The ``brm_planner`` node's state machine, without ROS.

Everything the node decides lives here so that it can be tested without a ROS
graph; :mod:`brm_ros.nodes.planner.node` only converts messages and calls in.

* **Parameters** (declared in :data:`brm_ros.planning.schema.PLANNER`, validated by
  :func:`~brm_ros.nodes.planner.settings.planner_settings_from`):
  :meth:`PlannerState.update_parameters` applies a run-time change
  atomically or rejects it with a reason.
* **Graph lifecycle** (:class:`~brm_ros.nodes.planner.graph_keeper.GraphKeeper`, its
  own module): background rebuilds, coalesced, swapped atomically.
* **Requests and replanning** (:class:`PlannerState`): which start belief a
  request uses, which failure code it gets, and when a topic-driven replan is
  due (new goal, new graph, new belief).

Requests, outcomes and the node's failure codes are in
:mod:`brm_ros.nodes.planner.outcomes`. Failure codes (``PlanOutcome.code``) are those of
:class:`~brm_ros.planning.errors.PlanningError` (``START_OUTSIDE_MAP``,
``START_OCCUPIED``, ``GOAL_OUTSIDE_MAP``, ``GOAL_OCCUPIED``, ``NO_VALID_PATH``,
``TIMEOUT``, ``INVALID_START_COVARIANCE``, ``INVALID_POSE``) and the node's
own :data:`NO_MAP`, :data:`NO_BEACONS`, :data:`ROADMAP_BUILDING`,
:data:`ROADMAP_FAILED`, :data:`NO_BELIEF`, :data:`INVALID_FRAME`,
:data:`INVALID_PLANNER`, :data:`INACTIVE` and :data:`INTERNAL_ERROR`.
"""
from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from brm_ros.core.validation import covariance_array, finite_array
from brm_ros.nodes.planner.settings import (MODEL_PREFIXES, PLANNER_DEFAULTS, READ_ONLY_PARAMETERS,
                                            WORLD_SOURCE_PARAMETERS, PlannerSettings, beacons_from_flat_list,
                                            model_parameters, planner_parameters, planner_settings_from)
from brm_ros.nodes.planner.settings import plain as _plain
from brm_ros.planning.world.beacons import load_beacons_yaml
from brm_ros.planning.monitoring import Deviation, plan_deviation
from brm_ros.planning.world.occupancy_map import OccupancyMap, load_map_yaml
from brm_ros.planning.roadmap.belief_roadmap import PlanningError
from brm_ros.planning.search.dispatch import Plan
from brm_ros.sim.settings import resolve_config_path

# The graph lifecycle and the request/outcome types live in their own modules; re-exported here.
from brm_ros.nodes.planner.graph_keeper import (Builder, Graph, GraphEvent, GraphKeeper, KeeperStatus,  # noqa: F401
                                        WorldInputs, _same_map, build_belief_planner)
from brm_ros.nodes.planner.outcomes import (INACTIVE, INTERNAL_ERROR, INVALID_FRAME, INVALID_PLANNER,  # noqa: F401
                                         NO_BEACONS, NO_BELIEF, NO_MAP, OK, QUERY_TRIGGERS, ROADMAP_BUILDING,
                                         ROADMAP_FAILED, TRIGGERS, Belief, Log, PlanOutcome, PlanRequest,
                                         arrival_times)
from brm_ros.planning.search.dispatch import METHODS


# --------------------------------------------------------------------------- parameters
# Declared in brm_ros.parameters; validated in brm_ros.nodes.planner.settings (re-exported here).


@dataclass(frozen=True)
class ParameterUpdate:
    """What an accepted parameter change did."""

    names: tuple
    rebuild_generation: Optional[int] = None
    loaded: tuple = ()


class PlannerState:
    """The planner node's state: parameters, world inputs, belief, goal and graph.

    Parameters
    ----------
    params : mapping
        Dotted parameter names (missing ones take :data:`PLANNER_DEFAULTS`).
    log : callable, optional
        ``log(level, message)``.
    on_graph_event : callable, optional
        ``on_graph_event(GraphEvent)``, from the build thread.
    build : callable
        Roadmap builder (tests pass fakes).
    clock : callable
        Monotonic seconds, for the replanning rate limit.

    Raises
    ------
    ValueError
        Bad parameters or unreadable ``map_yaml`` / ``beacons_yaml``.

    Notes
    -----
    Thread-safe: every method may be called from any thread. Planning itself
    runs outside the state lock, on the graph reference read at its start.
    """

    def __init__(self, params: Mapping[str, Any] | None = None, log: Optional[Log] = None,
                 on_graph_event: Optional[Callable[[GraphEvent], None]] = None,
                 build: Builder = build_belief_planner, clock: Callable[[], float] = time.monotonic) -> None:
        self._params = planner_parameters(params or {})
        self.settings = planner_settings_from(self._params)
        self._log = log or (lambda level, message: None)
        self._on_graph_event = on_graph_event or (lambda event: None)
        self._clock = clock
        self._lock = threading.RLock()
        self._map: Optional[OccupancyMap] = None
        self._beacons: Optional[np.ndarray] = None
        self._beacon_ids: tuple = ()
        self._belief: Optional[Belief] = None
        self._goal: Optional[np.ndarray] = None
        self._goal_waits_for_belief = False
        self._goal_generation: Optional[int] = None  # the roadmap the active goal was last planned on
        self._last_topic_plan = -math.inf
        self._active_plan: Optional[Plan] = None     # last topic-driven plan, for the replan gates
        self.last_deviation: Optional[Deviation] = None
        self._serving = True                          # False while the lifecycle node is not active
        self.keeper = GraphKeeper(build, self._graph_event, clock)
        occupancy_map, beacons = self._load_sources(self.settings, force=True)
        with self._lock:
            if occupancy_map is not None:
                self._map = occupancy_map
            if beacons is not None:
                self._beacons, self._beacon_ids = beacons
            self._request_build_locked()

    # ------------------------------------------------------------- read-only views
    @property
    def params(self) -> dict:
        """A copy of the current parameter values."""
        with self._lock:
            return dict(self._params)

    @property
    def graph(self) -> Optional[Graph]:
        """The roadmap in use."""
        return self.keeper.current

    @property
    def belief(self) -> Optional[Belief]:
        return self._belief

    @property
    def goal(self) -> Optional[np.ndarray]:
        """The active goal (from ``/goal_pose``), replanned on graph changes."""
        return self._goal

    @property
    def occupancy_map(self) -> Optional[OccupancyMap]:
        return self._map

    @property
    def beacons(self) -> Optional[np.ndarray]:
        return self._beacons

    @property
    def serving(self) -> bool:
        """Whether requests are served (False: every plan is refused with :data:`INACTIVE`)."""
        return self._serving

    def set_serving(self, serving: bool) -> None:
        """Serve requests or refuse them (the lifecycle node's activate / deactivate).

        While not serving, inputs are still taken and the roadmap still
        follows them, but no plan is made: requests get :data:`INACTIVE` and
        neither a new belief nor a new roadmap replans the active goal.
        """
        with self._lock:
            self._serving = bool(serving)

    def close(self) -> None:
        """Stop the build thread."""
        self.keeper.close()

    # ------------------------------------------------------------- world inputs
    def set_map(self, occupancy_map: OccupancyMap) -> Optional[int]:
        """A new map (from ``/map``).

        Returns
        -------
        int or None
            Generation of the rebuild it caused; None if the map is unchanged
            or beacons are still missing.

        Raises
        ------
        ValueError
            A map in a frame other than ``frame_id`` (it is not used).
        """
        if occupancy_map.frame_id != self.settings.frame_id:
            raise ValueError(f"{INVALID_FRAME}: map in frame {occupancy_map.frame_id!r}, "
                             f"expected {self.settings.frame_id!r}")
        with self._lock:
            if self._map is not None and _same_map(self._map, occupancy_map):
                return None
            self._map = occupancy_map
            return self._request_build_locked()

    def set_beacons(self, beacons, beacon_ids=None) -> Optional[int]:
        """New beacon positions (from ``/beacons``; beacon i has id ``beacon_ids[i]``, default i).

        Returns
        -------
        int or None
            Generation of the rebuild it caused (None if unchanged or no map yet).

        Raises
        ------
        ValueError
            No beacons, non-finite positions or a wrong shape.
        """
        if np.size(beacons) == 0:
            raise ValueError("beacons: empty; at least one beacon is needed")
        xy = finite_array("beacons", beacons, trailing_shape=(2,))
        if xy.ndim != 2:
            raise ValueError(f"beacons: expected shape (B, 2), got {xy.shape}")
        ids = tuple(range(len(xy))) if beacon_ids is None else tuple(int(i) for i in beacon_ids)
        if len(ids) != len(xy) or len(set(ids)) != len(ids):
            raise ValueError(f"beacons: {len(ids)} ids for {len(xy)} beacons, or duplicate ids")
        with self._lock:
            if (self._beacons is not None and np.array_equal(self._beacons, xy)
                    and self._beacon_ids == ids):
                return None
            self._beacons, self._beacon_ids = xy, ids
            return self._request_build_locked()

    def set_belief(self, mean, covariance) -> Optional[PlanRequest]:
        """The latest start belief (``/initialpose`` or ``belief``).

        Returns
        -------
        PlanRequest or None
            A replan of the active goal when one is due: the goal was waiting
            for a first belief, or ``replan_on_belief`` is set and
            ``replan_min_interval`` has passed since the last topic-driven plan.

        Raises
        ------
        ValueError
            Non-finite mean, or a covariance that is not symmetric PSD.
        """
        mean = finite_array("belief mean", mean, trailing_shape=(3,)).reshape(3)
        covariance = covariance_array("belief covariance", covariance)
        with self._lock:
            self._belief = Belief(mean.copy(), covariance.copy())
            if self._goal is None or not self._serving:
                return None
            settings = self.settings
            since = self._clock() - self._last_topic_plan
            due = self._goal_waits_for_belief or (
                since >= settings.replan_min_interval
                and (settings.replan_on_belief
                     or (settings.replan_period > 0 and since >= settings.replan_period)
                     or self._belief_left_plan(mean, covariance)))
            if not due:
                return None
            self._goal_waits_for_belief = False
            self._last_topic_plan = self._clock()
            return PlanRequest("belief", self._goal.copy())

    def _belief_left_plan(self, mean: np.ndarray, covariance: np.ndarray) -> bool:
        """Whether the belief is outside the active plan's prediction by more than the gates."""
        settings, plan = self.settings, self._active_plan
        if plan is None or (settings.replan_gate <= 0 and settings.replan_covariance_ratio <= 0):
            return False
        deviation = plan_deviation(plan.waypoints, plan.covariances, mean, covariance)
        self.last_deviation = deviation
        return ((settings.replan_gate > 0 and deviation.mahalanobis2 > settings.replan_gate)
                or (settings.replan_covariance_ratio > 0
                    and deviation.covariance_ratio > settings.replan_covariance_ratio))

    def set_goal(self, goal_xy, goal_frame: str = "") -> PlanRequest:
        """A new active goal (``/goal_pose``): plan it from the current belief.

        Raises
        ------
        ValueError
            Non-finite position (the goal is not kept).
        """
        goal_xy = finite_array("goal", np.asarray(goal_xy, float).reshape(-1)[:2], trailing_shape=(2,))
        with self._lock:
            if self._frame_problem(goal_frame, "goal") is None:
                self._goal = goal_xy.copy()
                self._goal_waits_for_belief = False
                self._goal_generation = None
            self._last_topic_plan = self._clock()
        return PlanRequest("goal", goal_xy, goal_frame=goal_frame)

    def on_graph_ready(self, generation: Optional[int] = None) -> Optional[PlanRequest]:
        """After a swap to roadmap ``generation``: replan the active goal on it.

        None without a goal, and when the goal was planned on that roadmap (or
        a newer one) already: the swap's notice can reach the node after a
        goal that arrived meanwhile was planned on the new roadmap, and the
        same plan twice would be a replan nothing asked for.
        """
        with self._lock:
            if self._goal is None or not self._serving:
                return None
            if (generation is not None and self._goal_generation is not None
                    and self._goal_generation >= generation):
                return None
            self._last_topic_plan = self._clock()
            return PlanRequest("roadmap", self._goal.copy())

    def service_request(self, goal_xy, goal_frame: str, start_pose=None, start_frame: str = "") -> PlanRequest:
        """A ``~/plan`` call; ``start_pose`` None means from the current belief."""
        return PlanRequest("service", np.asarray(goal_xy, float).reshape(-1)[:2], goal_frame,
                           None if start_pose is None else np.asarray(start_pose, float).reshape(3), start_frame)

    # ------------------------------------------------------------- planning
    def failure(self, trigger: str, code: str, message: str) -> PlanOutcome:
        """An outcome for a request rejected before planning (e.g. a message that does not convert)."""
        return PlanOutcome(trigger, code, message)

    def plan(self, request: PlanRequest) -> PlanOutcome:
        """Serve one request on the graph in use (never raises).

        Returns
        -------
        PlanOutcome
            ``OK`` with the plan, or the reason it cannot be served.
        """
        try:
            return self._plan(request)
        except Exception as error:  # noqa: BLE001 - the node must answer, whatever happened
            return PlanOutcome(request.trigger, INTERNAL_ERROR, f"{type(error).__name__}: {error}")

    def plan_through(self, legs: list[PlanRequest]) -> PlanOutcome:
        """Plan through poses in order, the belief carried across legs (never raises).

        Leg i + 1 starts at the pose leg i arrives at (its last waypoint, with
        the arrival heading) with the covariance predicted there; each leg is
        one :meth:`plan` on the same roadmap, so the edge transfers are reused.

        Parameters
        ----------
        legs : list of PlanRequest
            One per goal, in order. The first holds the start (``start_pose``
            None: the current belief); the start of every later one is
            replaced by the previous leg's end.

        Returns
        -------
        PlanOutcome
            ``OK`` with one :class:`Plan` through every leg (waypoints and
            covariances end to end, each joint once), or the first failing
            leg's outcome with ``leg i of n:`` before its message;
            ``NO_VIAPOINTS_GIVEN`` for no legs.
        """
        if not legs:
            return PlanOutcome("action", "NO_VIAPOINTS_GIVEN", "no goals given to plan through")
        try:
            return self._plan_through(legs)
        except Exception as error:  # noqa: BLE001 - the node must answer, whatever happened
            return PlanOutcome(legs[0].trigger, INTERNAL_ERROR, f"{type(error).__name__}: {error}")

    def _plan_through(self, legs: list[PlanRequest]) -> PlanOutcome:
        outcomes: list[PlanOutcome] = []
        for index, leg in enumerate(legs):
            if outcomes:
                previous = outcomes[-1].plan
                leg = dataclasses.replace(leg, start_pose=previous.waypoints[-1].copy(), start_frame="",
                                          start_covariance=previous.covariances[-1].copy())
            outcome = self.plan(leg)
            if not outcome.ok:
                return dataclasses.replace(outcome, message=f"leg {index + 1} of {len(legs)}: {outcome.message}",
                                           planning_s=sum(o.planning_s for o in outcomes) + outcome.planning_s)
            outcomes.append(outcome)
        first, plans = outcomes[0], [o.plan for o in outcomes]
        plan = dataclasses.replace(
            first.plan,
            nodes=[node for p in plans for node in p.nodes], edges=[edge for p in plans for edge in p.edges],
            waypoints=np.concatenate([plans[0].waypoints] + [p.waypoints[1:] for p in plans[1:]]),
            covariances=np.concatenate([plans[0].covariances] + [p.covariances[1:] for p in plans[1:]]),
            uncertainty=np.concatenate([plans[0].uncertainty] + [p.uncertainty[1:] for p in plans[1:]]),
            length_m=float(sum(p.length_m for p in plans)), expansions=int(sum(p.expansions for p in plans)),
            search_s=float(sum(p.search_s for p in plans)), complete=all(p.complete for p in plans))
        settings = self.settings
        planning_s = float(sum(o.planning_s for o in outcomes))
        limit = first.search.max_planning_time if first.search is not None else 0.0
        if limit > 0 and planning_s > limit:
            return PlanOutcome(first.trigger, "TIMEOUT", f"planning {len(legs)} legs took {planning_s:.3f} s > "
                               f"max_planning_time {limit} s", generation=first.generation,
                               planning_s=planning_s, search=first.search)
        generations = {o.generation for o in outcomes}
        if len(generations) > 1:                   # a swap between legs: plan again on one roadmap
            return self._plan_through(legs)
        return dataclasses.replace(
            first, plan=plan, planning_s=planning_s,
            arrival_s=arrival_times(plan.waypoints, settings.nominal_speed, settings.nominal_turn_rate))

    def _plan(self, request: PlanRequest) -> PlanOutcome:
        trigger = request.trigger
        graph = self.keeper.current
        with self._lock:
            if not self._serving:
                return PlanOutcome(trigger, INACTIVE, "the planner is inactive (lifecycle state); activate it "
                                                      "to serve requests")
            settings = self.settings
            belief = self._belief
            problem = (self._frame_problem(request.goal_frame, "goal")
                       or (None if request.start_pose is None else self._frame_problem(request.start_frame, "start")))
            if problem is not None:
                return PlanOutcome(trigger, INVALID_FRAME, problem)
            if request.method is not None and request.method not in METHODS:
                return PlanOutcome(trigger, INVALID_PLANNER, f"unknown search method {request.method!r} "
                                                             f"(known: {', '.join(METHODS)})")
            if graph is None:
                code, message = self._no_graph_reason()
                return PlanOutcome(trigger, code, message)
            if trigger not in QUERY_TRIGGERS:
                self._goal_generation = graph.generation
            if request.start_pose is None:
                if belief is None:
                    if trigger not in QUERY_TRIGGERS:
                        self._goal_waits_for_belief = True
                    return PlanOutcome(trigger, NO_BELIEF, "no start belief received yet (publish /initialpose "
                                                           "or belief, or give the start in the request)",
                                       generation=graph.generation)
                start_pose, start_covariance, source = belief.mean, belief.covariance, "belief"
            else:
                start_pose = np.asarray(request.start_pose, float).reshape(3)
                if not np.all(np.isfinite(start_pose)):
                    return PlanOutcome(trigger, "INVALID_POSE", f"start: must be finite, got {start_pose.tolist()}",
                                       generation=graph.generation)
                near_belief = (belief is not None and
                               np.hypot(*(start_pose[:2] - belief.mean[:2])) <= settings.start_tolerance)
                if request.start_covariance is not None:
                    start_covariance, source = np.asarray(request.start_covariance, float), "request"
                elif near_belief:
                    start_covariance, source = belief.covariance, "belief"
                else:
                    start_covariance, source = settings.default_start_covariance, "default_start_covariance"
        goal_xy = np.asarray(request.goal_xy, float).reshape(-1)[:2]
        if goal_xy.size != 2 or not np.all(np.isfinite(goal_xy)):
            return PlanOutcome(trigger, "INVALID_POSE", f"goal: must be finite, got {goal_xy.tolist()}",
                               generation=graph.generation)
        search = settings.search if request.method is None else dataclasses.replace(settings.search,
                                                                                     method=request.method)
        limit = search.max_planning_time
        clock = time.perf_counter()
        try:
            query = graph.planner.attach(start_pose, goal_xy)
            remaining = limit - (time.perf_counter() - clock) if limit > 0 else 0.0
            if limit > 0 and remaining <= 0:
                raise PlanningError("TIMEOUT", "attaching start and goal took longer than max_planning_time")
            plan = graph.planner.plan_attached(query, start_covariance,
                                               dataclasses.replace(search, max_planning_time=remaining))
        except PlanningError as error:
            return PlanOutcome(trigger, error.code, error.detail, generation=graph.generation,
                               planning_s=time.perf_counter() - clock, search=search,
                               start_pose=start_pose, start_covariance=start_covariance, start_source=source)
        planning_s = time.perf_counter() - clock
        if limit > 0 and planning_s > limit:
            return PlanOutcome(trigger, "TIMEOUT", f"planning took {planning_s:.3f} s > max_planning_time {limit} s",
                               generation=graph.generation, planning_s=planning_s, search=search)
        arrival = arrival_times(plan.waypoints, settings.nominal_speed, settings.nominal_turn_rate)
        if trigger not in QUERY_TRIGGERS:
            with self._lock:
                self._active_plan = plan
        return PlanOutcome(trigger, OK, "plan found", plan=plan, arrival_s=arrival, start_pose=start_pose,
                           start_covariance=start_covariance, start_source=source, generation=graph.generation,
                           planning_s=planning_s, search=search)

    def _frame_problem(self, frame: str, what: str) -> Optional[str]:
        if frame and frame != self.settings.frame_id:
            return (f"{what} in frame {frame!r}, expected {self.settings.frame_id!r} "
                    "(no tf2 lookup: send poses in the planning frame)")
        return None

    def _no_graph_reason(self) -> tuple[str, str]:
        if self._map is None:
            return NO_MAP, "no map received yet (publish /map or set map_yaml)"
        if self._beacons is None:
            return NO_BEACONS, "no beacons received yet (publish /beacons or set beacons_yaml / beacons)"
        status = self.keeper.status()
        if not status.idle:
            return ROADMAP_BUILDING, (f"the first roadmap is being built ({status.phase}, "
                                      f"{status.build_elapsed_s:.1f} s so far)")
        return ROADMAP_FAILED, f"no roadmap: the last build failed ({status.last_error})"

    # ------------------------------------------------------------- parameters
    def update_parameters(self, changes: Mapping[str, Any]) -> ParameterUpdate:
        """Apply a run-time parameter change as a whole, or reject it.

        Search parameters, ``default_start_covariance`` and the node's
        settings apply from the next request; ``motion.*``, ``range.*`` and
        ``roadmap.*`` rebuild the roadmap; ``map_yaml``, ``beacons_yaml`` and
        ``beacons`` load the new world source (the empty value loads nothing).

        Raises
        ------
        ValueError
            With the reason (unknown or read-only name, bad value, unreadable
            file); nothing is changed then.
        """
        changes = {key: _plain(value) for key, value in changes.items()}
        with self._lock:
            for key, value in changes.items():
                if key in READ_ONLY_PARAMETERS and value != self._params.get(key):
                    raise ValueError(f"{key}: read-only after start-up (restart the node to change it)")
            candidate = planner_parameters({**self._params, **changes})
            settings = planner_settings_from(candidate)
            changed = {key for key in changes if not _equal_values(candidate[key], self._params.get(key))}
            source_changes = {key for key in changed if key in WORLD_SOURCE_PARAMETERS}
            occupancy_map, beacons = self._load_sources(settings, only=source_changes)
            model_changed = any(key.startswith(MODEL_PREFIXES) for key in changed)
            self._params = candidate
            self.settings = settings
            world_changed = False
            if occupancy_map is not None and not (self._map is not None and _same_map(self._map, occupancy_map)):
                self._map, world_changed = occupancy_map, True
            if beacons is not None:
                self._beacons, self._beacon_ids = beacons
                world_changed = True
            generation = self._request_build_locked() if (model_changed or world_changed) else None
            loaded = tuple(sorted(source_changes))
        return ParameterUpdate(tuple(sorted(changed)), generation, loaded)

    # ------------------------------------------------------------- internals
    def _load_sources(self, settings: PlannerSettings, force: bool = False, only=frozenset()):
        """Map and beacons named by the parameters (None where nothing is to be loaded)."""
        occupancy_map = beacons = None
        if settings.map_yaml and (force or "map_yaml" in only):
            path = resolve_config_path(settings.map_yaml)
            try:
                occupancy_map = dataclasses.replace(load_map_yaml(path), frame_id=settings.frame_id)
            except (OSError, ValueError) as error:
                raise ValueError(f"map_yaml: cannot load {path}: {error}") from None
        if settings.beacons_yaml and (force or "beacons_yaml" in only):
            path = resolve_config_path(settings.beacons_yaml)
            try:
                ids, xy = load_beacons_yaml(path)
            except (OSError, ValueError) as error:
                raise ValueError(f"beacons_yaml: cannot load {path}: {error}") from None
            if len(xy) == 0:
                raise ValueError(f"beacons_yaml: {path} holds no beacons")
            beacons = (np.asarray(xy, float).reshape(-1, 2), tuple(int(i) for i in ids))
        elif len(settings.beacons) and (force or "beacons" in only):
            beacons = (settings.beacons.copy(), tuple(range(len(settings.beacons))))
        return occupancy_map, beacons

    def _request_build_locked(self) -> Optional[int]:
        if self._map is None or self._beacons is None:
            return None
        inputs = WorldInputs(self._map, self._beacons, self._beacon_ids, model_parameters(self._params))
        return self.keeper.request(inputs)

    def _graph_event(self, event: GraphEvent) -> None:
        level = {"failed": "error", "progress": "debug"}.get(event.kind, "info")
        if event.kind == "progress" and self.keeper.status().build_elapsed_s >= LONG_BUILD_S:
            level = "info"
        self._log(level, event.message)
        self._on_graph_event(event)


#: A build running this long [s] has its phases logged at info level.
LONG_BUILD_S = 1.0



def _equal_values(a: Any, b: Any) -> bool:
    if isinstance(a, list) or isinstance(b, list):
        try:
            return list(a) == list(b)
        except TypeError:
            return False
    return a == b and type(a) is type(b)


__all__ = [
    "Belief", "Graph", "GraphEvent", "GraphKeeper", "INACTIVE", "INTERNAL_ERROR", "INVALID_FRAME",
    "INVALID_PLANNER", "KeeperStatus", "QUERY_TRIGGERS",
    "NO_BEACONS", "NO_BELIEF", "NO_MAP", "OK", "PLANNER_DEFAULTS", "ParameterUpdate", "PlanOutcome",
    "PlanRequest", "PlannerState", "PlannerSettings", "READ_ONLY_PARAMETERS", "ROADMAP_BUILDING",
    "ROADMAP_FAILED", "TRIGGERS", "WorldInputs", "arrival_times", "beacons_from_flat_list",
    "build_belief_planner", "model_parameters", "planner_settings_from",
]
