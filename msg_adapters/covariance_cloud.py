"""Per-waypoint covariance cloud: ``sensor_msgs/PointCloud2`` <-> poses, covariances, uncertainty.

One point per ``nav_msgs/Path`` waypoint.  The encoder writes this packed,
little-endian layout (``point_step`` = 68 bytes, no padding; ``height`` 1,
``width`` N, ``row_step`` = 68 N, ``is_dense`` True):

==========  ======  =======  ===================================
field       offset  type     meaning
==========  ======  =======  ===================================
x           0       FLOAT32  waypoint x (m)
y           4       FLOAT32  waypoint y (m)
z           8       FLOAT32  always 0 (so RViz can draw the cloud)
yaw         12      FLOAT32  waypoint yaw (rad)
cov_xx      16      FLOAT64  Var(x)
cov_xy      24      FLOAT64  Cov(x, y)
cov_xyaw    32      FLOAT64  Cov(x, yaw)
cov_yy      40      FLOAT64  Var(y)
cov_yyaw    48      FLOAT64  Cov(y, yaw)
cov_yawyaw  56      FLOAT64  Var(yaw)
uncertainty 64      FLOAT32  scalar uncertainty (e.g. trace) of the waypoint
==========  ======  =======  ===================================

Offsets are consecutive with no alignment padding: the FLOAT64 fields are
8-byte aligned inside the first point, but since 68 is not a multiple of 8 they
are not in later points.  Readers must therefore copy the fields out (numpy
structured dtypes with explicit offsets do; so does ``sensor_msgs_py``) rather
than cast the buffer to ``double*``.

The decoder does not assume this layout: it locates each required field by
name and reads it with its own offset, datatype and the cloud's endianness, so
clouds with extra fields, other orders, other numeric types or row padding
decode as well.  Poses come back as float64 from the FLOAT32 fields (so with
float32 precision, ~1e-7 relative).
"""
from __future__ import annotations

import array

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from ._checks import checked_covariances, copy_header, finite_array, message_bytes

POSE_FIELDS = ("x", "y", "z", "yaw")
COVARIANCE_FIELDS = ("cov_xx", "cov_xy", "cov_xyaw", "cov_yy", "cov_yyaw", "cov_yawyaw")
UNCERTAINTY_FIELD = "uncertainty"

#: (row, column) of each covariance field in the 3x3 (x, y, yaw) covariance.
_COVARIANCE_INDICES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))

#: PointField datatype constant -> numpy scalar type (without byte order).
_POINTFIELD_NUMPY_TYPES = {
    PointField.INT8: "i1",
    PointField.UINT8: "u1",
    PointField.INT16: "i2",
    PointField.UINT16: "u2",
    PointField.INT32: "i4",
    PointField.UINT32: "u4",
    PointField.FLOAT32: "f4",
    PointField.FLOAT64: "f8",
}
_NUMPY_TYPE_TO_POINTFIELD = {code: datatype for datatype, code in _POINTFIELD_NUMPY_TYPES.items()}

#: The encoder's layout: (name, numpy little-endian type) in field order.
CLOUD_LAYOUT: tuple[tuple[str, str], ...] = (
    tuple((name, "<f4") for name in POSE_FIELDS)
    + tuple((name, "<f8") for name in COVARIANCE_FIELDS)
    + ((UNCERTAINTY_FIELD, "<f4"),)
)
#: Packed structured dtype of one encoded point (itemsize 68).
CLOUD_DTYPE = np.dtype(list(CLOUD_LAYOUT), align=False)


def _point_fields(dtype: np.dtype) -> list[PointField]:
    """``PointField`` list (name, offset, datatype, count=1) of a packed structured dtype."""
    fields = []
    for name in dtype.names:
        field_dtype, offset = dtype.fields[name][:2]
        datatype = _NUMPY_TYPE_TO_POINTFIELD[field_dtype.str[1:]]
        fields.append(PointField(name=name, offset=int(offset), datatype=datatype, count=1))
    return fields


def covariances_to_cloud(
    header: Header, poses: np.ndarray, covariances: np.ndarray, uncertainty: np.ndarray
) -> PointCloud2:
    """Pack waypoint poses, covariances and uncertainties into a ``PointCloud2``.

    Parameters
    ----------
    header : std_msgs.msg.Header
        Frame and stamp (copied); use the Path's header.
    poses : array_like, shape (N, 3)
        ``[x, y, yaw]`` of each waypoint.
    covariances : array_like, shape (N, 3, 3)
        Symmetric PSD covariance of each waypoint's (x, y, yaw).
    uncertainty : array_like, shape (N,)
        Scalar uncertainty per waypoint.

    Returns
    -------
    sensor_msgs.msg.PointCloud2
        Layout in the module docstring.

    Raises
    ------
    ValueError
        On mismatched shapes, non-finite values or a bad covariance.
    """
    poses = finite_array(poses, (None, 3), "poses")
    n_points = poses.shape[0]
    covariances = checked_covariances(
        finite_array(covariances, (n_points, 3, 3), "covariances"), "covariances"
    )
    uncertainty = finite_array(uncertainty, (n_points,), "uncertainty")

    float32_max = float(np.finfo(np.float32).max)
    if np.any(np.abs(poses) > float32_max):
        raise ValueError("poses: value overflows the FLOAT32 fields x/y/yaw")
    if np.any(np.abs(uncertainty) > float32_max):
        raise ValueError("uncertainty: value overflows its FLOAT32 field")

    points = np.zeros(n_points, dtype=CLOUD_DTYPE)
    points["x"], points["y"], points["yaw"] = poses[:, 0], poses[:, 1], poses[:, 2]
    for name, (row, col) in zip(COVARIANCE_FIELDS, _COVARIANCE_INDICES):
        points[name] = covariances[:, row, col]
    points[UNCERTAINTY_FIELD] = uncertainty

    return PointCloud2(
        header=copy_header(header),
        height=1,
        width=n_points,
        fields=_point_fields(CLOUD_DTYPE),
        is_bigendian=False,
        point_step=CLOUD_DTYPE.itemsize,
        row_step=CLOUD_DTYPE.itemsize * n_points,
        data=array.array("B", points.tobytes()),
        is_dense=True,
    )


