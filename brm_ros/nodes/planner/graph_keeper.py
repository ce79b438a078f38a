"""The planner node's graph lifecycle (no ROS): the roadmap rebuilt in one background thread, swapped atomically.

The roadmap is rebuilt whenever the map, the beacons or a model/roadmap
parameter change. Requests that arrive during a build coalesce (the latest
wins; the ones in between are never built). A finished build is swapped in by
replacing one reference under a lock, so a planning call that already holds
the previous :class:`Graph` finishes on it, consistently. Map and beacon
changes go through the incremental updates where they apply.
"""
from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Optional

import numpy as np

from brm_ros.planning.roadmap.incremental import update_beacons, update_map
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.planner import BeliefPlanner, world_from_parameters
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams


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
    beacon change is applied incrementally (:mod:`brm_ros.planning.roadmap.incremental`):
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
                                      f"roadmap #{generation}: {phase} ({fraction:.0%}) after {elapsed:.2f} s"))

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



def _same_map(a: OccupancyMap, b: OccupancyMap) -> bool:
    """Same grid, placement and frame. ``nav_msgs/MapMetaData.resolution`` is
    float32 on the wire, so a map loaded from a file (0.05) and the same map
    received on ``/map`` (0.05000000074505806) are the same map."""
    return (math.isclose(a.resolution, b.resolution, rel_tol=1e-6)
            and np.allclose(a.origin, b.origin, rtol=0.0, atol=1e-9) and a.frame_id == b.frame_id
            and a.data.shape == b.data.shape and np.array_equal(a.data, b.data))
