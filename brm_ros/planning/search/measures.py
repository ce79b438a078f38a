"""Scalar uncertainty measures of a covariance, used to rank beliefs in the search."""
from __future__ import annotations

from typing import Callable

import numpy as np

MEASURES = ("trace", "determinant", "max_eigenvalue")
BLOCKS = ("full", "position")

#: ``measure(covariances (..., 3, 3)) -> (...)``.
Measure = Callable[[np.ndarray], np.ndarray]


def make_measure(measure: str = "trace", block: str = "full") -> Measure:
    """The uncertainty measure by name.

    Parameters
    ----------
    measure : str
        ``trace`` (the paper's), ``determinant`` or ``max_eigenvalue``.
    block : str
        ``full`` (x, y, θ) or ``position`` (the x, y block only).

    Returns
    -------
    callable
        ``(..., 3, 3) -> (...)``; all three are monotone in the PSD order.
    """
    if measure not in MEASURES:
        raise ValueError(f"measure: unknown measure {measure!r} (choose from {', '.join(MEASURES)})")
    if block not in BLOCKS:
        raise ValueError(f"measure_block: unknown block {block!r} (choose from {', '.join(BLOCKS)})")
    size = 3 if block == "full" else 2

    if measure == "trace":
        def value(covariance: np.ndarray) -> np.ndarray:
            return np.trace(covariance[..., :size, :size], axis1=-2, axis2=-1)
    elif measure == "determinant":
        def value(covariance: np.ndarray) -> np.ndarray:
            return np.linalg.det(covariance[..., :size, :size])
    else:
        def value(covariance: np.ndarray) -> np.ndarray:
            return np.linalg.eigvalsh(covariance[..., :size, :size])[..., -1]
    value.__name__ = f"{measure}_{block}"
    return value