def _cloud_dtype(cloud: PointCloud2, names: tuple[str, ...]) -> np.dtype:
    """Structured dtype reading the named fields of ``cloud`` from one point.

    Raises
    ------
    ValueError
        On a missing field, an unknown datatype, count < 1, or a field that
        does not fit in ``point_step``.
    """
    by_name = {field.name: field for field in cloud.fields}
    byte_order = ">" if cloud.is_bigendian else "<"
    formats, offsets = [], []
    for name in names:
        field = by_name.get(name)
        if field is None:
            present = ", ".join(repr(f.name) for f in cloud.fields) or "none"
            raise ValueError(f"fields: required field {name!r} is missing (present: {present})")
        code = _POINTFIELD_NUMPY_TYPES.get(field.datatype)
        if code is None:
            raise ValueError(f"fields[{name!r}].datatype: unknown PointField datatype {field.datatype}")
        if field.count < 1:
            raise ValueError(f"fields[{name!r}].count: must be >= 1, got {field.count}")
        field_dtype = np.dtype(byte_order + code)
        if field.offset + field_dtype.itemsize > cloud.point_step:
            raise ValueError(
                f"fields[{name!r}].offset: {field.offset} + {field_dtype.itemsize} bytes "
                f"exceeds point_step {cloud.point_step}"
            )
        formats.append(field_dtype)  # count > 1: the first element is used
        offsets.append(field.offset)
    return np.dtype({"names": list(names), "formats": formats, "offsets": offsets,
                     "itemsize": cloud.point_step})


def _cloud_points(cloud: PointCloud2, dtype: np.dtype) -> np.ndarray:
    """Structured array, shape (height * width,), of the cloud's points (row padding dropped)."""
    if cloud.point_step <= 0 and cloud.width * cloud.height > 0:
        raise ValueError(f"point_step: must be > 0, got {cloud.point_step}")
    row_bytes = cloud.width * cloud.point_step
    if cloud.height > 0 and cloud.row_step < row_bytes:
        raise ValueError(
            f"row_step: {cloud.row_step} is less than width * point_step = {row_bytes}"
        )
    payload = message_bytes(cloud.data, "data")
    expected = cloud.height * cloud.row_step
    if payload.size != expected:
        raise ValueError(f"data: has {payload.size} bytes, expected height * row_step = {expected}")
    if cloud.width * cloud.height == 0:
        return np.zeros(0, dtype=dtype)
    rows = payload.reshape(cloud.height, cloud.row_step)[:, :row_bytes]
    return np.ascontiguousarray(rows).reshape(-1).view(dtype)


def cloud_to_covariances(cloud: PointCloud2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unpack a covariance cloud into poses, covariances and uncertainties.

    Fields are found by name (``x y yaw cov_xx cov_xy cov_xyaw cov_yy cov_yyaw
    cov_yawyaw uncertainty``; ``z`` and any other field are ignored) and read
    with their declared offset, datatype and the cloud's endianness.

    Parameters
    ----------
    cloud : sensor_msgs.msg.PointCloud2

    Returns
    -------
    poses : ndarray, shape (N, 3)
        ``[x, y, yaw]``, N = height * width.
    covariances : ndarray, shape (N, 3, 3)
        Symmetric covariances (upper triangle mirrored).
    uncertainty : ndarray, shape (N,)

    Raises
    ------
    ValueError
        On a missing field, inconsistent sizes (data length, row_step,
        point_step, offsets), non-finite values or an indefinite covariance.
    """
    names = ("x", "y", "yaw", *COVARIANCE_FIELDS, UNCERTAINTY_FIELD)
    points = _cloud_points(cloud, _cloud_dtype(cloud, names))
    n_points = points.shape[0]

    columns = {}
    for name in names:
        values = points[name].astype(np.float64)
        if not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise ValueError(f"{name}: non-finite value at point {bad}")
        columns[name] = values

    poses = np.stack([columns["x"], columns["y"], columns["yaw"]], axis=-1).reshape(n_points, 3)
    covariances = np.zeros((n_points, 3, 3))
    for name, (row, col) in zip(COVARIANCE_FIELDS, _COVARIANCE_INDICES):
        covariances[:, row, col] = columns[name]
        covariances[:, col, row] = columns[name]
    covariances = checked_covariances(covariances, "covariances")
    return poses, covariances, columns[UNCERTAINTY_FIELD]
