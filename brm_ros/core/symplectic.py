"""One-step transfer functions in symplectic form (paper §5; doc/models.md).

Factor the covariance as Σ = B C⁻¹. One EKF step is then linear in (B, C)::

    [B; C]_t = ζ_t [B; C]_{t-1},   ζ_t = [[G,  R G⁻ᵀ], [M G,  G⁻ᵀ + M R G⁻ᵀ]]

and an edge of L steps is the single 2n × 2n matrix ζ_edge = ζ_L ⋯ ζ_1. For any
start covariance Σ0: [B; C] = ζ_edge [Σ0; I], Σ = B C⁻¹.

This is the paper's form. It is exact in exact arithmetic but the product of
many symplectic matrices is badly conditioned: for long edges with strong range
information its condition number reaches 1e20 and B C⁻¹ loses every digit.
The planner therefore uses the scattering form (:mod:`brm_ros.core.star_product`);
this module is kept as the paper's reference and is tested where it holds.
"""
from __future__ import annotations

import numpy as np

from .composition import ragged_reduce, tree_reduce
from .validation import covariance_array, finite_array


def one_step_transfer(G, R, M) -> np.ndarray:
    """ζ for one predict-then-update EKF step.

    Parameters
    ----------
    G : array_like, shape (..., n, n)
        Motion Jacobian (invertible).
    R : array_like, shape (..., n, n)
        Process noise.
    M : array_like, shape (..., n, n)
        Measurement information.

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    G = np.asarray(G, float)
    R = np.asarray(R, float)
    M = np.asarray(M, float)
    n = G.shape[-1]
    G_inv_T = np.swapaxes(np.linalg.inv(G), -1, -2)
    R_G_inv_T = R @ G_inv_T
    shape = np.broadcast_shapes(G.shape, R.shape, M.shape)[:-2]
    zeta = np.empty(shape + (2 * n, 2 * n))
    zeta[..., :n, :n] = G
    zeta[..., :n, n:] = R_G_inv_T
    zeta[..., n:, :n] = M @ G
    zeta[..., n:, n:] = G_inv_T + M @ R_G_inv_T
    return zeta


def _later_times_earlier(earlier: np.ndarray, later: np.ndarray) -> np.ndarray:
    return later @ earlier


def compose_transfers(zetas) -> np.ndarray:
    """ζ_edge = ζ_L ⋯ ζ_1 for a batch of edges of equal length.

    Parameters
    ----------
    zetas : array_like, shape (..., L, 2n, 2n)
        One-step transfers, earliest first.

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    return tree_reduce(np.asarray(zetas, float), _later_times_earlier)


def edge_transfer(G, R, M) -> np.ndarray:
    """ζ_edge of edges given by their per-step linearisation.

    Parameters
    ----------
    G, R, M : array_like, shape (..., L, n, n)

    Returns
    -------
    ndarray, shape (..., 2n, 2n)
    """
    return compose_transfers(one_step_transfer(G, R, M))


def edge_transfers_ragged(G, R, M, lengths) -> np.ndarray:
    """ζ_edge of E edges with different step counts, steps stored edge after edge.

    Parameters
    ----------
    G, R, M : array_like, shape (sum(lengths), n, n)
    lengths : array_like of int, shape (E,)

    Returns
    -------
    ndarray, shape (E, 2n, 2n)
    """
    zetas = one_step_transfer(G, R, M)
    return ragged_reduce(zetas, lengths, _later_times_earlier, np.eye(zetas.shape[-1]))


def apply_transfer(zeta, initial) -> np.ndarray:
    """Σ = B C⁻¹ with [B; C] = ζ [Σ0; I].

    Parameters
    ----------
    zeta : array_like, shape (..., 2n, 2n)
    initial : array_like, shape (..., n, n)
        Σ0, validated as a covariance; broadcast against ``zeta``.

    Returns
    -------
    ndarray, shape (..., n, n)

    Raises
    ------
    ValueError
        C is numerically singular (the product has overflowed its precision).
    """
    zeta = finite_array("zeta", zeta)
    n = zeta.shape[-1] // 2
    initial = covariance_array("initial", initial, dim=n)
    B = zeta[..., :n, :n] @ initial + zeta[..., :n, n:]
    C = zeta[..., n:, :n] @ initial + zeta[..., n:, n:]
    # Σ = B C⁻¹  ⇔  Cᵀ Σᵀ = Bᵀ.
    try:
        covariance = np.swapaxes(np.linalg.solve(np.swapaxes(C, -1, -2), np.swapaxes(B, -1, -2)), -1, -2)
    except np.linalg.LinAlgError:
        covariance = np.full(B.shape, np.nan)
    if not np.all(np.isfinite(covariance)):
        raise ValueError("zeta: C is numerically singular; the symplectic product has lost its "
                         "precision (use the scattering form, brm_ros.core.star_product)")
    return 0.5 * (covariance + np.swapaxes(covariance, -1, -2))


def symplectic_form(n: int) -> np.ndarray:
    """J = [[0, I], [-I, 0]], shape (2n, 2n); every ζ satisfies ζᵀ J ζ = J."""
    J = np.zeros((2 * n, 2 * n))
    J[:n, n:] = np.eye(n)
    J[n:, :n] = -np.eye(n)
    return J
