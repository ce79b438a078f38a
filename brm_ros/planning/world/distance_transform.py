"""Euclidean distance transform of an obstacle grid in one float64 array (no full-size temporaries).

``scipy.ndimage.distance_transform_edt`` computes a feature transform (two
int32 grids), the offsets to it (two more) and their squares in float64 (two
more) before the distance: ~5 × 8 bytes per cell, about 0.6 GB at peak for a
200 m × 200 m map at 5 cm. Here the exact squared distance is computed by
the separable algorithm of Felzenszwalb & Huttenlocher (2012): per column the
distance to the nearest obstacle cell of that column, then per row the lower
envelope of the parabolas (c − c')² + g(c')², written into the output in place.

The values are the same bits as scipy's: both give, for every cell, the
square root of the same integer, the minimum of dr² + dc² over the obstacle
cells (the envelope's breakpoints are compared with integer cell indices,
and a rational breakpoint is never within rounding of an integer it is not
equal to, so the envelope is exact).
"""
from __future__ import annotations

import math

import numpy as np

from brm_ros.planning.world import collision


def distance_transform(obstacles: np.ndarray) -> np.ndarray:
    """Distance (cells) from every cell centre to the nearest obstacle cell centre. Shape (H, W), float64.

    Parameters
    ----------
    obstacles : ndarray of bool, shape (H, W)
        At least one True cell (callers handle the empty grid).

    Returns
    -------
    ndarray, shape (H, W)
        ``scipy.ndimage.distance_transform_edt(~obstacles)``, bit for bit; the
        compiled transform when numba is available, else scipy's.
    """
    obstacles = np.ascontiguousarray(obstacles, dtype=bool)
    if not collision.compiled_available() or obstacles.ndim != 2 or not obstacles.any():
        from scipy import ndimage

        return ndimage.distance_transform_edt(~obstacles)
    out = np.empty(obstacles.shape)
    _transform(obstacles, out)
    return out


@collision._jit
def _transform(obstacles: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` with the distance transform: column pass into ``out``, then each row in place."""
    height, width = obstacles.shape
    unreached = np.int64(1) << np.int64(60)
    # 1. Per column, the distance (cells) to the nearest obstacle cell in the same column.
    for c in range(width):
        last = -1
        for r in range(height):
            if obstacles[r, c]:
                last = r
            out[r, c] = float(r - last) if last >= 0 else -1.0
        last = -1
        for r in range(height - 1, -1, -1):
            if obstacles[r, c]:
                last = r
            if last >= 0 and (out[r, c] < 0.0 or float(last - r) < out[r, c]):
                out[r, c] = float(last - r)
    # 2. Per row, the lower envelope of the parabolas (c - q)² + g(q)² over the columns q with an obstacle.
    f = np.empty(width, np.int64)
    v = np.empty(width, np.int64)
    z = np.empty(width + 1)
    for r in range(height):
        for q in range(width):
            g = out[r, q]
            f[q] = unreached if g < 0.0 else np.int64(g) * np.int64(g)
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
            out[r, q] = math.sqrt(float((q - p) * (q - p) + f[p]))


__all__ = ["distance_transform"]
