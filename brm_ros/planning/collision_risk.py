"""Chance constraint on collision: a plan may touch an obstacle with probability at most δ per EKF step.

The estimate
------------
At every EKF step t along a plan the belief over the robot's position is
N(μ_t, P_t), P_t the x-y block of Σ_t. A 2-D Gaussian puts exactly
exp(−k²/2) of its mass outside its k-σ ellipse {x : (x − μ)ᵀ P⁻¹ (x − μ) ≤ k²}
(the squared Mahalanobis distance is χ² with 2 degrees of freedom), and that
ellipse lies inside the disc of radius k·sqrt(λ_max(P)) around μ. So with

    k = sqrt(−2 ln δ)

the probability that the true position lies in an (inflated) obstacle is at
most δ whenever that disc touches no inflated obstacle cell, i.e. whenever

    k · sqrt(λ_max(P_t)) ≤ c(μ_t)

where c(μ) is a lower bound on the distance from μ to the nearest inflated cell
(the inflated mask already accounts for the robot's radius, so "the true
position is in an inflated cell" is "the robot's body overlaps an obstacle").
The check is per step (a marginal bound, as in chance-constrained planners
such as RRBT's), not a bound on the probability of a collision anywhere along
the path (a union bound would multiply δ by the number of steps).

Clearance c(μ), conservative: with d the distance (cells) between the centre
of μ's cell and the nearest inflated cell centre (a Euclidean distance
transform of the inflated mask; cells outside the map count as inflated),
every inflated square is at least d − √2 cells from μ (μ is within half a
diagonal of its cell centre, the square within half a diagonal of its own).
That bound is 0 right next to a wall although a roadmap edge there is strictly
free, so it is combined with the exact point-to-square distances of the
inflated cells of the 5 × 5 cells around μ (any cell further out is at least 2
cells away): c = max(d − √2, min(exact distance in the window, 2 cells)).
Both terms are lower bounds, so c is one, and c > 0 at every point of a
collision-free segment: as δ → 1 (k → 0) every roadmap edge becomes
admissible and every search returns its unconstrained plan. δ = 1 switches the
check off altogether (exactly the unconstrained plan).

Per-edge tables (why one check per edge suffices)
--------------------------------------------------
A transfer gives Σ only at the edge's end, but the step covariances are
Σ_t = F_t(Σ0) with F_t the composition of the first t EKF steps, and F_t is
monotone in the PSD order (see :mod:`brm_ros.planning.exact_search`). Since
Σ0 ⪯ λ_max(Σ0)·I ⪯ s·I for every s ≥ λ_max(Σ0),

    λ_max(F_t(Σ0)_xy) ≤ λ_max(F_t(s I)_xy)      for every step t.

So per edge e and grid value s the table stores

    r_e(s) = max_t λ_max(F_t(s I)_xy) / c_t²

and an edge is admissible from Σ0 iff r_e(s↑) ≤ 1/k², s↑ the grid value at or
above λ_max(Σ0) (over the top of the grid: not admissible). This is
conservative (it never admits an edge whose real steps violate the bound) and
monotone: Σa ⪯ Σb ⇒ λ_max(Σa) ≤ λ_max(Σb) ⇒ s↑(a) ≤ s↑(b) ⇒ r_e(s↑(a)) ≤
r_e(s↑(b)), because r_e is non-decreasing in s. Monotone admissibility is what
keeps dominance pruning in the exact search exact under the constraint.
What it costs: the isotropic bound s I over-covers an anisotropic Σ0, and s↑
is up to one grid ratio (√2) above λ_max(Σ0).

The table does not depend on δ, so every δ reuses it. It is filled lazily: an
entry (edge, s) is computed the first time a search asks for it (one batched
sequential-EKF sweep over the edge's steps per batch of requests) and cached
in a dict attribute of the roadmap (``roadmap._collision_risk``; query extra
edges on the query). The cache is keyed on the identity of the roadmap's step
store and its edge count, so a rebuilt or incrementally updated roadmap gets a
fresh table. Measured on the 2,000-node benchmark map (``bench_exact.py``):
the first constrained ``brm`` query fills about 70,000 entries in 3–6 s (one
sweep per search wave), later queries take about 2.7 × the unconstrained
search time.
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np
from scipy import ndimage

from ..core.star_product import _inverse
from .edges import EdgeSteps

#: Geometric grid of isotropic start variances s (m², rad²): s_j = S_MIN · S_RATIO**j.
S_MIN = 1e-8
S_RATIO = math.sqrt(2.0)
S_COUNT = 81                       # up to ≈ 1.1e4
GRID = S_MIN * S_RATIO ** np.arange(S_COUNT)
#: Half-width (cells) of the window of exact point-to-square distances.
WINDOW = 2


def sigma_multiplier(max_collision_probability: float) -> float:
    """k = sqrt(−2 ln δ): the k-σ ellipse of a 2-D Gaussian holds all but δ of its mass.

    Raises
    ------
    ValueError
        δ outside (0, 1].
    """
    delta = float(max_collision_probability)
    if not (0.0 < delta <= 1.0) or not math.isfinite(delta):
        raise ValueError(f"max_collision_probability: must be in (0, 1], got {max_collision_probability!r}")
    return math.sqrt(max(-2.0 * math.log(delta), 0.0))


def grid_index(lambda_max: np.ndarray) -> np.ndarray:
    """Index of the grid value at or above each λ_max (S_COUNT when above the grid)."""
    return np.searchsorted(GRID, np.asarray(lambda_max, float), side="left")


def _lambda_max_xy(covariances: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of the x-y block, closed form. Shape (...)."""
    a = covariances[..., 0, 0]
    c = covariances[..., 1, 1]
    b = covariances[..., 0, 1]
    return 0.5 * (a + c) + np.sqrt(0.25 * (a - c) ** 2 + b * b)


