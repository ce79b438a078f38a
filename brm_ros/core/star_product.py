"""Scattering (Hamiltonian) form of the EKF and the Redheffer star product (paper §6; doc/models.md).

Each EKF half-step is a 2n × 2n "layer"::

    prediction  S^C = [[G, R], [0, Gᵀ]]        update  S^M = [[I, 0], [-M, I]]

and layers combine with the Redheffer star product ⋆, which is associative
with the 2n × 2n identity as neutral element. An edge of L predict-then-update
steps is S_edge = S^C_1 ⋆ S^M_1 ⋆ ⋯ ⋆ S^C_L ⋆ S^M_L. A start covariance Σ0 is
the boundary layer S0 = [[I, Σ0], [0, I]], and the covariance after the edge is
the upper-right block of S0 ⋆ S_edge::

    Σ_L = X + W (I - Σ0 Y)⁻¹ Σ0 Z,   S_edge = [[W, X], [Y, Z]]

Unlike the symplectic product (:mod:`brm_ros.core.symplectic`), every inverse
here is of I + (PSD)(PSD), so composing hundreds of steps with strong
measurements stays accurate to float64 round-off. This is the form the
planner stores per edge.
"""
from __future__ import annotations

import numpy as np

from .composition import ragged_reduce, tree_reduce
from .validation import covariance_array, finite_array


def _blocks(S: np.ndarray):
    n = S.shape[-1] // 2
    return S[..., :n, :n], S[..., :n, n:], S[..., n:, :n], S[..., n:, n:]


def _inverse(matrix: np.ndarray) -> np.ndarray:
    """Batched inverse; 3 × 3 by the adjugate (several times faster than LAPACK on tiny batches).

    Only used on matrices of the form I + (PSD)(PSD), whose eigenvalues are
    ≥ 1 in modulus: never singular. Its error grows with the condition
    number, as LU's, but faster: a large Σ meeting strong information (a
    sweep after a long dark stretch) makes it ~1e-13 of the result's scale
    where LU stays near 1e-15 (the compiled search uses pivoted elimination).
    """
    if matrix.shape[-1] != 3 or matrix.size < 9 * 16:  # LAPACK is quicker for a few matrices
        return np.linalg.inv(matrix)
    a, b, c = matrix[..., 0, 0], matrix[..., 0, 1], matrix[..., 0, 2]
    d, e, f = matrix[..., 1, 0], matrix[..., 1, 1], matrix[..., 1, 2]
    g, h, i = matrix[..., 2, 0], matrix[..., 2, 1], matrix[..., 2, 2]
    co_a, co_b, co_c = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co_a + b * co_b + c * co_c
    out = np.empty(matrix.shape)
    out[..., 0, 0], out[..., 1, 0], out[..., 2, 0] = co_a, co_b, co_c
    out[..., 0, 1], out[..., 1, 1], out[..., 2, 1] = c * h - b * i, a * i - c * g, b * g - a * h
    out[..., 0, 2], out[..., 1, 2], out[..., 2, 2] = b * f - c * e, c * d - a * f, a * e - b * d
    return out / det[..., None, None]


def star(first, second) -> np.ndarray:
    """Redheffer star product ``first ⋆ second`` (first is earlier in time).

    For ``first = [[A, B], [C, D]]`` and ``second = [[W, X], [Y, Z]]``::

        [[W (I - B Y)⁻¹ A,        X + W (I - B Y)⁻¹ B Z],
         [C + D (I - Y B)⁻¹ Y A,  D (I - Y B)⁻¹ Z      ]]

    Parameters
    ----------
    first, second : array_like, shape (..., 2n, 2n)

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    first = np.asarray(first, float)
    second = np.asarray(second, float)
    A, B, C, D = _blocks(first)
    W, X, Y, Z = _blocks(second)
    n = A.shape[-1]
    identity = np.eye(n)
    # W (I - B Y)⁻¹ and D (I - Y B)⁻¹ once each, shared by two blocks.
    W_F = W @ _inverse(identity - B @ Y)
    D_E = D @ _inverse(identity - Y @ B)
    out = np.empty(np.broadcast_shapes(first.shape, second.shape))
    # Products written straight into the blocks of ``out`` (no temporaries to copy; the same bits:
    # the same products, and x + y == y + x in floating point).
    upper_right, lower_left = out[..., :n, n:], out[..., n:, :n]
    np.matmul(W_F, A, out=out[..., :n, :n])
    np.matmul(W_F @ B, Z, out=upper_right)
    upper_right += X
    np.matmul(D_E @ Y, A, out=lower_left)
    lower_left += C
    np.matmul(D_E, Z, out=out[..., n:, n:])
    return out


def prediction_layer(G, R) -> np.ndarray:
    """S^C = [[G, R], [0, Gᵀ]].

    Parameters
    ----------
    G, R : array_like, shape (..., n, n)

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    G = np.asarray(G, float)
    R = np.asarray(R, float)
    n = G.shape[-1]
    out = np.zeros(np.broadcast_shapes(G.shape, R.shape)[:-2] + (2 * n, 2 * n))
    out[..., :n, :n] = G
    out[..., :n, n:] = R
    out[..., n:, n:] = np.swapaxes(G, -1, -2)
    return out


