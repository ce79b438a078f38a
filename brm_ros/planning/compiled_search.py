"""The label searches of :mod:`brm_ros.planning.label_search` (paper Alg. 2 and 3) as one compiled loop.

Why
---
The reference implementation (:func:`brm_ros.planning.label_search.label_search`)
is a Python queue loop around vectorised numpy calls; on a 2,000-node roadmap
it spends most of its time in interpreter and numpy call overhead, not in the
~300 flops of one relaxation (turn, 3 × 3 scattering apply, measure). Here the
whole queue loop — pop, turn onto every out-edge, apply the edge's transfer,
compare the measure, push — runs in machine code over the roadmap's CSR
arrays and the contiguous (E, 6, 6) transfer array.

Tool: numba (PyPI wheels, no compiler needed on a user's machine), with
``cache=True``: the first call after an install compiles the kernel once (a
few seconds) and caches it next to this module (or in ``NUMBA_CACHE_DIR``);
later processes load it in milliseconds. Without numba (or with
``BRM_ROS_DISABLE_JIT=1``) :func:`available` is False and the searches use the
Python reference, with the same answers.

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
is the reference's formulas in a different evaluation order, so covariances
agree to round-off (tested to 1e-12 relative), and plans are identical unless
two candidates tie to the last bits.

Scope: ``brm`` and ``minmax`` with the trace or determinant (any block) or
the largest eigenvalue of the position block, without a collision bound (its
tables are filled lazily in Python); everything else uses the reference.
"""
from __future__ import annotations

import os
from typing import Optional

import numpy as np

from .query import Query

#: Measure codes of the kernel.
TRACE, DETERMINANT, MAX_EIGENVALUE = 0, 1, 2
_MEASURES = {"trace": TRACE, "determinant": DETERMINANT, "max_eigenvalue": MAX_EIGENVALUE}


_numba = None               # the numba module once imported (lazily: it takes ~0.5 s to import)
_unavailable: Optional[str] = None
_kernel = None


def available() -> bool:
    """Whether the compiled search can be used: numba importable and ``BRM_ROS_DISABLE_JIT`` unset."""
    global _numba, _unavailable
    if _numba is None and _unavailable is None:
        if os.environ.get("BRM_ROS_DISABLE_JIT", "") not in ("", "0"):
            _unavailable = "disabled by BRM_ROS_DISABLE_JIT"
        else:
            try:
                import numba
                _numba = numba
            except ImportError as error:    # a dependency, but planning must not break without it
                _unavailable = str(error)
    return _numba is not None


def _compiled():
    """The jitted kernel, built on first use; its helpers are jitted first, as the kernel calls them."""
    global _kernel, _inverse3, _turn, _apply, _measure
    if _kernel is None:
        if not available():
            raise RuntimeError(f"compiled search unavailable: {_unavailable}")
        jit = _numba.njit(cache=True, nogil=True)
        _inverse3, _turn, _apply, _measure = jit(_inverse3), jit(_turn), jit(_apply), jit(_measure)
        _kernel = jit(_label_search)
    return _kernel


def supports(measure: str, block: str) -> bool:
    """Whether the kernel computes this measure (the others fall back to the reference)."""
    if measure not in _MEASURES or block not in ("full", "position"):
        return False
    return not (measure == "max_eigenvalue" and block == "full")


def _inverse3(a: np.ndarray, out: np.ndarray) -> None:
    """3 × 3 inverse by the adjugate (the matrices are I + PSD·PSD: eigenvalues ≥ 1 in modulus)."""
    co0 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    co1 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    co2 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * co0 + a[0, 1] * co1 + a[0, 2] * co2
    out[0, 0] = co0 / det
    out[1, 0] = co1 / det
    out[2, 0] = co2 / det
    out[0, 1] = (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) / det
    out[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) / det
    out[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) / det
    out[0, 2] = (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) / det
    out[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) / det
    out[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) / det


def _turn(cov: np.ndarray, heading: float, turn: float, info: np.ndarray, down2: float, cross2: float,
          turn_floor2: float, per_radian2: float, turn_step: float, work: np.ndarray) -> None:
    """In place: Σ after turning by ``turn`` at a node (:func:`brm_ros.planning.turns.propagate_turns`)."""
    if turn == 0.0:
        return
    sweeps = np.rint(abs(turn) / turn_step)
    count = max(int(sweeps), 1)
    delta = turn / count
    heading_noise = turn_floor2 + per_radian2 * abs(delta)
    system, inverse = work[0], work[1]
    for k in range(count):
        phi = heading + (k + 0.5) * delta
        c, s = np.cos(phi), np.sin(phi)
        cov[0, 0] += down2 * c * c + cross2 * s * s
        cov[1, 1] += down2 * s * s + cross2 * c * c
        cov[0, 1] += (down2 - cross2) * c * s
        cov[1, 0] += (down2 - cross2) * c * s
        cov[2, 2] += heading_noise
        if sweeps >= 1:
            for i in range(3):
                for j in range(3):
                    total = 1.0 if i == j else 0.0
                    for m in range(3):
                        total += cov[i, m] * info[m, j]
                    system[i, j] = total
            _inverse3(system, inverse)
            for i in range(3):
                for j in range(3):
                    total = 0.0
                    for m in range(3):
                        total += inverse[i, m] * cov[m, j]
                    system[i, j] = total
            for i in range(3):
                for j in range(3):
                    cov[i, j] = 0.5 * (system[i, j] + system[j, i])