def lambda_max(covariances: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of each full covariance. Shape (...)."""
    return np.linalg.eigvalsh(covariances)[..., -1]


class ClearanceMap:
    """Lower bound on the distance (m) from a point to the nearest inflated cell (see module docstring)."""

    def __init__(self, world) -> None:
        grid = world.occupancy_map
        self.grid = grid
        self.resolution = float(grid.resolution)
        pad = WINDOW + 1
        # Outside the map is blocked: pad the mask with a ring of blocked cells.
        blocked = np.pad(np.asarray(world.inflated, bool), pad, constant_values=True)
        self.blocked = blocked
        self.pad = pad
        self.edt = ndimage.distance_transform_edt(~blocked)      # cells, centre to centre

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """Clearance (m) of each point. Shape (P,)."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        if len(xy) == 0:
            return np.empty(0)
        uv = self.grid.world_to_local(xy) + self.pad               # padded local cell units
        height, width = self.blocked.shape
        col = np.floor(uv[:, 0]).astype(np.int64)
        row = np.floor(uv[:, 1]).astype(np.int64)
        inside = (row >= self.pad) & (row < height - self.pad) & (col >= self.pad) & (col < width - self.pad)
        out = np.zeros(len(xy))
        if not inside.any():
            return out
        r, c, u, v = row[inside], col[inside], uv[inside, 0], uv[inside, 1]
        coarse = self.edt[r, c] - math.sqrt(2.0)
        window = np.full(r.shape, float(WINDOW))
        for dr in range(-WINDOW, WINDOW + 1):
            for dc in range(-WINDOW, WINDOW + 1):
                rr, cc = r + dr, c + dc
                hit = self.blocked[rr, cc]
                if not hit.any():
                    continue
                dx = np.maximum(np.maximum(cc - u, u - (cc + 1)), 0.0)
                dy = np.maximum(np.maximum(rr - v, v - (rr + 1)), 0.0)
                window = np.where(hit, np.minimum(window, np.hypot(dx, dy)), window)
        out[inside] = np.maximum(np.maximum(coarse, window), 0.0) * self.resolution
        return out


class EdgeRiskTable:
    """Lazily filled r_e(s) for the edges of one step store (roadmap edges, or a query's extra edges)."""

    def __init__(self, steps: EdgeSteps, clearance: ClearanceMap) -> None:
        self.steps = steps
        self.clearance_map = clearance
        self.table = np.full((len(steps.lengths), S_COUNT), np.nan)
        self.step_clearance = np.full(int(steps.offsets[-1]), np.nan)
        self.entries_computed = 0

    def _clearances(self, edges: np.ndarray) -> None:
        missing = edges[np.isnan(self.step_clearance[self.steps.offsets[edges]])]
        if missing.size == 0:
            return
        index = _step_index(self.steps, missing)
        self.step_clearance[index] = self.clearance_map(self.steps.states_after[index, :2])

    def ratios(self, edges: np.ndarray, columns: np.ndarray) -> np.ndarray:
        """r_e(s_j) for pairs (edges[i], columns[i]), computing missing entries. Shape (n,)."""
        edges = np.asarray(edges, np.int64)
        columns = np.asarray(columns, np.int64)
        out = np.full(edges.shape, np.inf)
        valid = columns < S_COUNT
        if not valid.any():
            return out
        e, j = edges[valid], columns[valid]
        values = self.table[e, j]
        todo = np.isnan(values)
        if todo.any():
            pairs = np.unique(np.stack([e[todo], j[todo]], axis=1), axis=0)
            self._clearances(np.unique(pairs[:, 0]))
            self.table[pairs[:, 0], pairs[:, 1]] = self._compute(pairs[:, 0], GRID[pairs[:, 1]])
            self.entries_computed += len(pairs)
            values = self.table[e, j]
        out[valid] = values
        return out

    def _compute(self, edges: np.ndarray, s: np.ndarray) -> np.ndarray:
        """max_t λ_max(F_t(s I)_xy) / c_t² by sequential EKF steps, all pairs advanced together."""
        store = self.steps
        lengths = store.lengths[edges]
        order = np.argsort(-lengths, kind="stable")           # longest first: active pairs are a prefix
        offsets = store.offsets[edges][order]
        lengths = lengths[order]
        current = s[order, None, None] * np.eye(3)
        worst = np.zeros(len(edges))
        for t in range(int(lengths[0]) if lengths.size else 0):
            active = int(np.count_nonzero(lengths > t))
            index = offsets[:active] + t
            current[:active] = _ekf_step(current[:active], store.G[index], store.R[index], store.M[index])
            clearance = self.step_clearance[index]
            spread = _lambda_max_xy(current[:active])
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(clearance > 0, spread / np.maximum(clearance, 1e-300) ** 2, np.inf)
            worst[:active] = np.maximum(worst[:active], ratio)
        out = np.empty_like(worst)
        out[order] = worst
        return out


def _ekf_step(covariance: np.ndarray, G: np.ndarray, R: np.ndarray, M: np.ndarray) -> np.ndarray:
    """One EKF covariance step, (I + Σ̄M)⁻¹Σ̄ with Σ̄ = GΣGᵀ + R, by the adjugate 3 × 3 inverse.

    I + Σ̄M has eigenvalues ≥ 1 (Σ̄M is similar to a PSD matrix), where the
    adjugate is as accurate as LU and several times faster on small batches.
    """
    predicted = G @ covariance @ np.swapaxes(G, -1, -2) + R
    out = _inverse(np.eye(3) + predicted @ M) @ predicted
    return 0.5 * (out + np.swapaxes(out, -1, -2))


def _step_index(steps: EdgeSteps, edges: np.ndarray) -> np.ndarray:
    lengths = steps.lengths[edges]
    starts = np.repeat(steps.offsets[edges], lengths)
    within = np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    return starts + within


def _roadmap_tables(roadmap) -> tuple[ClearanceMap, EdgeRiskTable]:
    """The roadmap's clearance map and edge table, cached on the roadmap (``_collision_risk``)."""
    cache = roadmap.__dict__.setdefault("_collision_risk", {})
    key = (id(roadmap.steps), roadmap.edge_count, id(roadmap.world))
    entry = cache.get("entry")
    if entry is None or entry[0] != key:
        clearance = entry[1] if entry is not None and entry[0][2] == key[2] else ClearanceMap(roadmap.world)
        entry = (key, clearance, EdgeRiskTable(roadmap.steps, clearance))
        cache["entry"] = entry
    return entry[1], entry[2]


class QueryRisk:
    """Edge admissibility under a collision-probability bound δ for one query."""

    def __init__(self, query, max_collision_probability: float) -> None:
        self.query = query
        self.delta = float(max_collision_probability)
        self.k = sigma_multiplier(max_collision_probability)
        self.limit = 1.0 / (self.k * self.k) if self.k > 0 else np.inf     # r_e(s↑) ≤ 1/k²
        self.active = self.delta < 1.0
        roadmap = query.roadmap
        self.base = roadmap.edge_count
        if self.active:
            clearance, self.roadmap_table = _roadmap_tables(roadmap)
            cached = query.__dict__.get("_collision_risk")
            if cached is None or cached.clearance_map is not clearance:
                cached = EdgeRiskTable(query.extra_steps, clearance)
                query.__dict__["_collision_risk"] = cached
            self.extra_table = cached

    def ratios(self, edge_ids: np.ndarray, start_covariances: np.ndarray) -> np.ndarray:
        """r_e(s↑(λ_max(Σ0))) per (edge, start covariance) pair. Shape (n,)."""
        edge_ids = np.asarray(edge_ids, np.int64)
        columns = grid_index(lambda_max(np.asarray(start_covariances, float)))
        out = np.empty(edge_ids.shape)
        base = edge_ids < self.base
        if base.any():
            out[base] = self.roadmap_table.ratios(edge_ids[base], columns[base])
        if (~base).any():
            out[~base] = self.extra_table.ratios(edge_ids[~base] - self.base, columns[~base])
        return out

    def admissible(self, edge_ids: np.ndarray, start_covariances: np.ndarray) -> np.ndarray:
        """Mask of edges whose every step keeps k σ_max within the clearance from these start beliefs."""
        edge_ids = np.asarray(edge_ids, np.int64)
        if not self.active or edge_ids.size == 0:
            return np.ones(edge_ids.shape, bool)
        return self.ratios(edge_ids, start_covariances) <= self.limit

    def path_admissible(self, edges, covariances) -> bool:
        """Whether a path (its edges, and the covariance at the start of each) passes the edge test."""
        if not self.active or len(edges) == 0:
            return True
        return bool(self.admissible(np.asarray(edges, np.int64), np.asarray(covariances)[:len(edges)]).all())


def filter_propagate(propagate: Callable, risk: QueryRisk) -> Callable:
    """Wrap a search's ``propagate`` so that inadmissible out-edges do not exist for it.

    The search then only ever relaxes edges that are admissible from the label
    being expanded, which is how the bound enters ``brm``, ``brm-ekf`` and
    ``minmax`` without touching their logic.
    """
    if not risk.active:
        return propagate

    def filtered(query, nodes: list, covariances: np.ndarray) -> list:
        results = propagate(query, nodes, covariances)
        ids = [query.out_edges(node)[0] for node in nodes]
        counts = [len(i) for i in ids]
        if sum(counts) == 0:
            return results
        keep = risk.admissible(np.concatenate(ids), np.repeat(np.asarray(covariances), counts, axis=0))
        bounds = np.cumsum([0] + counts)
        return [(targets[keep[bounds[i]:bounds[i + 1]]], after[keep[bounds[i]:bounds[i + 1]]])
                for i, (targets, after) in enumerate(results)]

    return filtered


def step_margins(query, plan, max_collision_probability: float,
                 clearance: Optional[ClearanceMap] = None) -> tuple[np.ndarray, np.ndarray]:
    """k σ_max and clearance at every EKF step of a plan, by plain sequential EKF (a diagnostic).

    Returns
    -------
    radius : ndarray, shape (T,)
        k · sqrt(λ_max(Σ_t,xy)).
    clearance : ndarray, shape (T,)
        The clearance lower bound at μ_t (m).
    """
    from .planner import step_covariances

    k = sigma_multiplier(max_collision_probability)
    positions, covariances = step_covariances(query, plan)
    clearance = clearance or ClearanceMap(query.roadmap.world)
    return k * np.sqrt(np.maximum(_lambda_max_xy(covariances), 0.0)), clearance(positions)


__all__ = ["ClearanceMap", "EdgeRiskTable", "GRID", "QueryRisk", "filter_propagate", "grid_index",
           "lambda_max", "sigma_multiplier", "step_margins"]
