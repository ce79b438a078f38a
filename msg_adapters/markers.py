"""RViz ``visualization_msgs/MarkerArray`` of a planned path and its covariance ellipses.

Marker order and ids (all in one namespace, so RViz's per-namespace toggle and
``DELETEALL`` both cover everything published here):

* ``markers[0]``: ``DELETEALL`` so ellipses of a previous, longer plan vanish;
* id 0: ``LINE_STRIP`` through the waypoints (only when N >= 2, since RViz
  rejects a one-point strip);
* id ``1 + k * N + i``: closed ``LINE_STRIP`` of the ``sigmas[k]`` ellipse of
  waypoint ``i`` (x-y block of its covariance), coloured per sigma.

Geometry comes from :mod:`brm_ros.core.ellipse`; this module only builds messages.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from brm_ros.core.ellipse import ellipse_polygon

from ._checks import checked_covariances, copy_header, finite_array, finite_scalar

#: Path colour (blue).
PATH_COLOR = (0.1, 0.4, 1.0, 1.0)
#: Ellipse colours by position in ``sigmas``: green, orange, red, purple, then repeat.
SIGMA_COLORS = (
    (0.1, 0.8, 0.2, 0.9),
    (1.0, 0.55, 0.0, 0.8),
    (0.9, 0.1, 0.1, 0.7),
    (0.6, 0.2, 0.8, 0.7),
)


def _identity_pose() -> Pose:
    """Pose at the frame origin with the identity orientation."""
    return Pose(position=Point(x=0.0, y=0.0, z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def _line_strip(header: Header, namespace: str, marker_id: int, xy: np.ndarray,
                color: tuple[float, float, float, float], line_width: float) -> Marker:
    """``LINE_STRIP`` marker through ``xy`` (shape (M, 2)) at z = 0."""
    r, g, b, a = color
    return Marker(
        header=copy_header(header),
        ns=namespace,
        id=marker_id,
        type=Marker.LINE_STRIP,
        action=Marker.ADD,
        pose=_identity_pose(),
        scale=Vector3(x=line_width, y=0.0, z=0.0),
        color=ColorRGBA(r=r, g=g, b=b, a=a),
        points=[Point(x=float(x), y=float(y), z=0.0) for x, y in xy],
    )


def delete_all_marker(header: Header, namespace: str = "covariance") -> Marker:
    """A ``DELETEALL`` marker (removes previously published markers)."""
    return Marker(header=copy_header(header), ns=namespace, id=0, action=Marker.DELETEALL)


def covariance_markers(
    header: Header,
    poses: np.ndarray,
    covariances: np.ndarray,
    sigmas: Sequence[float] = (1.0, 3.0),
    namespace: str = "covariance",
    line_width: float = 0.02,
    n_points: int = 36,
) -> MarkerArray:
    """Markers drawing the path and the covariance ellipses of its waypoints.

    Parameters
    ----------
    header : std_msgs.msg.Header
        Frame and stamp of every marker (copied).
    poses : array_like, shape (N, 3)
        ``[x, y, yaw]`` waypoints.
    covariances : array_like, shape (N, 3, 3)
        Covariance of each waypoint's (x, y, yaw); the x-y block is drawn.
    sigmas : sequence of float
        Ellipse sizes in standard deviations (each > 0).
    namespace : str
        Marker namespace.
    line_width : float
        Line width in metres (> 0).
    n_points : int
        Vertices per ellipse (>= 3); each strip has ``n_points + 1`` points.

    Returns
    -------
    visualization_msgs.msg.MarkerArray
        ``DELETEALL`` first, then the path strip, then ``len(sigmas) * N``
        ellipse strips with distinct ids (see module docstring).

    Raises
    ------
    ValueError
        On wrong shapes, non-finite values, bad covariances, sigmas or width.
    """
    poses = finite_array(poses, (None, 3), "poses")
    n_waypoints = poses.shape[0]
    covariances = checked_covariances(
        finite_array(covariances, (n_waypoints, 3, 3), "covariances"), "covariances"
    )
    sigma_values = [finite_scalar(s, f"sigmas[{k}]") for k, s in enumerate(sigmas)]
    for k, sigma in enumerate(sigma_values):
        if sigma <= 0:
            raise ValueError(f"sigmas[{k}]: must be > 0, got {sigma!r}")
    line_width = finite_scalar(line_width, "line_width")
    if line_width <= 0:
        raise ValueError(f"line_width: must be > 0, got {line_width!r}")

    markers = [delete_all_marker(header, namespace)]
    if n_waypoints >= 2:
        markers.append(_line_strip(header, namespace, 0, poses[:, :2], PATH_COLOR, line_width))
    for k, sigma in enumerate(sigma_values):
        color = SIGMA_COLORS[k % len(SIGMA_COLORS)]
        for i in range(n_waypoints):
            outline = ellipse_polygon(poses[i, :2], covariances[i, :2, :2], sigma, n_points)
            markers.append(_line_strip(header, namespace, 1 + k * n_waypoints + i, outline, color, line_width))
    return MarkerArray(markers=markers)
