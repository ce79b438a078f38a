"""Geometry of planar covariance ellipses (numpy only, no ROS).

The ``n_sigma`` ellipse of a 2-D Gaussian with covariance ``C`` is the set
``{p : p^T C^-1 p = n_sigma^2}``.  Its semi-axes are ``n_sigma * sqrt(lambda)``
for the eigenvalues ``lambda`` of ``C`` and its major axis points along the
eigenvector of the largest eigenvalue.
"""
from __future__ import annotations

import numpy as np

#: Relative tolerance for symmetry and for negative eigenvalues (round-off).
_RELATIVE_TOLERANCE = 1e-9


def _validated_cov_xy(cov_xy: np.ndarray) -> np.ndarray:
    """Return ``cov_xy`` as float64 after checking shape, finiteness, symmetry and PSD.

    Parameters
    ----------
    cov_xy : array_like, shape (..., 2, 2)

    Returns
    -------
    ndarray, shape (..., 2, 2), float64

    Raises
    ------
    ValueError
        If the shape is not (..., 2, 2), or any matrix is non-finite,
        non-symmetric or not positive semi-definite.
    """
    cov = np.asarray(cov_xy, dtype=np.float64)
    if cov.ndim < 2 or cov.shape[-2:] != (2, 2):
        raise ValueError(f"cov_xy: expected shape (..., 2, 2), got {cov.shape}")
    if not np.all(np.isfinite(cov)):
        raise ValueError("cov_xy: contains non-finite values")
    scale = np.maximum(np.max(np.abs(cov), axis=(-2, -1)), np.finfo(np.float64).tiny)
    asymmetry = np.abs(cov[..., 0, 1] - cov[..., 1, 0])
    if np.any(asymmetry > _RELATIVE_TOLERANCE * scale):
        raise ValueError("cov_xy: matrix is not symmetric")
    return cov


def covariance_ellipse(
    cov_xy: np.ndarray, n_sigma: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Semi-axes and orientation of the ``n_sigma`` ellipse of 2x2 covariances.

    Parameters
    ----------
    cov_xy : array_like, shape (..., 2, 2)
        Symmetric positive semi-definite covariance(s) of (x, y), m^2.
    n_sigma : float
        Number of standard deviations (> 0).

    Returns
    -------
    semi_major : ndarray, shape (...)
        ``n_sigma * sqrt(largest eigenvalue)``, metres.
    semi_minor : ndarray, shape (...)
        ``n_sigma * sqrt(smallest eigenvalue)``, metres (0 for a singular matrix).
    angle : ndarray, shape (...)
        Angle of the major axis from the x axis, radians in (-pi/2, pi/2].
        A circle (isotropic covariance) has angle 0.

    Raises
    ------
    ValueError
        For a bad ``n_sigma``, a wrong shape, non-finite, non-symmetric or
        indefinite (eigenvalue < -1e-9 * max |entry|) matrices.

    Examples
    --------
    >>> a, b, t = covariance_ellipse(np.diag([4.0, 1.0]), n_sigma=1.0)
    >>> float(a), float(b), float(t)
    (2.0, 1.0, 0.0)
    """
    n_sigma = float(n_sigma)
    if not np.isfinite(n_sigma) or n_sigma <= 0:
        raise ValueError(f"n_sigma: must be a positive finite number, got {n_sigma!r}")
    cov = _validated_cov_xy(cov_xy)
    var_x = cov[..., 0, 0]
    var_y = cov[..., 1, 1]
    cov_xy_term = 0.5 * (cov[..., 0, 1] + cov[..., 1, 0])
    # Closed-form eigen-decomposition of a symmetric 2x2 matrix.
    mean = 0.5 * (var_x + var_y)
    radius = np.hypot(0.5 * (var_x - var_y), cov_xy_term)
    lambda_major = mean + radius
    lambda_minor = mean - radius
    scale = np.maximum(np.max(np.abs(cov), axis=(-2, -1)), np.finfo(np.float64).tiny)
    if np.any(lambda_minor < -_RELATIVE_TOLERANCE * scale):
        raise ValueError("cov_xy: matrix is not positive semi-definite")
    angle = 0.5 * np.arctan2(2.0 * cov_xy_term, var_x - var_y)
    angle = np.where(angle <= -np.pi / 2, angle + np.pi, angle)
    semi_major = n_sigma * np.sqrt(np.maximum(lambda_major, 0.0))
    semi_minor = n_sigma * np.sqrt(np.maximum(lambda_minor, 0.0))
    return semi_major, semi_minor, angle


def ellipse_polygon(
    center: np.ndarray, cov_xy: np.ndarray, n_sigma: float = 1.0, n_points: int = 36
) -> np.ndarray:
    """Closed polygon tracing the ``n_sigma`` covariance ellipse.

    Parameters
    ----------
    center : array_like, shape (2,)
        Ellipse centre (x, y), metres.
    cov_xy : array_like, shape (2, 2)
        Symmetric positive semi-definite covariance of (x, y), m^2.
    n_sigma : float
        Number of standard deviations (> 0).
    n_points : int
        Number of distinct vertices (>= 3).

    Returns
    -------
    ndarray, shape (n_points + 1, 2)
        Vertices in order; the last row equals the first so the outline closes.
        Vertex 0 lies at the positive end of the major axis.

    Raises
    ------
    ValueError
        For a non-finite ``center`` of the wrong shape, ``n_points < 3``, or a
        bad covariance (see :func:`covariance_ellipse`).
    """
    center = np.asarray(center, dtype=np.float64)
    if center.shape != (2,):
        raise ValueError(f"center: expected shape (2,), got {center.shape}")
    if not np.all(np.isfinite(center)):
        raise ValueError("center: contains non-finite values")
    cov = np.asarray(cov_xy, dtype=np.float64)
    if cov.shape != (2, 2):
        raise ValueError(f"cov_xy: expected shape (2, 2), got {cov.shape}")
    if int(n_points) != n_points or n_points < 3:
        raise ValueError(f"n_points: must be an integer >= 3, got {n_points!r}")
    n_points = int(n_points)
    semi_major, semi_minor, angle = covariance_ellipse(cov, n_sigma)
    t = np.linspace(0.0, 2.0 * np.pi, n_points, endpoint=False)
    local = np.stack([semi_major * np.cos(t), semi_minor * np.sin(t)], axis=-1)
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    vertices = center + local @ rotation.T
    return np.vstack([vertices, vertices[:1]])
