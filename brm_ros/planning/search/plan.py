"""A plan: the path through the query graph and the belief predicted along it (and its step-by-step rollout)."""
from __future__ import annotations

from dataclasses import dataclass

from typing import Optional

import numpy as np

from brm_ros.core import ekf
from brm_ros.planning.search import compiled_search
from brm_ros.planning.search.measures import Measure
from brm_ros.planning.search.propagation import Drive, drive_by_transfer
from brm_ros.planning.roadmap.query import Query, turn_onto_edges
from brm_ros.planning.roadmap.turns import turn_steps


@dataclass
class Plan:
    """A path through the query graph with the predicted belief at every waypoint.

    Attributes
    ----------
    method : str
    nodes : list of int
        Query node ids, start first, goal last (the query's numbering: roadmap
        nodes, then the start and the goal; see :class:`~brm_ros.planning.roadmap.query.Query`).
    edges : list of int
        Query edge ids, one per leg.
    waypoints : ndarray, shape (K, 3)
        Mean poses (x [m], y [m], θ [rad], map frame): the start pose, then each
        node with the heading of arrival.
    covariances : ndarray, shape (K, 3, 3)
        Predicted covariance of (x, y, θ) on arrival at each waypoint
        [m², m², rad²] (Σ0 first).
    uncertainty : ndarray, shape (K,)
        The search's measure of each covariance (by default the trace of the
        full 3 × 3, m² + rad²; :attr:`position_sigma` is the σ in metres).
    length_m : float
        Path length [m].
    expansions : int
        Nodes popped from the queue.
    search_s : float
        Search time, seconds.
    complete : bool
        False when ``exact`` stopped at its label budget or time limit and
        returns the best plan found so far, or ``bounded`` returns its beam
        run's plan after the label budget (not proven the shortest).
    stop_reason : str
        Why an incomplete search stopped (``LABEL_BUDGET`` or ``TIMEOUT``), else "".
    labels_created, labels_pruned : int
        ``exact`` and ``bounded``: labels stored / dropped (dominated, over a
        bound, or cut by the lower bound); :attr:`labels` is the first.
    max_collision_probability : float
        The bound δ the plan was searched under (1.0: none).
    max_position_sigma : float or None
        ``bounded``: the bound S [m] on σ after every EKF step (None: none).
    peak_sigma : float or None
        ``bounded``: the largest σ = √tr Σxy after any EKF step of the plan
        [m], start included, as the search checked it.
    length_lower_bound_m : float or None
        ``bounded``: no path that keeps the bound is shorter [m] (proven; equal
        to :attr:`length_m` when ``complete``, less when the beam run's plan is
        returned after the label budget).
    """

    method: str
    nodes: list
    edges: list
    waypoints: np.ndarray
    covariances: np.ndarray
    uncertainty: np.ndarray
    length_m: float
    expansions: int
    search_s: float
    complete: bool = True
    stop_reason: str = ""
    labels_created: int = 0
    labels_pruned: int = 0
    max_collision_probability: float = 1.0
    max_position_sigma: Optional[float] = None
    peak_sigma: Optional[float] = None
    length_lower_bound_m: Optional[float] = None

    @property
    def goal_covariance(self) -> np.ndarray:
        """Σ on arrival at the goal [m², m², rad²]. Shape (3, 3)."""
        return self.covariances[-1]

    @property
    def labels(self) -> int:
        """Labels the search stored (``exact``, ``bounded``; 0 for the one-label searches)."""
        return int(self.labels_created)

    @property
    def goal_uncertainty(self) -> float:
        """The search's measure at the goal (trace of the 3 × 3 by default: m² + rad²)."""
        return float(self.uncertainty[-1])

    @property
    def position_sigma(self) -> np.ndarray:
        """σ = √tr Σxy at each waypoint [m] (what the README and figures call σ). Shape (K,)."""
        return np.sqrt(self.covariances[:, 0, 0] + self.covariances[:, 1, 1])

    @property
    def goal_sigma(self) -> float:
        """σ = √tr Σxy at the goal [m]."""
        return float(self.position_sigma[-1])

    def summary(self) -> str:
        """One line a person reads: method, length, waypoints, goal σ, search time."""
        state = "" if self.complete else f", incomplete ({self.stop_reason})"
        if not self.complete and self.length_lower_bound_m is not None:
            state = f", incomplete ({self.stop_reason}; no path keeping the bound is shorter than " \
                    f"{self.length_lower_bound_m:.2f} m)"
        return (f"{self.method}: {self.length_m:.2f} m, {len(self.waypoints)} waypoints, goal σ "
                f"{self.goal_sigma:.3f} m, search {self.search_s * 1e3:.1f} ms{state}")

    def __repr__(self) -> str:
        return f"Plan({self.summary()})"


