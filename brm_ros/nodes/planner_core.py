"""The ``brm_planner`` node's state machine, without ROS.

Everything the node decides lives here so that it can be tested without a ROS
graph; :mod:`brm_ros.nodes.planner_node` only converts messages and calls in.

* **Parameters** (declared in :data:`brm_ros.parameters.PLANNER`, validated by
  :func:`~brm_ros.nodes.planner_settings.planner_settings_from`):
  :meth:`PlannerCore.update_parameters` applies a run-time change
  atomically or rejects it with a reason.
* **Graph lifecycle** (:class:`GraphKeeper`): the roadmap is rebuilt in one
  background thread whenever the map, the beacons or a model/roadmap
  parameter change. Requests that arrive during a build coalesce (the latest
  wins; the ones in between are never built). A finished build is swapped in
  by replacing one reference under a lock, so a planning call that already
  holds the previous :class:`Graph` finishes on it, consistently.
* **Requests and replanning** (:class:`PlannerCore`): which start belief a
  request uses, which failure code it gets, and when a topic-driven replan is
  due (new goal, new graph, new belief).

Failure codes (``PlanOutcome.code``) are those of
:class:`~brm_ros.planning.roadmap.PlanningError` (``START_OUTSIDE_MAP``,
``START_OCCUPIED``, ``GOAL_OUTSIDE_MAP``, ``GOAL_OCCUPIED``, ``NO_VALID_PATH``,
``TIMEOUT``, ``INVALID_START_COVARIANCE``, ``INVALID_POSE``) and the node's
own :data:`NO_MAP`, :data:`NO_BEACONS`, :data:`ROADMAP_BUILDING`,
:data:`ROADMAP_FAILED`, :data:`NO_BELIEF`, :data:`INVALID_FRAME` and
:data:`INTERNAL_ERROR`.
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

from brm_ros.core.motion_model import wrap_angle
from brm_ros.core.validation import covariance_array, finite_array
from brm_ros.nodes.planner_settings import (MODEL_PREFIXES, PLANNER_DEFAULTS, READ_ONLY_PARAMETERS,
                                            WORLD_SOURCE_PARAMETERS, PlannerSettings, beacons_from_flat_list,
                                            model_parameters, planner_parameters, planner_settings_from)
from brm_ros.nodes.planner_settings import plain as _plain
from brm_ros.planning.beacons import load_beacons_yaml
from brm_ros.planning.incremental import update_beacons, update_map
from brm_ros.planning.monitoring import Deviation, plan_deviation
from brm_ros.planning.occupancy_map import OccupancyMap, load_map_yaml
from brm_ros.planning.planner import BeliefPlanner, SearchParams, world_from_parameters
from brm_ros.planning.roadmap import PlanningError, RoadmapParams
from brm_ros.planning.search import Plan
from brm_ros.sim.settings import resolve_config_path

# --------------------------------------------------------------------------- failure codes
#: No map received (``/map``) or loaded (``map_yaml``) yet.
NO_MAP = "NO_MAP"
#: A map but no beacons yet (``/beacons``, ``beacons_yaml`` or ``beacons``).
NO_BEACONS = "NO_BEACONS"
#: Map and beacons are known but the first roadmap is still being built.
ROADMAP_BUILDING = "ROADMAP_BUILDING"
#: Every roadmap build so far failed (the message says why).
ROADMAP_FAILED = "ROADMAP_FAILED"
#: The request starts "from the current belief" but none was received.
NO_BELIEF = "NO_BELIEF"
#: A pose in a frame other than ``frame_id`` (there is no tf2 lookup).
INVALID_FRAME = "INVALID_FRAME"
#: A bug, reported instead of crashing the node.
INTERNAL_ERROR = "INTERNAL_ERROR"
#: ``PlanOutcome.code`` of a plan.
OK = "OK"

#: What caused a plan: a ``~/plan`` service call, a ``/goal_pose``, a new
#: roadmap with an active goal, or a new belief with ``replan_on_belief``.
TRIGGERS = ("service", "goal", "roadmap", "belief")

# --------------------------------------------------------------------------- parameters
# Declared in brm_ros.parameters; validated in brm_ros.nodes.planner_settings (re-exported here).


# --------------------------------------------------------------------------- world and graph
@dataclass(frozen=True)
class WorldInputs:
    """What one roadmap is built from.

    Attributes
    ----------
    occupancy_map : OccupancyMap
    beacons : ndarray, shape (B, 2)
    beacon_ids : tuple of int
    model : dict
        The ``motion.*``, ``range.*`` and ``roadmap.*`` parameters.
    """

    occupancy_map: OccupancyMap
    beacons: np.ndarray
    beacon_ids: tuple
    model: dict

    def describe(self) -> str:
        grid = self.occupancy_map
        return (f"{self.model.get('roadmap.samples')} samples on a {grid.width}x{grid.height} map at "
                f"{grid.resolution:g} m with {len(self.beacons)} beacons")


def build_belief_planner(inputs: WorldInputs, progress: Optional[Callable[[str, float], None]] = None,
                         previous: Optional["Graph"] = None) -> BeliefPlanner:
    """Build the roadmap of ``inputs`` exactly as ``brm-plan`` does (same parameters, same seed).

    With the ``previous`` graph built from the same model parameters, a map or
    beacon change is applied incrementally (:mod:`brm_ros.planning.incremental`):
    only the affected tiles, edges and transfers are recomputed, and the result
    is the graph a full build would give, bit for bit.
    """
    if previous is not None and previous.inputs.model == inputs.model:
        clock = time.perf_counter()
        roadmap = previous.planner.roadmap
        if not _same_map(previous.inputs.occupancy_map, inputs.occupancy_map):
            roadmap, _ = update_map(roadmap, inputs.occupancy_map)
        if progress is not None:
            progress("map", 0.5)
        if (previous.inputs.beacon_ids != tuple(inputs.beacon_ids)
                or not np.array_equal(previous.inputs.beacons, inputs.beacons)):
            roadmap, _ = update_beacons(roadmap, inputs.beacons, inputs.beacon_ids)
        if progress is not None:
            progress("beacons", 1.0)
        return BeliefPlanner(roadmap, previous.planner.search, time.perf_counter() - clock)
    world = world_from_parameters(inputs.occupancy_map, inputs.beacons, inputs.model,
                                  beacon_ids=inputs.beacon_ids)
    return BeliefPlanner.build(world, RoadmapParams.from_parameters(inputs.model), progress=progress)


#: The default builder can start from the previous graph (the keeper passes it).
build_belief_planner.incremental = True


#: ``build(inputs, progress) -> BeliefPlanner``.
Builder = Callable[[WorldInputs, Callable[[str, float], None]], BeliefPlanner]


@dataclass(frozen=True)
class Graph:
    """A consistent, immutable roadmap: never modified once swapped in.

    Attributes
    ----------
    planner : BeliefPlanner
    inputs : WorldInputs
        What it was built from.
    generation : int
        Number of the rebuild request it answers (increasing).
    build_s : float
    """

    planner: BeliefPlanner
    inputs: WorldInputs
    generation: int
    build_s: float


@dataclass(frozen=True)
class GraphEvent:
    """Something the build thread reports.

    Attributes
    ----------
    kind : str
        ``started``, ``progress``, ``ready`` (swapped in) or ``failed``.
    generation : int
        The build request concerned.
    message : str
        A log line.
    graph : Graph, optional
        For ``ready``.
    """

    kind: str
    generation: int
    message: str
    graph: Optional[Graph] = None


@dataclass(frozen=True)
class KeeperStatus:
    """Snapshot of a :class:`GraphKeeper`.

    Attributes
    ----------
    generation : int or None
        Of the graph in use.
    building : int or None
        Generation being built.
    pending : int or None
        Generation waiting for the running build.
    requested : int
        Latest generation requested.
    coalesced : int
        Requests superseded before they were built.
    phase : str
        Last build phase reported.
    build_elapsed_s : float
        Of the running build (0 when idle).
    last_error : str
        Of the latest failed build ("" if the latest build succeeded).
    """

    generation: Optional[int]
    building: Optional[int]
    pending: Optional[int]
    requested: int
    coalesced: int
    phase: str
    build_elapsed_s: float
    last_error: str

    @property
    def idle(self) -> bool:
        return self.building is None and self.pending is None


class _BuildCancelled(Exception):
    """Raised from the progress callback to abandon a build at close."""


class GraphKeeper:
    """The current roadmap and the background thread that rebuilds it.

    Parameters
    ----------
    build : callable
        ``build(inputs, progress) -> BeliefPlanner``.
    on_event : callable, optional
        ``on_event(GraphEvent)``, called from the build thread (keep it short).
    clock : callable
        Monotonic seconds.

    Notes
    -----
    One worker thread builds one request at a time. :meth:`request` while a
    build runs only replaces the *pending* request, so any number of requests
    during a build cost one more build (the latest). The running build is not
    interrupted: when it completes it is swapped in (it is newer than the
    graph in use), then the pending one is built. A failed build leaves the
    previous graph in use.
    """

    def __init__(self, build: Builder = build_belief_planner,
                 on_event: Optional[Callable[[GraphEvent], None]] = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._build = build
        self._on_event = on_event or (lambda event: None)
        self._clock = clock
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._current: Optional[Graph] = None
        self._pending: Optional[tuple[int, WorldInputs]] = None
        self._building: Optional[int] = None
        self._build_started = 0.0
        self._phase = ""
        self._requested = 0
        self._coalesced = 0
        self._last_error = ""
        self._closed = False
        self._thread: Optional[threading.Thread] = None

    @property
    def current(self) -> Optional[Graph]:
        """The graph in use (one reference read: safe from any thread)."""
        return self._current

    def request(self, inputs: WorldInputs) -> int:
        """Ask for a roadmap of ``inputs``; returns its generation number.

        Raises
        ------
        RuntimeError
            After :meth:`close`.
        """
        with self._lock:
            if self._closed:
                raise RuntimeError("GraphKeeper is closed")
            self._requested += 1
            if self._pending is not None:
                self._coalesced += 1
            self._pending = (self._requested, inputs)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="brm_planner_roadmap", daemon=True)
                self._thread.start()
            self._changed.notify_all()
            return self._requested

    def status(self) -> KeeperStatus:
        with self._lock:
            return KeeperStatus(
                generation=None if self._current is None else self._current.generation,
                building=self._building,
                pending=None if self._pending is None else self._pending[0],
                requested=self._requested,
                coalesced=self._coalesced,
                phase=self._phase,
                build_elapsed_s=(self._clock() - self._build_started) if self._building is not None else 0.0,
                last_error=self._last_error,
            )

    def wait_until_idle(self, timeout: Optional[float] = None) -> bool:
        """Block until no build runs or waits; False on timeout."""
        with self._lock:
            return self._changed.wait_for(lambda: self._building is None and self._pending is None, timeout)

    def close(self, timeout: Optional[float] = 10.0) -> None:
        """Stop the worker: a pending request is dropped, a running build abandoned at its next phase."""
        with self._lock:
            self._closed = True
            self._pending = None
            self._changed.notify_all()
            thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)

    # ------------------------------------------------------------- worker
    def _emit(self, event: GraphEvent) -> None:
        try:
            self._on_event(event)
        except Exception:  # noqa: BLE001 - a faulty listener must not stop the builds
            pass

    def _run(self) -> None:
        while True:
            with self._lock:
                self._changed.wait_for(lambda: self._closed or self._pending is not None)
                if self._closed:
                    return
                generation, inputs = self._pending
                self._pending = None
                self._building = generation
                self._build_started = self._clock()
                self._phase = "start"
            self._emit(GraphEvent("started", generation, f"roadmap #{generation}: building {inputs.describe()}"))

            def progress(phase: str, fraction: float, generation=generation) -> None:
                with self._lock:
                    if self._closed:
                        raise _BuildCancelled()
                    self._phase = phase
                    elapsed = self._clock() - self._build_started
                self._emit(GraphEvent("progress", generation,
                                      f"roadmap #{generation}: {phase} done ({fraction:.0%}) after {elapsed:.2f} s"))

            try:
                if getattr(self._build, "incremental", False):
                    planner = self._build(inputs, progress, previous=self._current)
                else:
                    planner = self._build(inputs, progress)
            except _BuildCancelled:
                return
            except Exception as error:  # noqa: BLE001 - reported, the previous graph stays in use
                with self._lock:
                    self._building = None
                    self._last_error = f"{type(error).__name__}: {error}"
                    self._changed.notify_all()
                    closed = self._closed
                if not closed:
                    self._emit(GraphEvent("failed", generation,
                                          f"roadmap #{generation} failed, keeping the previous roadmap: "
                                          f"{self._last_error}"))
                continue
            with self._lock:
                build_s = self._clock() - self._build_started
                graph = Graph(planner, inputs, generation, build_s)
                if self._closed:
                    self._building = None
                    self._changed.notify_all()
                    return
                self._current = graph
                self._building = None
                self._last_error = ""
                waiting = self._pending is not None
                self._changed.notify_all()
            roadmap = planner.roadmap
            self._emit(GraphEvent(
                "ready", generation,
                f"roadmap #{generation} in use: {roadmap.node_count} nodes, {roadmap.edge_count} directed edges, "
                f"built in {build_s:.2f} s" + ("; a newer request is waiting" if waiting else ""), graph))


# --------------------------------------------------------------------------- requests and outcomes
@dataclass(frozen=True)
class Belief:
    """A Gaussian belief over (x, y, θ)."""

    mean: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True)
class PlanRequest:
    """One planning request.

    Attributes
    ----------
    trigger : str
        One of :data:`TRIGGERS`.
    goal_xy : ndarray, shape (2,)
    goal_frame : str
        "" means ``frame_id``.
    start_pose : ndarray, shape (3,), optional
        None: start from the current belief (mean and covariance).
    start_frame : str
        Frame of ``start_pose`` ("" means ``frame_id``).
    """

    trigger: str
    goal_xy: np.ndarray
    goal_frame: str = ""
    start_pose: Optional[np.ndarray] = None
    start_frame: str = ""


@dataclass(frozen=True)
class PlanOutcome:
    """The answer to a :class:`PlanRequest`: a plan, or a failure code and reason.

    Attributes
    ----------
    trigger : str
    code : str
        :data:`OK` or a failure code (module docstring).
    message : str
        One line for the log and ``/diagnostics``.
    plan : Plan, optional
    arrival_s : ndarray, shape (K,), optional
        Expected time of arrival at each waypoint after the start [s].
    start_pose, start_covariance : ndarray, optional
        The start belief used.
    start_source : str
        ``belief`` or ``default_start_covariance``.
    generation : int, optional
        Of the graph used.
    planning_s : float
        Attaching start and goal plus the search.
    search : SearchParams, optional
    """

    trigger: str
    code: str
    message: str
    plan: Optional[Plan] = None
    arrival_s: Optional[np.ndarray] = None
    start_pose: Optional[np.ndarray] = None
    start_covariance: Optional[np.ndarray] = None
    start_source: str = ""
    generation: Optional[int] = None
    planning_s: float = 0.0
    search: Optional[SearchParams] = None

    @property
    def ok(self) -> bool:
        return self.code == OK

    def summary(self) -> str:
        """The one log line of this outcome."""
        if not self.ok:
            return f"plan ({self.trigger}) failed [{self.code}]: {self.message}"
        plan = self.plan
        return (f"plan ({self.trigger}) {plan.method}: {len(plan.waypoints)} waypoints, {plan.length_m:.2f} m, "
                f"goal {self.search.measure} {plan.goal_uncertainty:.4g}, {self.planning_s * 1e3:.1f} ms "
                f"on roadmap #{self.generation}")

    def diagnostic_values(self) -> dict:
        """Key/values for the ``/diagnostics`` status."""
        values: dict = {"code": self.code, "trigger": self.trigger}
        if self.generation is not None:
            values["roadmap"] = self.generation
        if not self.ok:
            values["reason"] = self.message
            return values
        plan = self.plan
        sigma_x, sigma_y = np.sqrt(np.maximum(np.diag(plan.goal_covariance)[:2], 0.0))
        values.update({
            "method": plan.method,
            "measure": f"{self.search.measure} ({self.search.measure_block})",
            "start_covariance": self.start_source,
            "waypoints": len(plan.waypoints),
            "length_m": float(plan.length_m),
            "duration_s": float(self.arrival_s[-1]),
            "goal_uncertainty": float(plan.goal_uncertainty),
            "goal_sigma_x_m": float(sigma_x),
            "goal_sigma_y_m": float(sigma_y),
            "planning_ms": self.planning_s * 1e3,
            "search_ms": plan.search_s * 1e3,
            "expansions": int(plan.expansions),
        })
        return values


def arrival_times(waypoints: np.ndarray, nominal_speed: float, nominal_turn_rate: float = 0.0) -> np.ndarray:
    """Expected arrival time at each waypoint when driving at a nominal speed.

    Parameters
    ----------
    waypoints : array_like, shape (K, 3)
        ``[x, y, θ]``; θ of a waypoint is the heading on arrival (the start's is its own).
    nominal_speed : float
        [m/s], > 0.
    nominal_turn_rate : float
        [rad/s]; turning in place from one heading to the next takes
        ``|Δθ| / nominal_turn_rate`` (0: turns take no time).

    Returns
    -------
    ndarray, shape (K,)
        Seconds after the start, ``0`` first, non-decreasing.
    """
    waypoints = finite_array("waypoints", waypoints, trailing_shape=(3,)).reshape(-1, 3)
    if not nominal_speed > 0:
        raise ValueError(f"nominal_speed: must be > 0, got {nominal_speed!r}")
    if len(waypoints) == 0:
        return np.zeros(0)
    legs = np.linalg.norm(np.diff(waypoints[:, :2], axis=0), axis=1) / nominal_speed
    if nominal_turn_rate > 0:
        legs = legs + np.abs(wrap_angle(np.diff(waypoints[:, 2]))) / nominal_turn_rate
    return np.concatenate([[0.0], np.cumsum(legs)])


#: ``log(level, message)`` with level ``debug``, ``info``, ``warning`` or ``error``.
Log = Callable[[str, str], None]


@dataclass(frozen=True)
class ParameterUpdate:
    """What an accepted parameter change did."""

    names: tuple
    rebuild_generation: Optional[int] = None
    loaded: tuple = ()


class PlannerCore:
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
        self._last_topic_plan = -math.inf
        self._active_plan: Optional[Plan] = None     # last topic-driven plan, for the replan gates
        self.last_deviation: Optional[Deviation] = None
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
            if self._goal is None:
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
            self._last_topic_plan = self._clock()
        return PlanRequest("goal", goal_xy, goal_frame=goal_frame)

    def on_graph_ready(self) -> Optional[PlanRequest]:
        """After a swap: replan the active goal on the new roadmap (None without a goal)."""
        with self._lock:
            if self._goal is None:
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

    def _plan(self, request: PlanRequest) -> PlanOutcome:
        trigger = request.trigger
        graph = self.keeper.current
        with self._lock:
            settings = self.settings
            belief = self._belief
            problem = (self._frame_problem(request.goal_frame, "goal")
                       or (None if request.start_pose is None else self._frame_problem(request.start_frame, "start")))
            if problem is not None:
                return PlanOutcome(trigger, INVALID_FRAME, problem)
            if graph is None:
                code, message = self._no_graph_reason()
                return PlanOutcome(trigger, code, message)
            if request.start_pose is None:
                if belief is None:
                    if trigger != "service":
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
                if near_belief:
                    start_covariance, source = belief.covariance, "belief"
                else:
                    start_covariance, source = settings.default_start_covariance, "default_start_covariance"
        goal_xy = np.asarray(request.goal_xy, float).reshape(-1)[:2]
        if goal_xy.size != 2 or not np.all(np.isfinite(goal_xy)):
            return PlanOutcome(trigger, "INVALID_POSE", f"goal: must be finite, got {goal_xy.tolist()}",
                               generation=graph.generation)
        search = settings.search
        limit = search.max_planning_time
        clock = time.perf_counter()
        try:
            query = graph.planner.attach(start_pose, goal_xy)
            remaining = limit - (time.perf_counter() - clock) if limit > 0 else 0.0
            if limit > 0 and remaining <= 0:
                raise PlanningError("TIMEOUT", "attaching start and goal took longer than max_planning_time")
            plan = graph.planner.plan(start_pose, goal_xy, start_covariance, method=search.method,
                                      measure=search.measure, block=search.measure_block, search=search,
                                      max_planning_time=remaining, query=query)
        except PlanningError as error:
            return PlanOutcome(trigger, error.code, error.detail, generation=graph.generation,
                               planning_s=time.perf_counter() - clock, search=search,
                               start_pose=start_pose, start_covariance=start_covariance, start_source=source)
        planning_s = time.perf_counter() - clock
        if limit > 0 and planning_s > limit:
            return PlanOutcome(trigger, "TIMEOUT", f"planning took {planning_s:.3f} s > max_planning_time {limit} s",
                               generation=graph.generation, planning_s=planning_s, search=search)
        arrival = arrival_times(plan.waypoints, settings.nominal_speed, settings.nominal_turn_rate)
        if trigger != "service":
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


def _same_map(a: OccupancyMap, b: OccupancyMap) -> bool:
    """Same grid, placement and frame. ``nav_msgs/MapMetaData.resolution`` is
    float32 on the wire, so a map loaded from a file (0.05) and the same map
    received on ``/map`` (0.05000000074505806) are the same map."""
    return (math.isclose(a.resolution, b.resolution, rel_tol=1e-6)
            and np.allclose(a.origin, b.origin, rtol=0.0, atol=1e-9) and a.frame_id == b.frame_id
            and a.data.shape == b.data.shape and np.array_equal(a.data, b.data))


def _equal_values(a: Any, b: Any) -> bool:
    if isinstance(a, list) or isinstance(b, list):
        try:
            return list(a) == list(b)
        except TypeError:
            return False
    return a == b and type(a) is type(b)


__all__ = [
    "Belief", "Graph", "GraphEvent", "GraphKeeper", "INTERNAL_ERROR", "INVALID_FRAME", "KeeperStatus",
    "NO_BEACONS", "NO_BELIEF", "NO_MAP", "OK", "PLANNER_DEFAULTS", "ParameterUpdate", "PlanOutcome",
    "PlanRequest", "PlannerCore", "PlannerSettings", "READ_ONLY_PARAMETERS", "ROADMAP_BUILDING",
    "ROADMAP_FAILED", "TRIGGERS", "WorldInputs", "arrival_times", "beacons_from_flat_list",
    "build_belief_planner", "model_parameters", "planner_settings_from",
]
