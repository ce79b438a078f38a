"""Edge transfers of a query's new edges, composed step by step in compiled code.

Attaching a start to the roadmap adds ~10 edges of ~10 EKF steps each, and
their transfers are needed before the first expansion. The roadmap's
:func:`brm_ros.planning.roadmap.edges.edge_transfers` composes balanced trees of
numpy star products, batched so that an incremental update reproduces a full
build bit for bit; on a handful of edges that is ~0.8 ms of numpy call
overhead. Here each edge is folded step by step in one numba loop (~0.05 ms):

    S ← S ⋆ S^C ⋆ S^M     (prediction [[G, R], [0, Gᵀ]], update [[I, 0], [−M, I]])

which, for S = [[A, B], [C, D]], is

    A ← G A,  B ← R + G B Gᵀ,  D ← D Gᵀ                   (S ⋆ S^C: no inverse)
    P = (I + B M)⁻¹:  C ← C − D Pᵀ M A,  A ← P A,  B ← P B,  D ← D Pᵀ

((I + M B)⁻¹ = Pᵀ: B and M are symmetric), the same algebra as
:func:`brm_ros.core.star_product.step_layer` and ``star`` in another
evaluation order (tested to round-off against them). A query's transfers need
not match any roadmap edge's bits: no roadmap edge is ever recomputed from
them. Without numba (:func:`brm_ros.planning.jit.available`) the numpy
composition is used.
"""
from __future__ import annotations

import numpy as np

from brm_ros.planning import jit
from brm_ros.planning.roadmap.edges import EdgeSteps, edge_transfers

_kernel = None


def _inverse_pivoted(a: np.ndarray, out: np.ndarray) -> None:
    """out = a⁻¹ (3 × 3) by Gauss-Jordan elimination with partial pivoting."""
    work = np.empty((3, 6))
    for i in range(3):
        for j in range(3):
            work[i, j] = a[i, j]
            work[i, 3 + j] = 1.0 if i == j else 0.0
    for column in range(3):
        pivot = column
        for row in range(column + 1, 3):
            if abs(work[row, column]) > abs(work[pivot, column]):
                pivot = row
        if pivot != column:
            for j in range(6):
                work[column, j], work[pivot, j] = work[pivot, j], work[column, j]
        scale = 1.0 / work[column, column]
        for j in range(6):
            work[column, j] *= scale
        for row in range(3):
            if row != column:
                factor = work[row, column]
                for j in range(6):
                    work[row, j] -= factor * work[column, j]
    for i in range(3):
        for j in range(3):
            out[i, j] = work[i, 3 + j]


def _compose(G: np.ndarray, R: np.ndarray, M: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Transfer of every edge: the star product of its steps' layers. Shape (E, 6, 6)."""
    edges = offsets.shape[0] - 1
    out = np.empty((edges, 6, 6))
    A, B, C, D = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    T1, T2, F, P = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for e in range(edges):
        for i in range(3):
            for j in range(3):
                A[i, j] = 1.0 if i == j else 0.0
                B[i, j] = 0.0
                C[i, j] = 0.0
                D[i, j] = 1.0 if i == j else 0.0
        for t in range(offsets[e], offsets[e + 1]):
            g, r, m = G[t], R[t], M[t]
            for i in range(3):                          # S ⋆ S^C
                for j in range(3):
                    T1[i, j] = g[i, 0] * A[0, j] + g[i, 1] * A[1, j] + g[i, 2] * A[2, j]
                    T2[i, j] = g[i, 0] * B[0, j] + g[i, 1] * B[1, j] + g[i, 2] * B[2, j]
            for i in range(3):
                for j in range(3):
                    A[i, j] = T1[i, j]
                    B[i, j] = r[i, j] + T2[i, 0] * g[j, 0] + T2[i, 1] * g[j, 1] + T2[i, 2] * g[j, 2]
                    T1[i, j] = D[i, 0] * g[j, 0] + D[i, 1] * g[j, 1] + D[i, 2] * g[j, 2]
            for i in range(3):
                for j in range(3):
                    D[i, j] = T1[i, j]
            informative = False
            for i in range(3):
                for j in range(3):
                    if m[i, j] != 0.0:
                        informative = True
            if not informative:                          # S^M = I: nothing to do
                continue
            for i in range(3):                          # ⋆ S^M, P = (I + B M)⁻¹
                for j in range(3):
                    F[i, j] = (1.0 if i == j else 0.0) + B[i, 0] * m[0, j] + B[i, 1] * m[1, j] + B[i, 2] * m[2, j]
            _inverse_pivoted(F, P)
            for i in range(3):                          # T1 = Pᵀ M A, T2 = D Pᵀ
                for j in range(3):
                    F[i, j] = m[i, 0] * A[0, j] + m[i, 1] * A[1, j] + m[i, 2] * A[2, j]
                    T2[i, j] = D[i, 0] * P[j, 0] + D[i, 1] * P[j, 1] + D[i, 2] * P[j, 2]
            for i in range(3):
                for j in range(3):
                    T1[i, j] = P[0, i] * F[0, j] + P[1, i] * F[1, j] + P[2, i] * F[2, j]
            for i in range(3):
                for j in range(3):
                    C[i, j] -= D[i, 0] * T1[0, j] + D[i, 1] * T1[1, j] + D[i, 2] * T1[2, j]
            for i in range(3):
                for j in range(3):
                    F[i, j] = P[i, 0] * A[0, j] + P[i, 1] * A[1, j] + P[i, 2] * A[2, j]
                    T1[i, j] = P[i, 0] * B[0, j] + P[i, 1] * B[1, j] + P[i, 2] * B[2, j]
            for i in range(3):
                for j in range(3):
                    A[i, j], D[i, j] = F[i, j], T2[i, j]
            for i in range(3):                          # keep B exactly symmetric
                for j in range(i, 3):
                    value = 0.5 * (T1[i, j] + T1[j, i])
                    B[i, j], B[j, i] = value, value
        for i in range(3):
            for j in range(3):
                out[e, i, j], out[e, i, 3 + j] = A[i, j], B[i, j]
                out[e, 3 + i, j], out[e, 3 + i, 3 + j] = C[i, j], D[i, j]
    return out


_helpers_compiled = False


def compile_helpers() -> None:
    """Replace the helpers by their jitted versions (once; compiled lazily on first call)."""
    global _inverse_pivoted, _helpers_compiled
    if not _helpers_compiled:
        _inverse_pivoted = jit.njit(_inverse_pivoted)
        _helpers_compiled = True


def _compiled():
    global _kernel
    if _kernel is None:
        compile_helpers()
        _kernel = jit.njit(_compose)
    return _kernel


def query_edge_transfers(steps: EdgeSteps) -> np.ndarray:
    """Transfers of a query end's edges (:func:`_compose`; numpy's composition without numba). Shape (E, 6, 6).

    Parameters
    ----------
    steps : EdgeSteps
    """
    if not jit.available():
        return edge_transfers(steps)
    return _compiled()(np.ascontiguousarray(steps.G, float), np.ascontiguousarray(steps.R, float),
                       np.ascontiguousarray(steps.M, float), np.asarray(steps.offsets, np.int64))


def warm_up() -> None:
    """Compile (or load from the cache) the composition kernel now."""
    if jit.available():
        eye = np.eye(3)[None]
        _compiled()(eye, np.zeros((1, 3, 3)), eye, np.array([0, 1], np.int64))


__all__ = ["query_edge_transfers", "warm_up"]
