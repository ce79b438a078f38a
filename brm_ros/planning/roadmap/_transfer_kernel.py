"""The compiled kernels of :mod:`brm_ros.planning.roadmap.query_transfers` (private).

Importing this module compiles nothing yet (numba compiles on the first call,
or loads its cache) but imports numba: :mod:`query_transfers` imports it only
when :func:`brm_ros.planning.jit.available`.
"""
from __future__ import annotations

import numpy as np

from brm_ros.planning import jit


@jit.njit
def inverse_pivoted(a: np.ndarray, out: np.ndarray) -> None:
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


@jit.njit
def compose(G: np.ndarray, R: np.ndarray, M: np.ndarray, offsets: np.ndarray) -> np.ndarray:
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
            inverse_pivoted(F, P)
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
