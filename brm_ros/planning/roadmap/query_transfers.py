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

def _kernels():
    """The kernel module, imported on first use (it imports numba)."""
    from brm_ros.planning.roadmap import _transfer_kernel
    return _transfer_kernel


def query_edge_transfers(steps: EdgeSteps) -> np.ndarray:
    """Transfers of a query end's edges (:func:`_transfer_kernel.compose`; numpy's composition without numba). Shape (E, 6, 6).

    Parameters
    ----------
    steps : EdgeSteps
    """
    if not jit.available():
        return edge_transfers(steps)
    return _kernels().compose(np.ascontiguousarray(steps.G, float), np.ascontiguousarray(steps.R, float),
                       np.ascontiguousarray(steps.M, float), np.asarray(steps.offsets, np.int64))


def warm_up() -> None:
    """Compile (or load from the cache) the composition kernel now."""
    if jit.available():
        eye = np.eye(3)[None]
        _kernels().compose(eye, np.zeros((1, 3, 3)), eye, np.array([0, 1], np.int64))


__all__ = ["query_edge_transfers", "warm_up"]
