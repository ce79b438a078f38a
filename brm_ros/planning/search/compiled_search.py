"""The label searches of :mod:`brm_ros.planning.search.label_search` (paper Alg. 2 and 3) as one compiled loop.

Why
---
The reference implementation (:func:`brm_ros.planning.search.label_search.label_search`)
is a Python queue loop around vectorised numpy calls; on a 2,000-node roadmap
it spends most of its time in interpreter and numpy call overhead, not in the
few hundred flops of one relaxation (turn, 3 × 3 scattering apply, measure).
Here the whole queue loop — pop, turn onto every out-edge, apply the edge's
transfer, compare the measure, push — runs in machine code over the roadmap's
CSR arrays and the contiguous (E, 6, 6) transfer array.

How it is fast
--------------
One expansion works on all of the node's candidates at once, in passes
without data-dependent branches, so that the CPU overlaps independent
candidates instead of waiting on one serial chain:

1. gather the out-edges with their turns, sorted by turn steps (the
   candidates still turning are a prefix);
2. turn them all, step by step (:func:`_kernels.label_loop.turn_batch`; a UWB sweep is a rank-2
   update: ranges do not observe heading, so (I + Σ M)⁻¹ Σ needs a 2 × 2
   inverse; a node with no beacon in range takes none);
3. drive each edge only as far as the measure needs (the x-y block for a
   position measure; :func:`_kernels.label_loop.drive`, all in registers);
4. compare in out-edge order, as the reference; a winner whose target is on
   the label's path is skipped (the reference skips those candidates before
   computing them: the same labels), the others take their Σ and a record.

Where the time goes at 20,000 nodes (paths of ~300 edges, each node
expanded ~3.6 times): "is this node on the label's path" is asked of winners
only, by jump pointers over the label records (:func:`_kernels.label_loop.on_path`,
O(log depth); walking the path to mark it cost ~40 % of the search there),
and the next node's edge block (its 6 × 6 transfers; 66 MB in all, more than
the last-level cache) is prefetched while the current one computes.

A plan's covariances (:func:`follow`) come from this kernel run on the path
alone, so they are bit for bit the labels the search compared.

Tool: numba (PyPI wheels, no compiler needed on a user's machine), with
``cache=True``: the first call after an install compiles the kernels once
(a few seconds) and caches them next to this module (or in
``NUMBA_CACHE_DIR``); later processes load them in milliseconds. Without
numba (or with ``BRM_ROS_DISABLE_JIT=1``) :func:`available` is False and the
searches use the Python reference, with the same answers.

Same answers as the reference
-----------------------------
The reference keeps the paper's FIFO order exactly (its "waves" only batch the
numpy calls; every expansion uses the node's label at the moment it is
popped), so a plain sequential FIFO loop is the same algorithm: the same
expansions in the same order, the same label updates (measure, then Alg. 3's
path maximum, exact ties to the shorter path), no node twice on a path, the
goal not expanded. Paths are snapshots, as the reference's tuples: every label
is an append-only record (node, parent record), so a node's path does not
change when an earlier node on it later takes a better label. The arithmetic
is the reference's formulas in a different evaluation order (covariances are
kept exactly symmetric, by their upper triangle), so covariances agree to
round-off (tested to 1e-12 relative), and plans are identical unless two
candidates tie to the last bits.

Scope: ``brm`` and ``minmax`` with the trace or determinant (any block) or
the largest eigenvalue of the position block, without a collision bound (its
tables are filled lazily in Python); everything else uses the reference.
"""
from __future__ import annotations

import threading
from typing import Callable, Optional

import numpy as np

from brm_ros.planning.roadmap import query_transfers

from brm_ros.planning import jit
from brm_ros.planning.roadmap.query import Query

#: Measure codes of the kernel (its ``kind`` argument; :func:`_kernels.label_loop.measure6`).
TRACE, DETERMINANT, MAX_EIGENVALUE = 0, 1, 2
_MEASURES = {"trace": TRACE, "determinant": DETERMINANT, "max_eigenvalue": MAX_EIGENVALUE}


def available() -> bool:
    """Whether the compiled search can be used (:func:`brm_ros.planning.jit.available`)."""
    return jit.available()


def _kernels():
    """The kernel module, imported on first use (it imports numba; :func:`available` first)."""
    from brm_ros.planning.search._kernels import label_loop
    return label_loop


def supports(measure: str, block: str) -> bool:
    """Whether the kernel computes this measure (the others fall back to the reference)."""
    if measure not in _MEASURES or block not in ("full", "position"):
        return False
    return not (measure == "max_eigenvalue" and block == "full")


def information_kinds(information: np.ndarray) -> np.ndarray:
    """How the kernels update by each M (:func:`_kernels.label_loop.sweep_update`): 0 zero, 1 x-y only, 2 general. Shape (N,).

    Parameters
    ----------
    information : ndarray, shape (N, 3, 3)
    """
    information = np.asarray(information, float)
    zero = ~np.any(information != 0.0, axis=(1, 2))
    planar = ~np.any(information[:, 2, :] != 0.0, axis=1) & ~np.any(information[:, :, 2] != 0.0, axis=1)
    return np.where(zero, 0, np.where(planar, 1, 2)).astype(np.int64)


def _noise_vector(world) -> np.ndarray:
    return np.array([world.noise.down_floor ** 2, world.noise.cross_floor ** 2, world.noise.turn_floor ** 2,
                     world.noise.turn_per_sqrt_radian ** 2])