def plan_steps(query: Query, plan: Plan) -> list[dict]:
    """Every EKF step along a plan, one continuous trajectory, with what is needed to re-run the filter.

    From the requested start pose: at each waypoint the turn in place onto the
    next edge (:mod:`brm_ros.planning.roadmap.turns`: steps with D = C = 0, a sweep
    after each when the turn takes sweeps), then the edge's straight steps.
    Every step's ``pose_before`` is the previous step's ``pose_after``.

    Returns
    -------
    list of dict
        Per step: ``leg`` (index into the plan's edges), ``kind`` (``turn`` or
        ``drive``), ``pose_before``, ``control`` (D, C, T), ``pose_after``,
        ``G``, ``R``, ``M``, ``sweep`` (whether a UWB sweep follows the step:
        every drive step, the steps of a turn that takes sweeps),
        ``visible_beacons`` (ids of the beacons read in that sweep) and
        ``covariance`` (after the step), as lists.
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
                   "sweep": bool(turn.reads[t]), "visible": sweep_visible if turn.reads[t] else no_beacon,
                   "covariance": covariance}
        store, run = query.edge_steps(edge)
        for t in range(run.start, run.stop):
            covariance = ekf.covariance_step(covariance, store.G[t], store.R[t], store.M[t])
            yield {"leg": leg, "kind": "drive", "pose_before": store.states_before[t],
                   "control": store.controls[t], "pose_after": store.states_after[t], "G": store.G[t],
                   "R": store.R[t], "M": store.M[t], "sweep": True, "visible": store.visible[t],
                   "covariance": covariance}
        heading = edge_heading


def edge_between(query: Query, source: int, target: int) -> int:
    ids, targets = query.out_edges(source)
    return int(ids[np.flatnonzero(targets == target)[0]])


def follow_path(query: Query, nodes: tuple[int, ...], start_covariance: np.ndarray, measure: Measure,
                method: str, expansions: int, search_s: float, drive: Drive = drive_by_transfer,
                compiled: bool = False, edges: Optional[np.ndarray] = None) -> Plan:
    """Propagate the belief along a node path (turn at each node, then the edge) and package it as a :class:`Plan`.

    ``compiled`` (transfer drives only): the compiled kernels of
    :mod:`brm_ros.planning.search.compiled_search`, the arithmetic of the compiled
    search; else this numpy reference. ``edges``: the path's edge ids when the
    search has them (else looked up between consecutive nodes).
    """
    if edges is None:
        edges = [edge_between(query, a, b) for a, b in zip(nodes[:-1], nodes[1:])]
    else:
        edges = np.asarray(edges, np.int64).tolist()
    edge_ids = np.array(edges, np.int64)
    headings = query.headings(edge_ids)
    positions = np.array([query.position(n) for n in nodes[1:]]).reshape(-1, 2)
    waypoints = np.vstack([query.start_pose[None], np.column_stack([positions, headings])])
    if compiled and drive is drive_by_transfer:
        covariances = compiled_search.follow(query, nodes, edge_ids, start_covariance)
    else:
        covariances = [np.asarray(start_covariance, float)]
        for a, edge, heading_in in zip(nodes[:-1], edges, waypoints[:-1, 2]):
            edge_id = np.array([edge])
            turned = turn_onto_edges(query, edge_id, np.array([a]), covariances[-1][None], np.array([heading_in]))
            covariances.append(drive(query, edge_id, turned)[0])
        covariances = np.array(covariances)
    length = float(query.edge_lengths(edge_ids).sum()) if edges else 0.0
    return Plan(method, list(nodes), edges, waypoints, covariances, measure(covariances), length, expansions,
                search_s)


__all__ = ["Plan", "edge_between", "follow_path", "plan_steps", "step_covariances"]
