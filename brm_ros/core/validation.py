"""Input checks shared by the core: clear ``ValueError`` instead of silent NaN.

Every public core function validates what a caller hands it, and names the
argument in the message, so that a bad covariance is reported where it enters
instead of surfacing as NaN three modules later.
"""
from __future__ import annotations

import math

import numpy as np

#: Relative tolerance for symmetry and for negative eigenvalues of a covariance.
PSD_RELATIVE_TOLERANCE = 1e-9
#: Arrays up to this size are checked element by element in Python (faster than numpy's dispatch there).
_SMALL = 16


def finite_array(name: str, value, *, trailing_shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float64 array after checking shape and finiteness.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like
        The input.
    trailing_shape : tuple of int, optional
        Required trailing dimensions, e.g. ``(3, 3)``; leading batch dimensions
        are free.

    Returns
    -------
    ndarray, float64

    Raises
    ------
    ValueError
        Wrong trailing shape, or any NaN / infinity.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name}: not a numeric array ({error})") from None
    if trailing_shape is not None:
        k = len(trailing_shape)
        if array.ndim < k or array.shape[array.ndim - k:] != tuple(trailing_shape):
            raise ValueError(
                f"{name}: expected shape (..., {', '.join(map(str, trailing_shape))}), got {array.shape}")
    # This runs on every motion step and range reading (tens per simulated step), on arrays of 2-9
    # numbers, where numpy's dispatch (isfinite, then all) took longer than the test itself: small arrays
    # are checked as Python floats (every element, the same test).
    if not (all(map(math.isfinite, array.ravel().tolist())) if array.size <= _SMALL
            else np.isfinite(array).all()):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return array


def covariance_array(name: str, value, dim: int = 3) -> np.ndarray:
    """Check a stack of covariance matrices: finite, symmetric, positive semi-definite.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like, shape (..., dim, dim)
        Covariance matrices.
    dim : int
        Matrix size.

    Returns
    -------
    ndarray, shape (..., dim, dim)
        The input as float64, exactly symmetrised (``(S + Sᵀ) / 2``).

    Raises
    ------
    ValueError
        Wrong shape, non-finite entries, asymmetry beyond
        :data:`PSD_RELATIVE_TOLERANCE`, or a negative eigenvalue below
        ``-PSD_RELATIVE_TOLERANCE * max|eigenvalue|``.
    """
    array = finite_array(name, value, trailing_shape=(dim, dim))
    scale = np.max(np.abs(array), axis=(-2, -1), keepdims=True)
    scale = np.where(scale > 0, scale, 1.0)
    asymmetry = np.abs(array - np.swapaxes(array, -1, -2)) / scale
    if np.any(asymmetry > PSD_RELATIVE_TOLERANCE):
        raise ValueError(f"{name}: covariance is not symmetric (max relative asymmetry {asymmetry.max():.3g})")
    array = 0.5 * (array + np.swapaxes(array, -1, -2))
    eigenvalues = np.linalg.eigvalsh(array)
    largest = np.max(np.abs(eigenvalues), axis=-1, keepdims=True)
    if np.any(eigenvalues < -PSD_RELATIVE_TOLERANCE * np.maximum(largest, np.finfo(float).tiny)):
        raise ValueError(
            f"{name}: covariance is not positive semi-definite (smallest eigenvalue {eigenvalues.min():.3g})")
    return array


def nonnegative(name: str, value: float) -> float:
    """Return ``value`` as float after checking it is finite and ``>= 0``."""
    number = float(value)
    if not np.isfinite(number) or number < 0:
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
    return number


def positive(name: str, value: float) -> float:
    """Return ``value`` as float after checking it is finite and ``> 0``."""
    number = float(value)
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return number