def _apply(S: np.ndarray, cov: np.ndarray, out: np.ndarray, work: np.ndarray) -> None:
    """Σ after an edge: X + W (I − Σ0 Y)⁻¹ Σ0 Z for S = [[W, X], [Y, Z]] (star_product.apply_scattering)."""
    system, inverse, inner = work[0], work[1], work[2]
    for i in range(3):
        for j in range(3):
            total = 1.0 if i == j else 0.0
            for m in range(3):
                total -= cov[i, m] * S[3 + m, j]
            system[i, j] = total
    _inverse3(system, inverse)
    for i in range(3):                                  # inner = (I − Σ0 Y)⁻¹ Σ0
        for j in range(3):
            total = 0.0
            for m in range(3):
                total += inverse[i, m] * cov[m, j]
            inner[i, j] = total
    for i in range(3):                                  # system = W inner
        for j in range(3):
            total = 0.0
            for m in range(3):
                total += S[i, m] * inner[m, j]
            system[i, j] = total
    for i in range(3):                                  # inverse = W inner Z + X
        for j in range(3):
            total = S[i, 3 + j]
            for m in range(3):
                total += system[i, m] * S[3 + m, 3 + j]
            inverse[i, j] = total
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.5 * (inverse[i, j] + inverse[j, i])


def _measure(cov: np.ndarray, kind: int, size: int) -> float:
    if kind == 0:
        total = 0.0
        for i in range(size):
            total += cov[i, i]
        return total
    if kind == 1:
        if size == 2:
            return cov[0, 0] * cov[1, 1] - cov[0, 1] * cov[1, 0]
        return np.linalg.det(cov)
    a, b, c = cov[0, 0], cov[0, 1], cov[1, 1]            # largest eigenvalue of the 2 × 2 block
    return 0.5 * (a + c) + np.sqrt(0.25 * (a - c) * (a - c) + b * b)


def _label_search(count: int, start: int, goal: int, start_cov: np.ndarray, start_heading: float,
                  out_start: np.ndarray, targets: np.ndarray, transfers: np.ndarray, headings: np.ndarray,
                  lengths: np.ndarray, extra_start: np.ndarray, extra_order: np.ndarray, extra_targets: np.ndarray,
                  extra_transfers: np.ndarray, extra_headings: np.ndarray, extra_lengths: np.ndarray,
                  sweep_info: np.ndarray, noise: np.ndarray, turn_step: float, kind: int, size: int,
                  minmax: bool):
    """Sequential FIFO Alg. 2 / 3 with heading-exact turns. See the module docstring."""
    roadmap_nodes = out_start.shape[0] - 1
    base = targets.shape[0]
    value = np.full(count, np.inf)
    worst = np.full(count, np.inf)
    distance = np.full(count, np.inf)
    heading = np.zeros(count)
    arrival = np.full(count, -1, np.int64)
    cov = np.zeros((count, 3, 3))
    record = np.full(count, -1, np.int64)             # each node's label record
    capacity = 4 * count + 16
    record_node = np.empty(capacity, np.int64)
    record_parent = np.empty(capacity, np.int64)
    records = 0
    mark = np.zeros(count, np.int64)
    queue = np.empty(count, np.int64)                 # ring buffer: a node is queued at most once
    queued = np.zeros(count, np.bool_)
    head, size_q = 0, 0
    work = np.empty((3, 3, 3))
    turned = np.empty((3, 3))
    after = np.empty((3, 3))

    cov[start] = start_cov
    heading[start] = start_heading
    distance[start] = 0.0
    value[start] = _measure(start_cov, kind, size)
    worst[start] = value[start]
    record_node[0], record_parent[0] = start, -1
    record[start] = 0
    records = 1
    queue[0] = start
    queued[start] = True
    size_q = 1
    expansions = 0
    while size_q > 0:
        node = queue[head]
        head = (head + 1) % count
        size_q -= 1
        queued[node] = False
        expansions += 1
        stamp = expansions
        r = record[node]
        while r >= 0:                                 # the nodes on this label's path
            mark[record_node[r]] = stamp
            r = record_parent[r]
        own_cov = cov[node].copy()
        own_heading, own_worst, own_distance = heading[node], worst[node], distance[node]
        first = out_start[node] if node < roadmap_nodes else 0
        last = out_start[node + 1] if node < roadmap_nodes else 0
        degree = (last - first) + (extra_start[node + 1] - extra_start[node])
        for position in range(degree):
            if position < last - first:
                edge = first + position
                target, S, edge_heading = targets[edge], transfers[edge], headings[edge]
                edge_length = lengths[edge]
                edge_id = edge
            else:
                local = extra_order[extra_start[node] + position - (last - first)]
                target, S, edge_heading = extra_targets[local], extra_transfers[local], extra_headings[local]
                edge_length = extra_lengths[local]
                edge_id = base + local
            if mark[target] == stamp:                 # no node twice on a path
                continue
            turn = edge_heading - own_heading         # wrap to (-π, π] as motion_model.wrap_angle
            turn = np.mod(turn + np.pi, 2.0 * np.pi) - np.pi
            if turn == -np.pi:
                turn = np.pi
            turned[:, :] = own_cov
            _turn(turned, own_heading, turn, sweep_info[node], noise[0], noise[1], noise[2], noise[3],
                  turn_step, work)
            _apply(S, turned, after, work)
            new_value = _measure(after, kind, size)
            new_length = own_distance + edge_length
            if minmax:
                new_worst = max(new_value, own_worst)
                better = (new_worst < worst[target]) or (new_worst == worst[target] and (
                    new_value < value[target] or (new_value == value[target] and new_length < distance[target])))
            else:
                new_worst = 0.0
                better = new_value < value[target] or (new_value == value[target] and new_length < distance[target])
            if not better:
                continue
            value[target], worst[target], distance[target] = new_value, new_worst, new_length
            cov[target] = after
            heading[target] = edge_heading
            arrival[target] = edge_id
            if records == capacity:
                capacity *= 2
                grown_node = np.empty(capacity, np.int64)
                grown_parent = np.empty(capacity, np.int64)
                grown_node[:records] = record_node[:records]
                grown_parent[:records] = record_parent[:records]
                record_node, record_parent = grown_node, grown_parent
            record_node[records], record_parent[records] = target, record[node]
            record[target] = records
            records += 1
            if target != goal and not queued[target]:
                queue[(head + size_q) % count] = target
                queued[target] = True
                size_q += 1
    path = np.empty(0, np.int64)
    if record[goal] >= 0:
        hops = 0
        r = record[goal]
        while r >= 0:
            hops += 1
            r = record_parent[r]
        path = np.empty(hops, np.int64)
        r = record[goal]
        for i in range(hops - 1, -1, -1):
            path[i] = record_node[r]
            r = record_parent[r]
    return path, expansions, cov, arrival, record, record_node, record_parent