def update_layer(M) -> np.ndarray:
    """S^M = [[I, 0], [-M, I]].

    Parameters
    ----------
    M : array_like, shape (..., n, n)

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    M = np.asarray(M, float)
    n = M.shape[-1]
    out = np.zeros(M.shape[:-2] + (2 * n, 2 * n))
    out[..., :n, :n] = np.eye(n)
    out[..., n:, n:] = np.eye(n)
    out[..., n:, :n] = -M
    return out


def step_layer(G, R, M) -> np.ndarray:
    """S^C ⋆ S^M: one predict-then-update EKF step as one layer.

    Written out (with F = I + R M)::

        [[F⁻¹ G,          F⁻¹ R          ],
         [-Gᵀ M F⁻¹ G,    Gᵀ (I + M R)⁻¹ ]]

    with (I + M R)⁻¹ = F⁻ᵀ since R and M are symmetric: one inverse per step.

    Parameters
    ----------
    G, R, M : array_like, shape (..., n, n)

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    G = np.asarray(G, float)
    R = np.asarray(R, float)
    M = np.asarray(M, float)
    n = G.shape[-1]
    F_inv = _inverse(np.eye(n) + R @ M)
    G_T = np.swapaxes(G, -1, -2)
    G_T_F_inv_T = G_T @ np.swapaxes(F_inv, -1, -2)
    out = np.empty(np.broadcast_shapes(G.shape, R.shape, M.shape)[:-2] + (2 * n, 2 * n))
    out[..., :n, :n] = F_inv @ G
    out[..., :n, n:] = F_inv @ R
    out[..., n:, :n] = -(G_T_F_inv_T @ M @ G)
    out[..., n:, n:] = G_T_F_inv_T
    return out


def covariance_boundary(initial) -> np.ndarray:
    """Boundary layer of a start covariance, S0 = [[I, Σ0], [0, I]].

    Parameters
    ----------
    initial : array_like, shape (..., n, n)

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    initial = np.asarray(initial, float)
    n = initial.shape[-1]
    out = np.zeros(initial.shape[:-2] + (2 * n, 2 * n))
    out[..., :n, :n] = np.eye(n)
    out[..., n:, n:] = np.eye(n)
    out[..., :n, n:] = initial
    return out


def compose_layers(layers) -> np.ndarray:
    """S_1 ⋆ S_2 ⋆ ⋯ ⋆ S_L for a batch of equally long layer sequences.

    Parameters
    ----------
    layers : array_like, shape (..., L, 2n, 2n)
        Earliest first.

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    return tree_reduce(np.asarray(layers, float), star)


def edge_scattering(G, R, M) -> np.ndarray:
    """S_edge of edges given by their per-step linearisation (equal lengths).

    Parameters
    ----------
    G, R, M : array_like, shape (..., L, n, n)

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    return compose_layers(step_layer(G, R, M))


def edge_scattering_ragged(G, R, M, lengths, *, chunk_steps: int = 200_000) -> np.ndarray:
    """S_edge of E edges with different step counts, steps stored edge after edge.

    Parameters
    ----------
    G, R, M : array_like, shape (sum(lengths), n, n)
    lengths : array_like of int, shape (E,)
    chunk_steps : int
        Bound on padded steps per vectorised batch (memory).

    Returns
    -------
    ndarray, shape (E, 2n, 2n)
    """
    layers = step_layer(G, R, M)
    return ragged_reduce(layers, lengths, star, np.eye(layers.shape[-1]), chunk_steps=chunk_steps)


def apply_scattering(S, initial, *, validate: bool = True) -> np.ndarray:
    """Covariance after the edge from start covariance Σ0: X + W (I - Σ0 Y)⁻¹ Σ0 Z.

    Parameters
    ----------
    S : array_like, shape (..., 2n, 2n)
        Edge scattering matrix.
    initial : array_like, shape (..., n, n)
        Σ0 (broadcast against ``S``); may be singular (Σ0 = 0 is a perfectly
        known start).
    validate : bool
        Check ``initial`` is a finite PSD covariance (skip only on trusted
        hot paths whose inputs came out of this module).

    Returns
    -------
    ndarray, shape (..., n, n)
    """
    if validate:
        S = finite_array("S", S)
        initial = covariance_array("initial", initial, dim=S.shape[-1] // 2)
    W, X, Y, Z = _blocks(S)
    n = W.shape[-1]
    # I - Σ0 Y = I + Σ0 (-Y) with both PSD: eigenvalues ≥ 1, safe for the adjugate inverse.
    inner = _inverse(np.eye(n) - initial @ Y) @ initial
    covariance = X + W @ inner @ Z
    return 0.5 * (covariance + np.swapaxes(covariance, -1, -2))


def apply_scattering_information(S, information) -> np.ndarray:
    """Covariance after the edge from a start given as information Λ0 = Σ0⁻¹.

    Σ_L = X + W (Λ0 - Y)⁻¹ Z, which holds for singular Λ0; Λ0 = 0 is the
    paper's zero-information start (Σ0 → ∞), defined when the edge's own
    measurements make every state direction observable.

    Parameters
    ----------
    S : array_like, shape (..., 2n, 2n)
    information : array_like, shape (..., n, n)

    Returns
    -------
    ndarray, shape (..., n, n)

    Raises
    ------
    ValueError
        The posterior is unbounded (Λ0 - Y singular: some direction is never
        observed along the edge).
    """
    S = finite_array("S", S)
    n = S.shape[-1] // 2
    information = covariance_array("information", information, dim=n)
    W, X, Y, Z = _blocks(S)
    system = information - Y
    scale = np.linalg.norm(system, axis=(-2, -1))
    if np.any(np.linalg.cond(system) > 1e14) or np.any(scale == 0):
        raise ValueError("information: posterior covariance is unbounded "
                         "(a state direction is not observed along the edge)")
    covariance = X + W @ np.linalg.solve(system, Z)
    return 0.5 * (covariance + np.swapaxes(covariance, -1, -2))
