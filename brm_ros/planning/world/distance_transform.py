"""Euclidean distance transform of an obstacle grid, as exact squared distances (no full-size temporaries).

``scipy.ndimage.distance_transform_edt`` computes a feature transform (two
int32 grids), the offsets to it (two more) and their squares in float64 (two
more) before the distance: ~5 × 8 bytes per cell, about 0.6 GB at peak for a
200 m × 200 m map at 5 cm. Here the exact squared distance is computed by
the separable algorithm of Felzenszwalb & Huttenlocher (2012): per column the
distance to the nearest obstacle cell of that column, then per row the lower
envelope of the parabolas (c − c')² + g(c')², written into the output in place.
The output holds the integer squared distance (uint32, 4 bytes per cell, for
grids up to 46,340 cells a side; int64 beyond); its square root is the distance.

The distances are the same bits as scipy's: both give, for every cell, the
square root of the same integer, the minimum of dr² + dc² over the obstacle
cells (the envelope's breakpoints are compared with integer cell indices,
and a rational breakpoint is never within rounding of an integer it is not
equal to, so the envelope is exact).
"""
from __future__ import annotations

import math

import numpy as np

from brm_ros.planning.world import collision


def squared_distance_transform(obstacles: np.ndarray) -> np.ndarray:
    """Squared distance (cells²) from every cell centre to the nearest obstacle cell centre. Shape (H, W).

    Parameters
    ----------
    obstacles : ndarray of bool, shape (H, W)
        At least one True cell (callers handle the empty grid).

    Returns
    -------
    ndarray of uint32 (int64 for grids of 46,341 cells a side or more), shape (H, W)
        ``np.sqrt`` of it is ``scipy.ndimage.distance_transform_edt(~obstacles)``
        bit for bit (both are the correctly rounded root of the same integer).
        Compiled where numba is available; else from scipy's transform.
    """
    obstacles = np.ascontiguousarray(obstacles, dtype=bool)
    height, width = obstacles.shape
    dtype = np.uint32 if height * height + width * width < 2 ** 32 else np.int64
    if not collision.compiled_available() or not obstacles.any():
        from scipy import ndimage

        distance = ndimage.distance_transform_edt(~obstacles)
        return np.rint(distance * distance).astype(dtype)       # within an ulp of an integer < 2**53: exact
    out = np.empty(obstacles.shape, dtype=dtype)
    _transform(obstacles, out)
    return out


def distance_transform(obstacles: np.ndarray) -> np.ndarray:
    """``sqrt`` of :func:`squared_distance_transform`: scipy's ``distance_transform_edt(~obstacles)``. (H, W)."""
    return np.sqrt(squared_distance_transform(obstacles), dtype=float)


@collision._jit
def _transform(obstacles: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` with squared distances: column distances into ``out``, then each row in place."""
    height, width = obstacles.shape
    none = height + width + 1                              # "no obstacle in this column"
    unreached = np.int64(1) << np.int64(60)
    # 1. Per column, the distance (cells) to the nearest obstacle cell in the same column.
    for c in range(width):
        last = -1
        for r in range(height):
            if obstacles[r, c]:
                last = r
            out[r, c] = r - last if last >= 0 else none
        last = -1
        for r in range(height - 1, -1, -1):
            if obstacles[r, c]:
                last = r
            if last >= 0 and last - r < out[r, c]:
                out[r, c] = last - r
    # 2. Per row, the lower envelope of the parabolas (c - q)² + g(q)² over the columns q with an obstacle.
    f = np.empty(width, np.int64)
    v = np.empty(width, np.int64)
    z = np.empty(width + 1)
    for r in range(height):
        for q in range(width):
            g = np.int64(out[r, q])
            f[q] = unreached if g == none else g * g
        k = -1
        for q in range(width):
            if f[q] == unreached:
                continue
            if k < 0:
                k = 0
                v[0] = q
                z[0] = -math.inf
                z[1] = math.inf
                continue
            while True:
                p = v[k]
                s = float((f[q] + q * q) - (f[p] + p * p)) / float(2 * q - 2 * p)
                if s <= z[k] and k > 0:
                    k -= 1
                    continue
                if s <= z[k]:                            # k == 0: the new parabola is lower everywhere
                    v[0] = q
                    z[0] = -math.inf
                    z[1] = math.inf
                    break
                k += 1
                v[k] = q
                z[k] = s
                z[k + 1] = math.inf
                break
        k = 0
        for q in range(width):
            while z[k + 1] < q:
                k += 1
            p = v[k]
            out[r, q] = (q - p) * (q - p) + f[p]


__all__ = ["distance_transform", "squared_distance_transform"]
