"""How a search moves a belief along the query graph: turn at the node, then drive the edge.

``propagate`` functions take a batch of nodes with their labels' covariances
and arrival headings and return the belief after every out-edge of each; the
turn (:mod:`brm_ros.planning.roadmap.turns`) is common, the drive is either one
transfer application per edge (``drive_by_transfer``, the BRM) or the edge's
sequential EKF steps (``drive_by_ekf``, the paper's speed baseline).
"""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from brm_ros.core import ekf
from brm_ros.core.star_product import apply_scattering
from brm_ros.planning.search.collision_risk import QueryRisk, turns_admissible
from brm_ros.planning.roadmap.query import Query, turn_onto_edges
from brm_ros.planning.roadmap.turns import turn_angle, turn_step_count

#: ``propagate(query, nodes (w,), covariances (w, 3, 3), headings (w,)) ->
#: [(edge_ids (d,), targets (d,), covariances (d, 3, 3)), ...]``: the beliefs after
#: turning at each node (from its label's arrival heading) onto every out-edge and
#: driving it, for a batch of nodes at once.
Propagate = Callable[[Query, list, np.ndarray, np.ndarray], list]
#: ``drive(query, edge_ids (d,), covariances (d, 3, 3)) -> (d, 3, 3)``: Σ after each
#: edge's straight drive from Σ at its start (after the turn).
Drive = Callable[[Query, np.ndarray, np.ndarray], np.ndarray]


def _split(ids_per_node: list, targets_per_node: list, covariances: np.ndarray) -> list:
    bounds = np.cumsum([0] + [len(ids) for ids in ids_per_node])
    return [(ids, targets, covariances[bounds[i]:bounds[i + 1]])
            for i, (ids, targets) in enumerate(zip(ids_per_node, targets_per_node))]


def _out_edges_of(query: Query, nodes: list):
    pairs = [query.out_edges(node) for node in nodes]
    counts = [len(ids) for ids, _ in pairs]
    return [ids for ids, _ in pairs], [targets for _, targets in pairs], counts


def _expand(query: Query, nodes: list, covariances: np.ndarray, headings: np.ndarray, drive: "Drive",
            risk: Optional[QueryRisk] = None) -> list:
    """Turn onto every out-edge of each node and drive it; edges inadmissible under ``risk`` are left out."""
    ids, targets, counts = _out_edges_of(query, nodes)
    edge_ids = np.concatenate(ids) if ids else np.empty(0, np.int64)
    if edge_ids.size == 0:
        return _split(ids, targets, np.empty((0, 3, 3)))
    sources = np.repeat(np.asarray(nodes, np.int64), counts)
    turned = turn_onto_edges(query, edge_ids, sources, np.repeat(np.asarray(covariances), counts, axis=0),
                             np.repeat(np.asarray(headings, float), counts))
    if risk is not None and risk.active:
        keep = admissible(query, risk, edge_ids, sources, np.repeat(np.asarray(covariances), counts, axis=0),
                          np.repeat(np.asarray(headings, float), counts), turned)
        bounds = np.cumsum([0] + counts)
        ids = [i[keep[bounds[n]:bounds[n + 1]]] for n, i in enumerate(ids)]
        targets = [t[keep[bounds[n]:bounds[n + 1]]] for n, t in enumerate(targets)]
        edge_ids, turned = edge_ids[keep], turned[keep]
    return _split(ids, targets, drive(query, edge_ids, turned) if edge_ids.size else np.empty((0, 3, 3)))


def admissible(query: Query, risk: QueryRisk, edge_ids: np.ndarray, sources: np.ndarray, arrivals: np.ndarray,
               headings: np.ndarray, turned: np.ndarray) -> np.ndarray:
    """Mask of (turn at the source, then edge) moves that keep the collision bound. Shape (d,).

    Parameters
    ----------
    edge_ids, sources : ndarray of int, shape (d,)
    arrivals : ndarray, shape (d, 3, 3)
        Σ on arrival at the source (before the turn).
    headings : ndarray, shape (d,)
        Arrival headings.
    turned : ndarray, shape (d, 3, 3)
        Σ after the turn (:func:`~brm_ros.planning.roadmap.query.turn_onto_edges`).
    """
    if not risk.active or len(edge_ids) == 0:
        return np.ones(len(edge_ids), bool)
    roadmap = query.roadmap
    steps = turn_step_count(turn_angle(headings, query.headings(edge_ids)), roadmap.params.turn_step)
    positions = np.array([query.position(int(n)) for n in sources]).reshape(-1, 2)
    floor = max(roadmap.world.noise.down_floor, roadmap.world.noise.cross_floor) ** 2
    return risk.admissible(edge_ids, turned) & turns_admissible(risk, positions, arrivals, steps, floor)


def make_propagate(drive: "Drive", risk: Optional[QueryRisk] = None) -> Propagate:
    """The search's ``propagate`` for a way of driving edges and an optional collision bound.

    Inadmissible edges (from the belief after the turn at their start) do not
    exist for the search, which is how the bound enters ``brm``, ``brm-ekf``
    and ``minmax`` without touching their logic.
    """
    def propagate(query: Query, nodes: list, covariances: np.ndarray, headings: np.ndarray) -> list:
        return _expand(query, nodes, covariances, headings, drive, risk)

    return propagate


def drive_by_transfer(query: Query, edge_ids: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Σ after driving each edge from Σ at its start: one transfer application per edge. Shape (d, 3, 3)."""
    return apply_scattering(query.transfers(edge_ids), covariances, validate=False)


def _sequential_ekf(store, edges: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Run each edge's EKF steps from its start covariance, all edges advanced together."""
    lengths = store.lengths[edges]
    order = np.argsort(-lengths, kind="stable")           # longest first: active edges are a prefix
    offsets = store.offsets[edges][order]
    lengths = lengths[order]
    current = covariances[order].copy()
    for t in range(int(lengths[0]) if lengths.size else 0):
        active = int(np.count_nonzero(lengths > t))
        index = offsets[:active] + t
        current[:active] = ekf.covariance_step(current[:active], store.G[index], store.R[index], store.M[index])
    out = np.empty_like(current)
    out[order] = current
    return out


def drive_by_ekf(query: Query, edge_ids: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Σ after driving each edge by its sequential EKF steps (the paper's baseline). Shape (d, 3, 3)."""
    out = np.empty((edge_ids.size, 3, 3))
    base = edge_ids < query.roadmap.edge_count
    if base.any():
        out[base] = _sequential_ekf(query.roadmap.steps, edge_ids[base], covariances[base])
    if (~base).any():
        out[~base] = _sequential_ekf(query.extra_steps, edge_ids[~base] - query.roadmap.edge_count,
                                     covariances[~base])
    return out


def propagate_by_transfer(query: Query, nodes: list, covariances: np.ndarray, headings: np.ndarray) -> list:
    """Beliefs after every out-edge of each node: the turn, then one transfer application per edge."""
    return _expand(query, nodes, covariances, headings, drive_by_transfer)


def propagate_by_ekf(query: Query, nodes: list, covariances: np.ndarray, headings: np.ndarray) -> list:
    """Beliefs after every out-edge of each node by sequential EKF steps (the paper's baseline).

    Batched exactly like :func:`propagate_by_transfer` (the same turn; all
    out-edges of all nodes advance together, step by step), so that the two
    differ only in how an edge is driven.
    """
    return _expand(query, nodes, covariances, headings, drive_by_ekf)


__all__ = ["Drive", "Propagate", "admissible", "drive_by_ekf", "drive_by_transfer", "make_propagate", "propagate_by_ekf",
           "propagate_by_transfer"]
