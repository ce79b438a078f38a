"""Input checks shared by the adapters: every failure is a ``ValueError`` naming the field."""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from std_msgs.msg import Header

#: Relative tolerance for covariance symmetry and for negative eigenvalues.
COVARIANCE_RELATIVE_TOLERANCE = 1e-9


def finite_array(value, shape: tuple[int | None, ...], field: str) -> np.ndarray:
    """Return ``value`` as a float64 array after checking its shape and finiteness.

    Parameters
    ----------
    value : array_like
    shape : tuple of int or None
        Expected shape; ``None`` matches any length along that axis.
    field : str
        Name used in error messages.

    Returns
    -------
    ndarray, float64, of the expected shape

    Raises
    ------
    ValueError
        On a wrong shape or any NaN/inf entry.
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{field}: not convertible to a float array ({exc})") from None
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape)
    ):
        pretty = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{field}: expected shape {pretty}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise ValueError(f"{field}: non-finite value at index {tuple(int(i) for i in bad)}")
    return array


def finite_scalar(value, field: str) -> float:
    """Return ``value`` as a float, raising ``ValueError`` if it is not finite."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected a number, got {value!r}") from None
    if not np.isfinite(number):
        raise ValueError(f"{field}: must be finite, got {number!r}")
    return number


def checked_covariances(cov: np.ndarray, field: str) -> np.ndarray:
    """Check that a stack of square covariances is symmetric and PSD; return it symmetrised.

    Parameters
    ----------
    cov : ndarray, shape (..., n, n), float64, finite
    field : str
        Name used in error messages.

    Returns
    -------
    ndarray, shape (..., n, n)
        ``(cov + cov^T) / 2``.

    Raises
    ------
    ValueError
        If some ``|C - C^T| > 1e-9 * max|C|`` or some eigenvalue
        ``< -1e-9 * max|C|``.
    """
    if cov.size == 0:
        return cov.copy()
    scale = np.maximum(np.max(np.abs(cov), axis=(-2, -1)), np.finfo(np.float64).tiny)
    asymmetry = np.max(np.abs(cov - np.swapaxes(cov, -1, -2)), axis=(-2, -1))
    bad = np.flatnonzero(np.atleast_1d(asymmetry > COVARIANCE_RELATIVE_TOLERANCE * scale))
    if bad.size:
        where = f" (matrix {bad[0]})" if cov.ndim > 2 else ""
        raise ValueError(f"{field}: covariance is not symmetric{where}")
    symmetric = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    smallest = np.linalg.eigvalsh(symmetric)[..., 0]
    bad = np.flatnonzero(np.atleast_1d(smallest < -COVARIANCE_RELATIVE_TOLERANCE * scale))
    if bad.size:
        where = f" (matrix {bad[0]})" if cov.ndim > 2 else ""
        raise ValueError(
            f"{field}: covariance is not positive semi-definite{where}, "
            f"smallest eigenvalue {float(np.atleast_1d(smallest)[bad[0]]):.3g}"
        )
    return symmetric


def copy_header(header: Header, field: str = "header") -> Header:
    """Return an independent copy of ``header`` (messages must not share sub-messages).

    Raises
    ------
    ValueError
        If ``header`` lacks ``stamp``/``frame_id``.
    """
    try:
        stamp, frame_id = header.stamp, header.frame_id
        sec, nanosec = stamp.sec, stamp.nanosec
    except AttributeError:
        raise ValueError(f"{field}: expected a std_msgs/Header, got {type(header).__name__}") from None
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def message_bytes(data, field: str) -> np.ndarray:
    """View a message's ``uint8[]``/``int8[]`` payload as a flat uint8 array.

    Accepts ``array.array``, ``bytes``, ``memoryview``, numpy arrays and plain
    sequences of ints (slow path).

    Returns
    -------
    ndarray, shape (n_bytes,), uint8
    """
    try:
        return np.frombuffer(memoryview(data).cast("B"), dtype=np.uint8)
    except TypeError:
        pass
    try:
        values = np.asarray(list(data), dtype=np.int64)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected a byte sequence, got {type(data).__name__}") from None
    if values.size and (values.min() < -128 or values.max() > 255):
        raise ValueError(f"{field}: byte values must lie in -128..255")
    return values.astype(np.uint8)
