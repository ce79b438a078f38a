"""Composition of many one-step operators into one, vectorised over edges.

Both factored forms of the EKF (the symplectic transfer ζ and the scattering
matrix S) are associative, so the L steps of an edge can be combined as a
balanced tree: ⌈log2 L⌉ vectorised rounds instead of L - 1 Python iterations,
and every edge of a batch is combined in the same numpy call. Edges of unequal
length are padded with identity steps, which are exact no-ops in both forms.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

#: ``combine(earlier (..., k, k), later (..., k, k)) -> (..., k, k)``.
Combine = Callable[[np.ndarray, np.ndarray], np.ndarray]


def tree_reduce(steps: np.ndarray, combine: Combine) -> np.ndarray:
    """Combine ``steps[..., 0, :, :]`` … ``steps[..., L-1, :, :]`` in time order.

    Parameters
    ----------
    steps : ndarray, shape (..., L, k, k), L >= 1
        One operator per step, earliest first.
    combine : callable
        Associative ``combine(earlier, later)``.

    Returns
    -------
    ndarray, shape (..., k, k)
    """
    if steps.shape[-3] < 1:
        raise ValueError("steps: need at least one step to compose")
    while steps.shape[-3] > 1:
        count = steps.shape[-3]
        paired = combine(steps[..., 0:count - 1:2, :, :], steps[..., 1:count:2, :, :])
        if count % 2:
            paired = np.concatenate([paired, steps[..., count - 1:, :, :]], axis=-3)
        steps = paired
    return steps[..., 0, :, :]


def ragged_reduce(steps: np.ndarray, lengths: np.ndarray, combine: Combine,
                  identity: np.ndarray, *, chunk_steps: int = 200_000) -> np.ndarray:
    """Compose each edge's run of steps; edges of similar length are batched.

    Edges are sorted by length and processed in chunks of about ``chunk_steps``
    padded steps, which bounds memory and keeps the padding small.

    Parameters
    ----------
    steps : ndarray, shape (sum(lengths), k, k)
    lengths : ndarray of int, shape (E,)
    combine : callable
        Associative ``combine(earlier, later)``.
    identity : ndarray, shape (k, k)
        Neutral element of ``combine``.
    chunk_steps : int
        Padded steps per vectorised batch.

    Returns
    -------
    ndarray, shape (E, k, k)
    """
    lengths = np.asarray(lengths, dtype=np.int64)
    k = identity.shape[-1]
    out = np.empty((lengths.size, k, k))
    if lengths.size == 0:
        return out
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    order = np.argsort(lengths, kind="stable")
    begin = 0
    while begin < order.size:
        # Sorted ascending: the chunk's longest edge is its last; grow while it fits.
        end = begin + 1
        while end < order.size and (end + 1 - begin) * int(lengths[order[end]]) <= chunk_steps:
            end += 1
        chunk = order[begin:end]
        longest = int(lengths[chunk[-1]])
        index = starts[chunk][:, None] + np.arange(longest)
        valid = np.arange(longest) < lengths[chunk][:, None]
        block = np.where(valid[..., None, None], steps[np.minimum(index, steps.shape[0] - 1)], identity)
        out[chunk] = tree_reduce(block, combine)
        begin = end
    return out
