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

Per-edge tables: the block bound (why one check per edge suffices)
------------------------------------------------------------------
A transfer gives Σ only at the edge's end, but the step covariances are
Σ_t = F_t(Σ0) with F_t the composition of the first t EKF steps, and F_t is
monotone in the PSD order (see :mod:`brm_ros.planning.search.exact_search`). So any
start D ⪰ Σ0 bounds every step of the edge at once:
λ_max(F_t(Σ0)_xy) ≤ λ_max(F_t(D)_xy). The tables use the diagonal starts
D(p, q) = diag(p, p, q), p a position variance (m²) and q a heading variance
(rad²), each on the geometric grid GRID (ratio √2), and store per edge e

    r_e(i, j) = max_t λ_max(F_t(D(p_i, q_j))_xy) / c_t²

(c_t the clearance after step t), which is non-decreasing in i and in j
(D grows in both, and F_t and λ_max of the x-y block are monotone).

Which D(p, q) dominate Σ0 = [[P, c], [cᵀ, h]] (P the 2 × 2 position block in
m², c the position–heading covariance in m·rad, h the heading variance in
rad²)? By the Schur complement, D(p, q) − Σ0 = [[pI − P, −c], [−cᵀ, q − h]]
is PSD iff p > λ_max(P) and q ≥ q*(p), where

    q*(p) = h + cᵀ (pI − P)⁻¹ c

(p = λ_max(P) works only when c has no component along its eigenvector; it
is not used). q*(p) falls from +∞ (p ↓ λ_max(P)) towards h (p → ∞), and is h
for every p when position and heading are uncorrelated. The bound is the best
dominating grid point,

    B_e(Σ0) = min over all grid values p_i > λ_max(P) of r_e(i, j(i)),
    j(i) = index of the grid value at or above q*(p_i)

(r = ∞ over the top of the grid), and edge e is admissible from Σ0 iff
B_e(Σ0) ≤ 1/k².

*Conservative.* Each grid point used is a D ⪰ Σ0, so every step of the edge
has λ_max(Σ_t,xy)/c_t² ≤ r_e(i, j(i)) for each i, hence ≤ B_e(Σ0): an
admitted edge keeps k·sqrt(λ_max(Σ_t,xy)) ≤ c_t at every step.