def warm_up() -> bool:
    """Compile the kernel (or load it from numba's cache) now, so that no search pays for it.

    A first call after an install compiles for a few seconds (longer on a busy
    machine); later processes load the cached machine code. The planner calls
    this when it builds a roadmap and before it starts a search's clock, so
    that ``max_planning_time`` measures searching, not compiling.

    Returns
    -------
    bool
        Whether the compiled search is available.
    """
    global _warm
    if _warm or not available():
        return available()
    kernel = _compiled()
    # Two nodes, one edge each way: the argument types of every real call.
    kernel(2, 0, 1, np.eye(3), 0.0, np.array([0, 1, 2], np.int64), np.array([1, 0], np.int64),
           np.tile(np.eye(6), (2, 1, 1)), np.zeros(2), np.ones(2), np.zeros(3, np.int64), np.zeros(0, np.int64),
           np.zeros(0, np.int64), np.zeros((0, 6, 6)), np.zeros(0), np.zeros(0), np.zeros((2, 3, 3)),
           np.zeros(4), 0.4, TRACE, 3, False)
    _warm = True
    return True


_warm = False


def label_search(query: Query, start_covariance: np.ndarray, measure: str, block: str, minmax: bool,
                 labels_out: Optional[dict] = None) -> Optional[tuple[tuple[int, ...], int]]:
    """Compiled Alg. 2 / 3 on an attached query: (path, expansions), or None if the goal is never reached.

    Same contract as :func:`brm_ros.planning.label_search.label_search` (see the module
    docstring for what is supported); ``labels_out`` receives the same
    ``{"path", "covariance", "edge"}`` labels.
    """
    roadmap = query.roadmap
    count = query.node_count
    extra_source = np.asarray(query.extra_source, np.int64)
    extra_order = np.argsort(extra_source, kind="stable").astype(np.int64)   # the query's out_edges order
    extra_start = np.searchsorted(extra_source[extra_order], np.arange(count + 1)).astype(np.int64)
    world = roadmap.world
    noise = np.array([world.noise.down_floor ** 2, world.noise.cross_floor ** 2, world.noise.turn_floor ** 2,
                      world.noise.turn_per_sqrt_radian ** 2])
    sweep = query.sweep_information(np.arange(count))
    path, expansions, covariance, arrival, record, record_node, record_parent = _compiled()(
        count, query.start, query.goal, np.ascontiguousarray(start_covariance, float), float(query.start_pose[2]),
        roadmap.out_start, roadmap.edge_target, roadmap.transfers, roadmap.edge_heading, roadmap.edge_length,
        extra_start, extra_order, np.asarray(query.extra_target, np.int64), query.extra_transfers,
        query.extra_heading, query.extra_length, sweep, noise, float(roadmap.params.turn_step),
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
    return tuple(int(n) for n in path), int(expansions)


__all__ = ["available", "label_search", "supports", "warm_up"]
