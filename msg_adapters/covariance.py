"""``geometry_msgs/PoseWithCovariance[Stamped]`` <-> planar Gaussian ``(mean (3,), cov (3, 3))``.

Layout
------
ROS stores a 6x6 covariance row-major over ``(x, y, z, rot_x, rot_y, rot_z)``,
so entry ``(i, j)`` is ``covariance[6 * i + j]``.  The planar state
``(x, y, yaw)`` maps to axes ``(0, 1, 5)``:

====  ====  ====  ====
      x     y     yaw
====  ====  ====  ====
x     0     1     5
y     6     7     11
yaw   30    31    35
====  ====  ====  ====

Unobserved slots (z, roll, pitch)
---------------------------------
When encoding, every entry outside those nine is 0 except the three diagonal
variances of z, roll and pitch (indices 14, 21, 28), which are set to
``unobserved_variance``.  Its default is **0.0**, which is what
``nav2_amcl`` publishes on ``/amcl_pose`` (only the planar entries are
non-zero) and what RViz's covariance display and Nav2's ``initialpose`` expect
from a 2-D localiser.  Pass e.g. ``unobserved_variance=1e6`` for consumers
(such as ``robot_localization``-style fusers) that read a large variance as
"this axis is not measured".

When decoding, only the nine planar entries are used; the rest of the matrix
must be finite but is otherwise ignored.  The planar 3x3 block must be
symmetric (``|C - C^T| <= 1e-9 max|C|``) and positive semi-definite (smallest
eigenvalue ``>= -1e-9 max|C|``); it is returned symmetrised.
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseWithCovariance, PoseWithCovarianceStamped
from std_msgs.msg import Header

from ._checks import checked_covariances, copy_header, finite_array, finite_scalar
from .poses import pose_to_xytheta, xytheta_to_pose

#: Axes of (x, y, yaw) in the ROS 6x6 (x, y, z, rot_x, rot_y, rot_z) covariance.
PLANAR_AXES = (0, 1, 5)
#: Axes of (z, rot_x, rot_y), the ones a planar estimate does not observe.
UNOBSERVED_AXES = (2, 3, 4)
#: Flat row-major index of the yaw variance.
YAW_VARIANCE_INDEX = 6 * 5 + 5


def covariance_6x6_from_planar(cov: np.ndarray, unobserved_variance: float = 0.0) -> np.ndarray:
    """Embed a planar (x, y, yaw) covariance in the flat ROS 6x6 layout.

    Parameters
    ----------
    cov : array_like, shape (3, 3)
        Symmetric PSD covariance of (x, y, yaw); m^2, m rad, rad^2.
    unobserved_variance : float
        Variance written on the z, roll and pitch diagonal (>= 0, finite).

    Returns
    -------
    ndarray, shape (36,), float64
        Row-major 6x6 covariance.

    Raises
    ------
    ValueError
        If ``cov`` is malformed or ``unobserved_variance`` negative/non-finite.
    """
    planar = checked_covariances(finite_array(cov, (3, 3), "covariance"), "covariance")
    fill = finite_scalar(unobserved_variance, "unobserved_variance")
    if fill < 0:
        raise ValueError(f"unobserved_variance: must be >= 0, got {fill!r}")
    full = np.zeros((6, 6))
    full[np.ix_(PLANAR_AXES, PLANAR_AXES)] = planar
    full[UNOBSERVED_AXES, UNOBSERVED_AXES] = fill
    return full.reshape(36)


def planar_from_covariance_6x6(covariance, field: str = "covariance") -> np.ndarray:
    """Extract and validate the (x, y, yaw) block of a flat ROS 6x6 covariance.

    Parameters
    ----------
    covariance : array_like, shape (36,)
        Row-major 6x6 covariance.
    field : str
        Name used in error messages.

    Returns
    -------
    ndarray, shape (3, 3)
        Symmetrised planar covariance.

    Raises
    ------
    ValueError
        On a wrong length, non-finite entries, or a planar block that is not
        symmetric or not positive semi-definite.
    """
    full = finite_array(covariance, (36,), field).reshape(6, 6)
    return checked_covariances(full[np.ix_(PLANAR_AXES, PLANAR_AXES)], field)


def pose_with_covariance_to_gaussian(msg: PoseWithCovariance) -> tuple[np.ndarray, np.ndarray]:
    """Planar Gaussian of a ``geometry_msgs/PoseWithCovariance``.

    Returns
    -------
    mean : ndarray, shape (3,)
        ``[x, y, yaw]``.
    cov : ndarray, shape (3, 3)
        Covariance of ``mean`` (indices 0, 1, 5 of the 6x6).

    Raises
    ------
    ValueError
        On a bad pose or covariance (see module notes).
    """
    mean = pose_to_xytheta(msg.pose, field="pose")
    return mean, planar_from_covariance_6x6(msg.covariance, field="covariance")


def gaussian_to_pose_with_covariance(
    mean: np.ndarray, cov: np.ndarray, unobserved_variance: float = 0.0
) -> PoseWithCovariance:
    """``geometry_msgs/PoseWithCovariance`` of a planar Gaussian.

    Parameters
    ----------
    mean : array_like, shape (3,)
        ``[x, y, yaw]``.
    cov : array_like, shape (3, 3)
        Symmetric PSD covariance of ``mean``.
    unobserved_variance : float
        Variance for z, roll and pitch (default 0.0, as amcl).

    Raises
    ------
    ValueError
        On wrong shapes, non-finite values or a non-symmetric/indefinite ``cov``.
    """
    return PoseWithCovariance(
        pose=xytheta_to_pose(mean),
        covariance=covariance_6x6_from_planar(cov, unobserved_variance),
    )


def pose_with_covariance_stamped_to_gaussian(
    msg: PoseWithCovarianceStamped,
) -> tuple[np.ndarray, np.ndarray]:
    """Planar Gaussian of a ``PoseWithCovarianceStamped`` (e.g. ``/amcl_pose``).

    The frame and stamp stay in ``msg.header``.

    Returns
    -------
    mean : ndarray, shape (3,)
    cov : ndarray, shape (3, 3)
    """
    return pose_with_covariance_to_gaussian(msg.pose)


def gaussian_to_pose_with_covariance_stamped(
    header: Header, mean: np.ndarray, cov: np.ndarray, unobserved_variance: float = 0.0
) -> PoseWithCovarianceStamped:
    """``PoseWithCovarianceStamped`` of a planar Gaussian (header copied).

    Parameters
    ----------
    header : std_msgs.msg.Header
    mean : array_like, shape (3,)
    cov : array_like, shape (3, 3)
    unobserved_variance : float
    """
    return PoseWithCovarianceStamped(
        header=copy_header(header),
        pose=gaussian_to_pose_with_covariance(mean, cov, unobserved_variance),
    )