*Monotone.* Let Σa ⪯ Σb. (i) P_a ⪯ P_b (principal blocks), so λ_max(P_a) ≤
λ_max(P_b): every p_i usable for b is usable for a. (ii) For such p_i,
D(p_i, q*_b(p_i)) ⪰ Σb ⪰ Σa, and q*_a(p_i) is the least q that dominates Σa,
so q*_a(p_i) ≤ q*_b(p_i) and j_a(i) ≤ j_b(i). So term by term over the same
index set, r_e(i, j_a(i)) ≤ r_e(i, j_b(i)), and B_e(Σa) ≤ B_e(Σb):
admissible from Σb ⇒ admissible from Σa, which is what keeps PSD-dominance
pruning in the exact search exact under the constraint. The index set must
not depend on Σ0 (a minimum over candidates chosen from Σ0 itself, e.g. "the
few p above λ_max(P)", can lose the term-by-term comparison), so it is the
whole grid; the work is cut without changing B: j(i) is non-increasing in i
and r_e non-decreasing in i, so only the points where j(i) drops below every
earlier j (the staircase of Pareto-minimal dominating grid points) can attain
the minimum. An uncorrelated Σ0 has one such point (λ_max(P)↑, h↑); a
correlated one has a few more, the number growing with the correlation.

*Tighter than the isotropic bound* it replaces, r_e(s↑ I) with s = λ_max(Σ0),
which treated λ_max(P) m² of position variance as that many rad² of heading
(or h rad² as m²): s↑ I is the grid point (s↑, s↑), q*(s↑) ≤ s↑ because
s↑ I ⪰ Σ0, so that point is never better than the staircase point at p = s↑
(the only exceptions: λ_max(P) within a relative GAP below s↑, where that p
is skipped, or q*(s↑) within SLACK below a grid value). Likewise, a fixed set of scales κ with Σ0 ⪯ s_κ diag(1,
1, κ), s_κ = λ_max(diag(1, 1, κ)^(-1/2) Σ0 diag(1, 1, κ)^(-1/2)), gives
points dominated by the staircase point at p = s_κ↑, so the staircase is at
least as tight as any κ set, needs no set fixed per query, and costs the same
one lookup for an uncorrelated start. What remains conservative: the
position block is covered by the isotropic p I (an elongated P is rounded up
to a disc), the correlation c is paid for by a larger p or q, and grid
values are up to one grid ratio (√2) above the exact ones.

Numerics: the Schur complement is evaluated only for p − λ_max(P) ≥ GAP·p
(where its rounding is below 1e-9 relative) and inflated by a relative SLACK;
both keep the points dominating and both are monotone in Σ0.

The table does not depend on δ, so every δ reuses it. It is filled lazily: an
entry (edge, i, j) is computed the first time a search asks for it (one
batched sequential-EKF sweep over the edge's steps per batch of requests) and
cached in a dict attribute of the roadmap (``roadmap._collision_risk``; query
extra edges on the query), sparse because only the few points near the
covariances the searches meet are ever used. The cache is keyed on the
identity of the roadmap's step store and its edge count, so a rebuilt or
incrementally updated roadmap gets a fresh table. Entries are stored in a
sorted key array (vectorised lookups), and :meth:`QueryRisk.admissible`
decides most edges from one shared, coarser dominating point and one lower
corner before it evaluates a whole staircase (see there).

Measured (CPU time, the map of ``bench_exact.py``: 2,000 nodes, 22,176
edges, 20 brm queries, against the isotropic code it replaced, in the same
process): the first constrained query fills its tables in 1.4–1.6 s (was
1.0 s), later queries take 3.0–3.4 × the unconstrained search (was
1.9–2.1 ×), about 140,000 entries after 20 queries (was 90,000; 16 bytes
each, the old dense table took 14 MB); feasible at δ = 0.01: 16 of 20
queries (was 15). Tightness on the office map (400 nodes, default start
diag(0.01, 0.01, 0.0025)): the edge ratio over the plain-EKF truth has
median 1.04 (was 1.29); over the covariances a brm search meets, median
1.22 and 90th percentile 1.7 (was 1.53 and 6.1), of which the grid rounding
is about half (1.08 and 1.5 for the best continuous diag(p, p, q*(p))). At
δ = 0.01, 2,002 of 3,892 edges are admissible from those covariances (was
1,844).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from brm_ros.core import ekf
from brm_ros.planning.roadmap.edges import EdgeSteps

#: Geometric grid of start variances, for position (m²) and heading (rad²) alike: GRID[j] = S_MIN · S_RATIO**j.
S_MIN = 1e-8
S_RATIO = math.sqrt(2.0)
S_COUNT = 81                       # up to ≈ 1.1e4
GRID = S_MIN * S_RATIO ** np.arange(S_COUNT)
#: A grid p is used only when p − λ_max(P) ≥ GAP · p (keeps (pI − P)⁻¹ accurate to ~1e-9 relative).
GAP = 1e-6
#: Relative slack added to the Schur complement q*(p) (covers its rounding).
SLACK = 1e-8
#: QueryRisk.admissible first tries points rounded to every LATTICE-th grid value (shared by more covariances).
LATTICE = 4
#: Half-width (cells) of the window of exact point-to-square distances.
WINDOW = 2
#: Bounds :class:`QueryRisk` knows: the block bound (default) and the isotropic one it replaced.
BOUNDS = ("block", "isotropic")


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


def grid_index(values: np.ndarray) -> np.ndarray:
    """Index of the grid value at or above each value (S_COUNT when above the grid). Same shape."""
    return np.searchsorted(GRID, np.asarray(values, float), side="left")


def _lambda_max_xy(covariances: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of the x-y block, closed form. Shape (...)."""
    a = covariances[..., 0, 0]
    c = covariances[..., 1, 1]
    b = covariances[..., 0, 1]
    return 0.5 * (a + c) + np.sqrt(0.25 * (a - c) ** 2 + b * b)


def lambda_max(covariances: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of each full covariance. Shape (...)."""
    return np.linalg.eigvalsh(covariances)[..., -1]


def schur_heading(covariances: np.ndarray, p: np.ndarray) -> np.ndarray:
    """q*(p) = h + cᵀ(pI − P)⁻¹c, the least q with diag(p, p, q) ⪰ Σ0, inflated by SLACK.

    Parameters
    ----------
    covariances : ndarray, shape (n, 3, 3)
        Σ0 = [[P, c], [cᵀ, h]].
    p : ndarray, shape (m,)
        Position variances (m²).

    Returns
    -------
    ndarray, shape (n, m)
        q*(p) (rad²), +inf where p − λ_max(P) < GAP · p (no diag(p, p, q) is used there).
    """
    cov = np.asarray(covariances, float)
    a, b, d = cov[:, 0, 0, None], cov[:, 0, 1, None], cov[:, 1, 1, None]
    c0, c1, h = cov[:, 0, 2, None], cov[:, 1, 2, None], cov[:, 2, 2, None]
    mean = 0.5 * (a + d)
    radius = np.sqrt(0.25 * (a - d) ** 2 + b * b)
    p = np.asarray(p, float)[None, :]
    usable = p - (mean + radius) >= GAP * p
    # (pI − P)⁻¹ = adj / det with det = (p − λ1)(p − λ2): the product of the eigen-gaps, not a difference
    # of products, so its relative error stays ~ eps · p / (p − λ_max(P)) ≤ eps / GAP.
    with np.errstate(divide="ignore", invalid="ignore"):
        det = (p - mean - radius) * (p - mean + radius)
        quad = (c0 * c0 * (p - d) + 2.0 * b * c0 * c1 + c1 * c1 * (p - a)) / det
        q = h + np.maximum(quad, 0.0)
    return np.where(usable, q * (1.0 + SLACK), np.inf)


def dominating_points(covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The staircase of Pareto-minimal grid points (p_i, q_j) with diag(p_i, p_i, q_j) ⪰ Σ0.

    Over all grid p_i > λ_max(P) (relative GAP), j(i) is the grid index at or
    above q*(p_i); the points kept are those whose j is below every j of a
    smaller i (see the module docstring: the minimum of r_e over all grid p is
    attained on them).

    Parameters
    ----------
    covariances : ndarray, shape (n, 3, 3)

    Returns
    -------
    rows, i, j : ndarray of int, shape (m,)
        Covariance index (non-decreasing) and grid indices of each point; a
        covariance with no dominating point on the grid has no row.
    """
    cov = np.asarray(covariances, float).reshape(-1, 3, 3)
    # Columns below the smallest usable p of the batch are unusable for every row: skip them.
    lowest = int(grid_index(np.min(_lambda_max_xy(cov), initial=np.inf)))
    j = grid_index(schur_heading(cov, GRID[lowest:]))       # (n, S_COUNT − lowest), S_COUNT where unusable
    before = np.minimum.accumulate(j, axis=1)
    before = np.concatenate([np.full((len(cov), 1), S_COUNT), before[:, :-1]], axis=1)
    rows, i = np.nonzero(j < before)
    return rows, i + lowest, j[rows, i]


def isotropic_points(covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The isotropic bound's point (s↑, s↑), s = λ_max(Σ0): same layout as :func:`dominating_points`."""
    index = grid_index(lambda_max(np.asarray(covariances, float).reshape(-1, 3, 3)))
    rows = np.flatnonzero(index < S_COUNT)
    return rows, index[rows], index[rows]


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


class _SortedStore:
    """int64 key → float map with vectorised get / put: a sorted array plus a small sorted buffer.

    A dict costs a Python call per key (the searches look up millions of
    keys); here a lookup is two ``searchsorted`` calls, an insert merges
    into the buffer, and the buffer merges into the main array once it
    reaches 1/8 of it (O(total) work per merge, a logarithmic number of
    merges).
    """

    def __init__(self) -> None:
        self.keys = np.empty(0, np.int64)
        self.values = np.empty(0)
        self.buffer_keys = np.empty(0, np.int64)
        self.buffer_values = np.empty(0)

    def __len__(self) -> int:
        return len(self.keys) + len(self.buffer_keys)

    @staticmethod
    def _find(keys: np.ndarray, values: np.ndarray, wanted: np.ndarray, out: np.ndarray) -> None:
        if len(keys) == 0 or len(wanted) == 0:
            return
        position = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
        hit = keys[position] == wanted
        out[hit] = values[position[hit]]

    def get(self, wanted: np.ndarray) -> np.ndarray:
        """Values of ``wanted`` keys, NaN where absent. Shape (n,)."""
        out = np.full(wanted.shape, np.nan)
        self._find(self.keys, self.values, wanted, out)
        self._find(self.buffer_keys, self.buffer_values, wanted, out)
        return out

    @staticmethod
    def _merge(keys, values, new_keys, new_values):
        position = np.searchsorted(keys, new_keys)
        return np.insert(keys, position, new_keys), np.insert(values, position, new_values)

    def put(self, new_keys: np.ndarray, new_values: np.ndarray) -> None:
        """Insert sorted, unique keys that are not yet stored."""
        self.buffer_keys, self.buffer_values = self._merge(self.buffer_keys, self.buffer_values,
                                                           new_keys, new_values)
        if len(self.buffer_keys) > max(4096, len(self.keys) // 8):
            self.keys, self.values = self._merge(self.keys, self.values, self.buffer_keys, self.buffer_values)
            self.buffer_keys, self.buffer_values = np.empty(0, np.int64), np.empty(0)


class EdgeRiskTable:
    """Lazily filled r_e(i, j) for the edges of one step store (roadmap edges, or a query's extra edges).

    Entries are stored sparsely, keyed by (e · S_COUNT + i) · S_COUNT + j: a
    dense E × 81 × 81 array would be ~0.5 GB per 10,000 edges, and the
    searches only ever use a few points per edge.
    """

    def __init__(self, steps: EdgeSteps, clearance: ClearanceMap) -> None:
        # ``steps``: an EdgeSteps, or a roadmap's StepView (steps recomputed per call of ``select``).
        self.steps = steps
        self.clearance_map = clearance
        self.store = _SortedStore()
        self.step_clearance = np.full(int(steps.offsets[-1]), np.nan)
        self.entries_computed = 0

    def _clearances(self, edges: np.ndarray, store: EdgeSteps) -> None:
        """Fill the clearance of every step of ``edges`` (unique, ascending; ``store`` holds their steps)."""
        missing = np.isnan(self.step_clearance[self.steps.offsets[edges]])
        if not missing.any():
            return
        index = _step_index(self.steps, edges[missing])
        self.step_clearance[index] = self.clearance_map(store.states_after[_step_index(store, np.flatnonzero(missing)),
                                                                           :2])

    def ratios(self, edges: np.ndarray, i: np.ndarray, j: np.ndarray, compute: bool = True) -> np.ndarray:
        """r_e(p_i, q_j) for triples (edges[n], i[n], j[n]), computing missing entries. Shape (n,).

        An index at or above S_COUNT (over the top of the grid) gives +inf;
        with ``compute=False`` a missing entry gives NaN (a cache peek).
        """
        edges = np.asarray(edges, np.int64)
        i = np.asarray(i, np.int64)
        j = np.asarray(j, np.int64)
        out = np.full(edges.shape, np.inf)
        valid = (i < S_COUNT) & (j < S_COUNT)
        if not valid.any():
            return out
        keys = (edges[valid] * S_COUNT + i[valid]) * S_COUNT + j[valid]
        values = self.store.get(keys)
        todo = np.isnan(values)
        if compute and todo.any():
            missing, where = np.unique(keys[todo], return_inverse=True)
            edge, rest = np.divmod(missing, S_COUNT * S_COUNT)
            row, col = np.divmod(rest, S_COUNT)
            distinct, which = np.unique(edge, return_inverse=True)
            store = self.steps.select(distinct)                # only these edges' steps
            self._clearances(distinct, store)
            # NaN (a degenerate step) would read as "missing" forever; +inf rejects, which is conservative.
            computed = np.nan_to_num(self._compute(edge, which.reshape(-1), store, GRID[row], GRID[col]), nan=np.inf)
            self.store.put(missing, computed)
            self.entries_computed += len(missing)
            values[todo] = computed[where.reshape(-1)]
        out[valid] = values
        return out

    def _compute(self, edges: np.ndarray, which: np.ndarray, store: EdgeSteps, p: np.ndarray,
                 q: np.ndarray) -> np.ndarray:
        """max_t λ_max(F_t(diag(p, p, q))_xy) / c_t² by sequential EKF steps, all triples advanced together."""
        lengths = store.lengths[which]
        order = np.argsort(-lengths, kind="stable")           # longest first: active triples are a prefix
        offsets = store.offsets[which][order]
        table_offsets = self.steps.offsets[edges][order]
        lengths = lengths[order]
        current = np.zeros((len(edges), 3, 3))
        current[:, 0, 0] = current[:, 1, 1] = p[order]
        current[:, 2, 2] = q[order]
        worst = np.zeros(len(edges))
        for t in range(int(lengths[0]) if lengths.size else 0):
            active = int(np.count_nonzero(lengths > t))
            index = offsets[:active] + t
            current[:active] = ekf.covariance_step(current[:active], store.G[index], store.R[index], store.M[index])
            clearance = self.step_clearance[table_offsets[:active] + t]
            spread = _lambda_max_xy(current[:active])
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(clearance > 0, spread / np.maximum(clearance, 1e-300) ** 2, np.inf)
            worst[:active] = np.maximum(worst[:active], ratio)
        out = np.empty_like(worst)
        out[order] = worst
        return out


def _step_index(steps: EdgeSteps, edges: np.ndarray) -> np.ndarray:
    lengths = steps.lengths[edges]
    starts = np.repeat(steps.offsets[edges], lengths)
    within = np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    return starts + within


def _roadmap_tables(roadmap) -> tuple[ClearanceMap, EdgeRiskTable]:
    """The roadmap's clearance map and edge table, cached on the roadmap (``caches["collision_risk"]``)."""
    cache = roadmap.caches.setdefault("collision_risk", {})
    key = (id(roadmap.steps), roadmap.edge_count, id(roadmap.world))
    entry = cache.get("entry")
    if entry is None or entry[0] != key:
        clearance = entry[1] if entry is not None and entry[0][2] == key[2] else ClearanceMap(roadmap.world)
        entry = (key, clearance, EdgeRiskTable(roadmap.steps, clearance))
        cache["entry"] = entry
    return entry[1], entry[2]


def _round_up(i: np.ndarray, j: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid indices rounded up to multiples of ``step`` (at most the top of the grid)."""
    return np.minimum(-(-i // step) * step, S_COUNT - 1), np.minimum(-(-j // step) * step, S_COUNT - 1)


class QueryRisk:
    """Edge admissibility under a collision-probability bound δ for one query.

    Parameters
    ----------
    query : Query
    max_collision_probability : float
        δ in (0, 1]; 1 switches the check off.
    bound : {"block", "isotropic"}
        ``block``: the staircase of dominating diag(p, p, q) (module
        docstring). ``isotropic``: the s↑ I bound it replaced, kept for
        comparisons (``plan_query(..., collision_bound=)``); both are
        conservative and monotone.
    """

    def __init__(self, query, max_collision_probability: float, bound: str = "block") -> None:
        if bound not in BOUNDS:
            raise ValueError(f"bound: must be one of {', '.join(BOUNDS)}, got {bound!r}")
        self.query = query
        self.delta = float(max_collision_probability)
        self.k = sigma_multiplier(max_collision_probability)
        self.limit = 1.0 / (self.k * self.k) if self.k > 0 else np.inf     # B_e(Σ0) ≤ 1/k²
        self.active = self.delta < 1.0
        self.points = dominating_points if bound == "block" else isotropic_points
        roadmap = query.roadmap
        self.base = roadmap.edge_count
        # Length scale of the admissible() heuristic only (which point to try first), never of the answer.
        self.length_scale = float(np.median(roadmap.edge_length)) if len(roadmap.edge_length) else 1.0
        if self.active:
            clearance, self.roadmap_table = _roadmap_tables(roadmap)
            cached = query.caches.get("collision_risk")
            if cached is None or cached.clearance_map is not clearance:
                cached = EdgeRiskTable(query.extra_steps, clearance)
                query.caches["collision_risk"] = cached
            self.extra_table = cached

    @staticmethod
    def _runs(covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(one covariance per run of equal ones (u, 3, 3), run index of each input (n,)).

        The searches pass each label's covariance repeated over its out-edges;
        a linear scan finds the repeats (np.unique's sort would cost more than
        the duplicates it saves).
        """
        flat = covariances.reshape(len(covariances), 9)
        new_run = np.concatenate([[True], np.any(flat[1:] != flat[:-1], axis=1)])
        return covariances[new_run], np.cumsum(new_run) - 1

    @staticmethod
    def _expand(rows: np.ndarray, i: np.ndarray, j: np.ndarray, inverse: np.ndarray, runs: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points of run ``inverse[n]`` for every pair n: (pair index (m,), i (m,), j (m,)), pairs non-decreasing."""
        counts = np.bincount(rows, minlength=runs)
        first = np.cumsum(counts) - counts
        per_pair = counts[inverse]
        pair = np.repeat(np.arange(inverse.size), per_pair)
        point = np.repeat(first[inverse] - np.cumsum(per_pair) + per_pair, per_pair) + np.arange(pair.size)
        return pair, i[point], j[point]

    def _pairs_points(self, edge_ids: np.ndarray, covariances: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every dominating point of every pair: (pair index (m,), i (m,), j (m,)), pair indices non-decreasing."""
        unique, inverse = self._runs(covariances)
        return self._expand(*self.points(unique), inverse, len(unique))

    def _lookup(self, edges: np.ndarray, i: np.ndarray, j: np.ndarray, compute: bool = True) -> np.ndarray:
        """r_e(i, j) from the roadmap's or the query's table (NaN if missing and not ``compute``). Shape (m,)."""
        values = np.empty(edges.shape)
        base = edges < self.base
        if base.any():
            values[base] = self.roadmap_table.ratios(edges[base], i[base], j[base], compute)
        if (~base).any():
            values[~base] = self.extra_table.ratios(edges[~base] - self.base, i[~base], j[~base], compute)
        return values

    def ratios(self, edge_ids: np.ndarray, start_covariances: np.ndarray) -> np.ndarray:
        """B_e(Σ0) per (edge, start covariance) pair: the least r_e over Σ0's dominating points. Shape (n,).

        +inf when no grid point dominates Σ0.
        """
        edge_ids = np.asarray(edge_ids, np.int64).reshape(-1)
        covariances = np.asarray(start_covariances, float).reshape(-1, 3, 3)
        out = np.full(edge_ids.shape, np.inf)
        if edge_ids.size == 0:
            return out
        pair, i, j = self._pairs_points(edge_ids, covariances)
        np.minimum.at(out, pair, self._lookup(edge_ids[pair], i, j))
        return out

    def admissible(self, edge_ids: np.ndarray, start_covariances: np.ndarray) -> np.ndarray:
        """Mask of edges whose every step keeps k σ_max within the clearance from these start beliefs. Shape (n,).

        The same answer as ``ratios(...) <= limit`` (up to rounding at the
        limit), decided with few new table entries (each is an EKF sweep over
        the edge, and each batch of them a Python loop over the steps) and
        little work per pair. Because r_e is non-decreasing in i and in j:

        * a grid point above a dominating point also dominates Σ0, so if it
          passes, the edge passes. The head: the staircase point likeliest to
          pass (the least p + q·L², L the roadmap's median edge length: the
          heading variance q becomes ≈ q·L² of lateral variance over an
          edge), rounded up to every LATTICE-th grid value so that many
          covariances share it and it is mostly in the table already;
        * the corner (least i, least j) of the staircase, rounded down to the
          lattice, lies below every staircase point, so if it fails, the edge
          fails.

        Rounds 0 and 1 look up the head and the corner of every pair,
        computing the missing ones of the pairs the table does not decide in
        one batch; round 2 evaluates the staircase points of the pairs still
        undecided (edges near the limit).

        Parameters
        ----------
        edge_ids : ndarray of int, shape (n,)
        start_covariances : ndarray, shape (n, 3, 3)
            The belief at the start of each edge.

        Returns
        -------
        ndarray of bool, shape (n,)
        """
        edge_ids = np.asarray(edge_ids, np.int64).reshape(-1)
        if not self.active or edge_ids.size == 0:
            return np.ones(edge_ids.shape, bool)
        covariances = np.asarray(start_covariances, float).reshape(-1, 3, 3)
        unique, inverse = self._runs(covariances)
        rows, i, j = self.points(unique)
        runs = len(unique)
        # Per covariance: the head (staircase point rounded up to the lattice, the least p + q·L², L the
        # roadmap's median edge length) and the corner (least i and least j, rounded down).
        up_i, up_j = _round_up(i, j, LATTICE)
        order = np.lexsort((GRID[up_i] + GRID[up_j] * self.length_scale ** 2, rows))
        head = order[np.concatenate([[True], rows[order][1:] != rows[order][:-1]])] if order.size else order
        head_i = np.full(runs, S_COUNT)
        head_j = np.full(runs, S_COUNT)
        head_i[rows[head]], head_j[rows[head]] = up_i[head], up_j[head]
        low_i = np.full(runs, S_COUNT)
        low_j = np.full(runs, S_COUNT)
        np.minimum.at(low_i, rows, i)
        np.minimum.at(low_j, rows, j)
        low_i, low_j = low_i // LATTICE * LATTICE, low_j // LATTICE * LATTICE
        # Per pair: rounds 0 (what the table holds) and 1 (compute the missing heads and corners, one batch).
        count = edge_ids.size
        limit = self.limit
        candidates = np.flatnonzero(head_i[inverse] < S_COUNT)            # pairs with a dominating point
        ok = np.zeros(count, bool)
        fail = np.zeros(count, bool)
        triples = (np.concatenate([edge_ids[candidates]] * 2),
                   np.concatenate([head_i[inverse[candidates]], low_i[inverse[candidates]]]),
                   np.concatenate([head_j[inverse[candidates]], low_j[inverse[candidates]]]))
        known = self._lookup(*triples, compute=False)
        missing = np.isnan(known)
        if missing.any():
            undecided = np.tile(~((known[:candidates.size] <= limit) | (known[candidates.size:] > limit)), 2)
            todo = np.flatnonzero(missing & undecided)
            known[todo] = self._lookup(*(part[todo] for part in triples))
        ok[candidates] = known[:candidates.size] <= limit
        fail[candidates] = known[candidates.size:] > limit
        # Round 2: the staircase points of the pairs still undecided.
        rest = np.flatnonzero(~ok & ~fail)
        rest = rest[head_i[inverse[rest]] < S_COUNT]
        if rest.size:
            pair, pi, pj = self._expand(rows, i, j, inverse[rest], runs)
            np.logical_or.at(ok, rest[pair], self._lookup(edge_ids[rest[pair]], pi, pj) <= limit)
        return ok


def turns_admissible(risk: "QueryRisk", positions: np.ndarray, covariances: np.ndarray, steps: np.ndarray,
                     floor_variance: float) -> np.ndarray:
    """Mask of turns in place whose every step keeps k σ_max within the clearance of the node. Shape (n,).

    During a turn the position does not move and G = I: each step adds R,
    whose x-y block is at most ``floor_variance`` (the larger down/cross-range
    floor) in every direction, and each sweep only shrinks Σ. So every step's
    λ_max(Σ_xy) is at most λ_max(Σ_node,xy) + steps · floor_variance, and the
    turn is admissible when k² times that is within the clearance² of the node
    (conservative, and monotone in Σ_node like the edge test). A node passed
    straight through (no turn step) needs no check: the arriving edge's last
    step checked it.

    Parameters
    ----------
    risk : QueryRisk
    positions : ndarray, shape (n, 2)
        The nodes where the turns happen.
    covariances : ndarray, shape (n, 3, 3)
        Σ on arrival at the node.
    steps : ndarray of int, shape (n,)
        EKF steps of each turn.
    floor_variance : float
        max(down_floor², cross_floor²) of the control-noise law.
    """
    steps = np.asarray(steps)
    if not risk.active or steps.size == 0:
        return np.ones(steps.shape, bool)
    spread = _lambda_max_xy(np.asarray(covariances, float)) + steps * float(floor_variance)
    clearance = risk.roadmap_table.clearance_map(np.asarray(positions, float).reshape(-1, 2))
    return (steps == 0) | (risk.k * risk.k * spread <= clearance * clearance)


__all__ = ["BOUNDS", "ClearanceMap", "EdgeRiskTable", "GRID", "QueryRisk", "dominating_points",
           "grid_index", "isotropic_points", "lambda_max", "schur_heading", "sigma_multiplier", "turns_admissible"]