def follow(query: Query, nodes, edges, start_covariance: np.ndarray) -> np.ndarray:
    """Σ on arrival at every node of a path (turns and drives) by the compiled search. Shape (K, 3, 3).

    The search kernel run on the path alone (a chain: one out-edge per node),
    so a plan's covariances are, bit for bit, the labels its search compared
    (:func:`brm_ros.planning.search.plan.follow_path` is the reference); one kernel
    to compile instead of two.
    """
    nodes = np.asarray(nodes, np.int64)
    edges = np.asarray(edges, np.int64)
    roadmap = query.roadmap
    legs = len(edges)
    information = query.sweep_information(nodes)
    no_extra = np.zeros(0, np.int64)
    covariance = _kernels().label_search(
        legs + 1, 0, legs, np.ascontiguousarray(start_covariance, float), float(query.start_pose[2]),
        np.append(np.arange(legs + 1), legs).astype(np.int64), np.arange(1, legs + 1, dtype=np.int64),
        np.ascontiguousarray(query.transfers(edges)), np.ascontiguousarray(query.headings(edges), float),
        np.ascontiguousarray(query.edge_lengths(edges), float), np.zeros(legs + 2, np.int64), no_extra, no_extra,
        np.zeros((0, 6, 6)), np.zeros(0), np.zeros(0), information, information_kinds(information),
        _noise_vector(roadmap.world), float(roadmap.params.turn_step), TRACE, 3, False)[3]
    covariance[0] = start_covariance
    return covariance


#: warm_up(notice=...) says it is compiling when loading takes longer than this [s] (a cached load: ~0.2 s).
NOTICE_AFTER_S = 1.0


def warm_up(notice: Optional[Callable[[str], None]] = None) -> bool:
    """Compile the kernels (or load them from numba's cache) now, so that no search pays for it.

    A first call after an install compiles for ~10 CPU-s on a 2-core machine
    (longer on a busy one); later processes load the cached machine code in
    ~0.2 s. The planner calls this when it builds a roadmap and before it
    starts a search's clock, so that ``max_planning_time`` measures searching,
    not compiling.

    Parameters
    ----------
    notice : callable, optional
        Told one line when the work takes longer than :data:`NOTICE_AFTER_S`
        (i.e. it compiles), so that a user is not left waiting in silence.

    Returns
    -------
    bool
        Whether the compiled search is available.
    """
    if _warm or not available():
        return available()
    if notice is None:
        _warm_up_now()
        return True
    done, failure = threading.Event(), []

    def work() -> None:
        try:
            _warm_up_now()
        except BaseException as error:  # noqa: BLE001 - re-raised in the caller's thread
            failure.append(error)
        finally:
            done.set()
    worker = threading.Thread(target=work, name="brm-jit", daemon=True)
    worker.start()
    if not done.wait(NOTICE_AFTER_S):
        notice("compiling the search kernels (once per install; later runs load them from the cache) ...")
    worker.join()
    if failure:
        raise failure[0]
    return True


def _warm_up_now() -> None:
    global _warm
    with _warm_lock:
        if _warm:
            return
        query_transfers.warm_up()                # the start's new edges (attach)
        kernel = _kernels().label_search
        # Two nodes, one edge each way: the argument types of every real call.
        kernel(2, 0, 1, np.eye(3), 0.0, np.array([0, 1, 2], np.int64), np.array([1, 0], np.int64),
               np.tile(np.eye(6), (2, 1, 1)), np.zeros(2), np.ones(2), np.zeros(3, np.int64),
               np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 6, 6)), np.zeros(0), np.zeros(0),
               np.zeros((2, 3, 3)), np.zeros(2, np.int64), np.zeros(4), 0.4, TRACE, 3, False)
        _warm = True


_warm_lock = threading.Lock()
_warm = False


def label_search(query: Query, start_covariance: np.ndarray, measure: str, block: str, minmax: bool,
                 labels_out: Optional[dict] = None) -> Optional[tuple[tuple[int, ...], int, np.ndarray]]:
    """Compiled Alg. 2 / 3 on an attached query: (path, expansions, the path's query edge ids), or None if the
    goal is never reached.

    Same contract as :func:`brm_ros.planning.search.label_search.label_search` (see the module
    docstring for what is supported); ``labels_out`` receives the same
    ``{"path", "covariance", "edge"}`` labels.
    """
    roadmap = query.roadmap
    count = query.node_count
    extra_source = np.asarray(query.extra_source, np.int64)
    extra_order = np.argsort(extra_source, kind="stable").astype(np.int64)   # the query's out_edges order
    extra_start = np.searchsorted(extra_source[extra_order], np.arange(count + 1)).astype(np.int64)
    noise = _noise_vector(roadmap.world)
    sweep = query.sweep_information(np.arange(count))
    path, path_edges, expansions, covariance, arrival, record, record_node, record_parent = _kernels().label_search(
        count, query.start, query.goal, np.ascontiguousarray(start_covariance, float), float(query.start_pose[2]),
        roadmap.out_start, roadmap.edge_target, roadmap.transfers, roadmap.edge_heading, roadmap.edge_length,
        extra_start, extra_order, np.asarray(query.extra_target, np.int64), query.extra_transfers,
        query.extra_heading, query.extra_length, sweep, information_kinds(sweep), noise,
        float(roadmap.params.turn_step),
        _MEASURES[measure], 3 if block == "full" else 2, bool(minmax))
    if labels_out is not None:
        paths = {}
        for node in np.flatnonzero(record >= 0).tolist():
            walk, r = [], int(record[node])
            while r >= 0:
                walk.append(int(record_node[r]))
                r = int(record_parent[r])
            paths[node] = tuple(reversed(walk))
        labels_out["path"], labels_out["covariance"], labels_out["edge"] = paths, covariance, arrival
    if path.size == 0:
        return None
    return tuple(path.tolist()), int(expansions), path_edges


__all__ = ["available", "follow", "information_kinds", "label_search", "supports", "warm_up"]
