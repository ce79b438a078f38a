"""Tests for msg_adapters: ROS 2 messages <-> planner numpy types.

Only message objects are built; no node is created and rclpy is not initialised.
"""
import os

# Keep any DDS traffic on loopback should something here ever touch the middleware.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", "57")

import array  # noqa: E402
import struct  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import (  # noqa: E402
    Point,
    Pose,
    PoseArray,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
)
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Path  # noqa: E402
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from brm_ros.planning.world.occupancy_map import MapError, OccupancyMap  # noqa: E402
from msg_adapters import (  # noqa: E402
    add_seconds,
    beacons_to_pose_array,
    cloud_to_covariances,
    covariance_markers,
    covariances_to_cloud,
    diagnostic_array,
    gaussian_to_pose_with_covariance,
    gaussian_to_pose_with_covariance_stamped,
    map_to_occupancy_grid,
    occupancy_grid_to_map,
    path_to_poses,
    planning_status,
    pose_array_to_beacons,
    pose_to_xytheta,
    pose_with_covariance_stamped_to_gaussian,
    pose_with_covariance_to_gaussian,
    poses_to_path,
    seconds_to_time,
    time_to_seconds,
    xytheta_to_pose,
)

# --------------------------------------------------------------------------- helpers


def header(frame_id: str = "map", sec: int = 1_700_000_000, nanosec: int = 250_000_000) -> Header:
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def angle_difference(a, b):
    return (np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi


coordinates = st.floats(-1e4, 1e4, allow_nan=False)
angles = st.floats(-np.pi, np.pi, allow_nan=False)


@st.composite
def covariance_3x3(draw) -> np.ndarray:
    """Random SPD 3x3 covariance: A A^T + eps I with bounded entries."""
    factor = draw(hnp.arrays(np.float64, (3, 3), elements=st.floats(-10, 10)))
    epsilon = draw(st.floats(1e-6, 1.0))
    return factor @ factor.T + epsilon * np.eye(3)


@st.composite
def planar_poses(draw, n: int) -> np.ndarray:
    xy = draw(hnp.arrays(np.float64, (n, 2), elements=coordinates))
    yaw = draw(hnp.arrays(np.float64, (n, 1), elements=angles))
    return np.hstack([xy, yaw])


# --------------------------------------------------------------------------- poses


@settings(max_examples=200, deadline=None)
@given(x=coordinates, y=coordinates, yaw=angles)
def test_pose_round_trip(x, y, yaw):
    pose = xytheta_to_pose([x, y, yaw])
    assert pose.position.z == 0.0
    q = pose.orientation
    assert q.x == 0.0 and q.y == 0.0
    assert q.z**2 + q.w**2 == pytest.approx(1.0)
    back = pose_to_xytheta(pose)
    assert back.shape == (3,)
    assert back[:2] == pytest.approx([x, y])
    assert angle_difference(back[2], yaw) == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(yaw=angles, scale=st.floats(1e-4, 1e4))
def test_yaw_robust_to_unnormalised_quaternion(yaw, scale):
    q = Quaternion(x=0.0, y=0.0, z=scale * np.sin(yaw / 2), w=scale * np.cos(yaw / 2))
    theta = pose_to_xytheta(Pose(orientation=q))[2]
    assert angle_difference(theta, yaw) == pytest.approx(0.0, abs=1e-9)


def test_yaw_of_tilted_quaternion_is_its_heading():
    # yaw 0.7 then roll 0.3 (z-y-x Euler): heading is still 0.7.
    yaw, roll = 0.7, 0.3
    cy, sy, cr, sr = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(roll / 2), np.sin(roll / 2)
    q = Quaternion(x=cy * sr, y=sy * sr, z=sy * cr, w=cy * cr)
    assert pose_to_xytheta(Pose(orientation=q))[2] == pytest.approx(yaw)


@pytest.mark.parametrize(
    "pose, field",
    [
        (Pose(orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)), "orientation"),
        (Pose(orientation=Quaternion(x=0.0, y=0.0, z=float("nan"), w=1.0)), "orientation.z"),
        (Pose(position=Point(x=float("nan"))), "position.x"),
        (Pose(position=Point(y=float("inf"))), "position.y"),
    ],
)
def test_bad_pose_raises(pose, field):
    with pytest.raises(ValueError, match=field):
        pose_to_xytheta(pose)


@pytest.mark.parametrize("xyt", [[0.0, 1.0], [0.0, 0.0, np.nan], [[0.0, 0.0, 0.0]]])
def test_bad_xytheta_raises(xyt):
    with pytest.raises(ValueError, match="xytheta"):
        xytheta_to_pose(xyt)


# --------------------------------------------------------------------------- PoseWithCovariance


def test_six_by_six_indices():
    cov = np.array([[1.0, 0.2, 0.3], [0.2, 2.0, 0.4], [0.3, 0.4, 3.0]])
    msg = gaussian_to_pose_with_covariance([1.0, 2.0, 0.5], cov)
    c = np.asarray(msg.covariance)
    assert c.shape == (36,) and c.dtype == np.float64
    assert c[0] == 1.0 and c[7] == 2.0 and c[35] == 3.0  # yaw variance at 35
    assert c[1] == c[6] == 0.2
    assert c[5] == c[30] == 0.3
    assert c[11] == c[31] == 0.4
    planar = {0, 1, 5, 6, 7, 11, 30, 31, 35}
    assert all(c[i] == 0.0 for i in range(36) if i not in planar)  # amcl convention


def test_unobserved_variance_parameter():
    msg = gaussian_to_pose_with_covariance([0.0, 0.0, 0.0], np.eye(3), unobserved_variance=1e6)
    c = np.asarray(msg.covariance).reshape(6, 6)
    np.testing.assert_array_equal(np.diag(c), [1.0, 1.0, 1e6, 1e6, 1e6, 1.0])
    assert np.count_nonzero(c - np.diag(np.diag(c))) == 0
    with pytest.raises(ValueError, match="unobserved_variance"):
        gaussian_to_pose_with_covariance([0.0, 0.0, 0.0], np.eye(3), unobserved_variance=-1.0)


def test_decodes_amcl_style_message():
    msg = PoseWithCovariance(pose=xytheta_to_pose([3.0, -1.0, 1.2]))
    cov = np.zeros(36)
    cov[0], cov[1], cov[6], cov[7], cov[35] = 0.25, 0.01, 0.01, 0.16, 0.07
    msg.covariance = cov
    mean, sigma = pose_with_covariance_to_gaussian(msg)
    np.testing.assert_allclose(mean, [3.0, -1.0, 1.2])
    np.testing.assert_array_equal(sigma, [[0.25, 0.01, 0.0], [0.01, 0.16, 0.0], [0.0, 0.0, 0.07]])


@settings(max_examples=200, deadline=None)
@given(pose=planar_poses(1), cov=covariance_3x3())
def test_pose_with_covariance_round_trip(pose, cov):
    msg = gaussian_to_pose_with_covariance(pose[0], cov)
    mean, sigma = pose_with_covariance_to_gaussian(msg)
    assert mean[:2] == pytest.approx(pose[0, :2])
    assert angle_difference(mean[2], pose[0, 2]) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(sigma, cov, rtol=0, atol=1e-12 * np.abs(cov).max())
    np.testing.assert_array_equal(sigma, sigma.T)


def test_pose_with_covariance_stamped_round_trip():
    h = header("odom")
    msg = gaussian_to_pose_with_covariance_stamped(h, [1.0, 2.0, -0.3], np.diag([0.1, 0.2, 0.3]))
    assert isinstance(msg, PoseWithCovarianceStamped)
    assert msg.header == h and msg.header is not h
    mean, cov = pose_with_covariance_stamped_to_gaussian(msg)
    np.testing.assert_allclose(mean, [1.0, 2.0, -0.3])
    np.testing.assert_allclose(cov, np.diag([0.1, 0.2, 0.3]))


def _pwc_with(index_values: dict[int, float]) -> PoseWithCovariance:
    cov = np.zeros(36)
    cov[[0, 7, 35]] = 1.0
    for i, v in index_values.items():
        cov[i] = v
    return PoseWithCovariance(pose=Pose(), covariance=cov)


@pytest.mark.parametrize(
    "entries, message",
    [
        ({1: 0.5}, "not symmetric"),  # cov[1] != cov[6]
        ({5: 0.1, 30: 0.2}, "not symmetric"),
        ({1: 2.0, 6: 2.0}, "positive semi-definite"),
        ({35: -1.0}, "positive semi-definite"),
        ({35: float("nan")}, "non-finite"),
        ({14: float("inf")}, "non-finite"),  # unused slot must still be finite
    ],
)
def test_bad_covariance_raises(entries, message):
    with pytest.raises(ValueError, match=f"covariance.*{message}|{message}"):
        pose_with_covariance_to_gaussian(_pwc_with(entries))


def test_tiny_asymmetry_and_round_off_negative_eigenvalue_are_accepted():
    msg = _pwc_with({1: 0.5, 6: 0.5 * (1 + 1e-13)})
    pose_with_covariance_to_gaussian(msg)
    singular = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]])  # eigenvalue 0
    mean, cov = pose_with_covariance_to_gaussian(gaussian_to_pose_with_covariance([0, 0, 0], singular))
    np.testing.assert_array_equal(cov, singular)


def test_encoding_rejects_bad_covariance():
    with pytest.raises(ValueError, match="covariance"):
        gaussian_to_pose_with_covariance([0.0, 0.0, 0.0], np.eye(2))
    with pytest.raises(ValueError, match="symmetric"):
        gaussian_to_pose_with_covariance([0.0, 0.0, 0.0], np.triu(np.ones((3, 3))))
    with pytest.raises(ValueError, match="mean|xytheta"):
        gaussian_to_pose_with_covariance([0.0, np.nan, 0.0], np.eye(3))


# --------------------------------------------------------------------------- Path


@settings(max_examples=50, deadline=None)
@given(poses=st.integers(0, 20).flatmap(planar_poses))
def test_path_round_trip(poses):
    h = header()
    path = poses_to_path(h, poses)
    assert isinstance(path, Path) and len(path.poses) == len(poses)
    assert path.header == h
    for stamped in path.poses:
        assert stamped.header == h
    back = path_to_poses(path)
    assert back.shape == (len(poses), 3)
    np.testing.assert_allclose(back[:, :2], poses[:, :2])
    np.testing.assert_allclose(angle_difference(back[:, 2], poses[:, 2]), 0.0, atol=1e-12)


def test_path_stamps_are_offsets_from_header():
    h = header(sec=100, nanosec=900_000_000)
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.1], [2.0, 0.5, 0.2]])
    path = poses_to_path(h, poses, stamps_s=[0.0, 0.25, 1.5])
    stamps = [(p.header.stamp.sec, p.header.stamp.nanosec) for p in path.poses]
    assert stamps == [(100, 900_000_000), (101, 150_000_000), (102, 400_000_000)]
    assert all(p.header.frame_id == "map" for p in path.poses)
    # Headers are independent objects: editing one waypoint does not move the others.
    path.poses[0].header.stamp.sec = 5
    assert path.header.stamp.sec == 100 and path.poses[1].header.stamp.sec == 101


def test_path_validation():
    with pytest.raises(ValueError, match="poses"):
        poses_to_path(header(), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="stamps_s"):
        poses_to_path(header(), np.zeros((3, 3)), stamps_s=[0.0, 1.0])
    with pytest.raises(ValueError, match="stamps_s"):
        poses_to_path(header(), np.zeros((2, 3)), stamps_s=[0.0, np.nan])
    bad = Path(header=header(), poses=[PoseStamped(header=header(), pose=Pose()),
                                       PoseStamped(header=header(), pose=Pose(position=Point(x=np.nan)))])
    with pytest.raises(ValueError, match=r"poses\[1\]\.pose\.position\.x"):
        path_to_poses(bad)
    mixed = Path(header=header("map"), poses=[PoseStamped(header=header("odom"), pose=Pose())])
    with pytest.raises(ValueError, match=r"poses\[0\]\.header\.frame_id"):
        path_to_poses(mixed)


def test_empty_path():
    assert path_to_poses(Path()).shape == (0, 3)


# --------------------------------------------------------------------------- covariance cloud

EXPECTED_FIELDS = [
    ("x", 0, PointField.FLOAT32),
    ("y", 4, PointField.FLOAT32),
    ("z", 8, PointField.FLOAT32),
    ("yaw", 12, PointField.FLOAT32),
    ("cov_xx", 16, PointField.FLOAT64),
    ("cov_xy", 24, PointField.FLOAT64),
    ("cov_xyaw", 32, PointField.FLOAT64),
    ("cov_yy", 40, PointField.FLOAT64),
    ("cov_yyaw", 48, PointField.FLOAT64),
    ("cov_yawyaw", 56, PointField.FLOAT64),
    ("uncertainty", 64, PointField.FLOAT32),
]


def test_cloud_header_fields_and_binary_layout():
    pose = [1.5, -2.25, 0.75]
    cov = np.array([[0.5, 0.1, 0.02], [0.1, 0.4, -0.03], [0.02, -0.03, 0.09]])
    cloud = covariances_to_cloud(header(), [pose, [0.0, 0.0, 0.0]], [cov, np.eye(3)], [0.99, 3.0])
    assert [(f.name, f.offset, f.datatype, f.count) for f in cloud.fields] == [
        (n, o, d, 1) for n, o, d in EXPECTED_FIELDS
    ]
    assert cloud.height == 1 and cloud.width == 2
    assert cloud.point_step == 68 and cloud.row_step == 136
    assert cloud.is_bigendian is False and cloud.is_dense is True
    assert len(cloud.data) == 136
    assert cloud.header == header()
    expected_point = struct.pack(
        "<4f6df", 1.5, -2.25, 0.0, 0.75, 0.5, 0.1, 0.02, 0.4, -0.03, 0.09, 0.99
    )
    assert struct.calcsize("<4f6df") == 68
    assert bytes(cloud.data[:68]) == expected_point


@settings(max_examples=50, deadline=None)
@given(data=st.data(), n=st.integers(0, 12))
def test_cloud_round_trip(data, n):
    poses = data.draw(planar_poses(n))
    covs = np.array([data.draw(covariance_3x3()) for _ in range(n)]).reshape(n, 3, 3)
    uncertainty = np.trace(covs, axis1=1, axis2=2)
    cloud = covariances_to_cloud(header(), poses, covs, uncertainty)
    poses_back, covs_back, unc_back = cloud_to_covariances(cloud)
    assert poses_back.shape == (n, 3) and covs_back.shape == (n, 3, 3) and unc_back.shape == (n,)
    np.testing.assert_allclose(poses_back, poses.astype(np.float32), rtol=0, atol=0)
    np.testing.assert_array_equal(covs_back, covs)  # FLOAT64: exact
    np.testing.assert_allclose(unc_back, uncertainty, rtol=1e-6)


def _custom_cloud(fields: list[tuple[str, str]], rows: list[tuple], big_endian: bool = False,
                  row_padding: int = 0, height: int = 1) -> PointCloud2:
    """Hand-built cloud with arbitrary packed fields (name, numpy code such as 'f8')."""
    order = ">" if big_endian else "<"
    dtype = np.dtype([(name, order + code) for name, code in fields])
    points = np.array(rows, dtype=dtype)
    types = {"f4": PointField.FLOAT32, "f8": PointField.FLOAT64, "u1": PointField.UINT8,
             "i4": PointField.INT32, "u2": PointField.UINT16}
    width = len(rows) // height
    row_bytes = width * dtype.itemsize
    payload = b"".join(points[r * width:(r + 1) * width].tobytes() + b"\0" * row_padding
                       for r in range(height))
    return PointCloud2(
        header=header(),
        height=height,
        width=width,
        fields=[PointField(name=name, offset=dtype.fields[name][1], datatype=types[code], count=1)
                for name, code in fields],
        is_bigendian=big_endian,
        point_step=dtype.itemsize,
        row_step=row_bytes + row_padding,
        data=array.array("B", payload),
        is_dense=True,
    )


REORDERED_FIELDS = [
    ("intensity", "u1"),
    ("uncertainty", "f8"),
    ("cov_yawyaw", "f8"),
    ("yaw", "f8"),
    ("cov_yy", "f4"),
    ("y", "f4"),
    ("ring", "u2"),
    ("cov_xyaw", "f8"),
    ("x", "i4"),
    ("cov_yyaw", "f8"),
    ("cov_xy", "f8"),
    ("cov_xx", "f8"),
]
# Two points: (x, y, yaw) = (3, 1.5, 0.25) and (-7, 2, -1); no z field at all.
REORDERED_ROWS = [
    (9, 5.0, 0.3, 0.25, 2.0, 1.5, 7, 0.05, 3, -0.1, 0.2, 1.0),
    (1, 6.0, 0.6, -1.0, 4.0, 2.0, 8, 0.00, -7, 0.0, 0.0, 2.0),
]


@pytest.mark.parametrize("big_endian", [False, True])
def test_cloud_decoder_uses_field_names_offsets_and_types(big_endian):
    cloud = _custom_cloud(REORDERED_FIELDS, REORDERED_ROWS, big_endian=big_endian)
    poses, covs, unc = cloud_to_covariances(cloud)
    np.testing.assert_array_equal(poses, [[3.0, 1.5, 0.25], [-7.0, 2.0, -1.0]])
    np.testing.assert_allclose(covs[0], [[1.0, 0.2, 0.05], [0.2, 2.0, -0.1], [0.05, -0.1, 0.3]])
    np.testing.assert_allclose(covs[1], np.diag([2.0, 4.0, 0.6]))
    np.testing.assert_array_equal(unc, [5.0, 6.0])


def test_cloud_decoder_handles_row_padding_and_height():
    rows = REORDERED_ROWS * 2
    cloud = _custom_cloud(REORDERED_FIELDS, rows, row_padding=5, height=2)
    poses, _, _ = cloud_to_covariances(cloud)
    np.testing.assert_array_equal(poses[:, 0], [3.0, -7.0, 3.0, -7.0])


def test_cloud_decoder_missing_field():
    fields = [f for f in REORDERED_FIELDS if f[0] != "cov_yyaw"]
    rows = [tuple(v for v, f in zip(row, REORDERED_FIELDS) if f[0] != "cov_yyaw") for row in REORDERED_ROWS]
    with pytest.raises(ValueError, match="cov_yyaw"):
        cloud_to_covariances(_custom_cloud(fields, rows))


def test_cloud_decoder_validation():
    good = covariances_to_cloud(header(), np.zeros((2, 3)), np.stack([np.eye(3)] * 2), np.ones(2))

    short = PointCloud2(**{k: getattr(good, k) for k in good.get_fields_and_field_types()})
    short.data = array.array("B", bytes(good.data)[:-1])
    with pytest.raises(ValueError, match="data"):
        cloud_to_covariances(short)

    bad_offset = covariances_to_cloud(header(), np.zeros((1, 3)), np.eye(3)[None], [1.0])
    bad_offset.fields[-1].offset = 66
    with pytest.raises(ValueError, match="uncertainty.*offset"):
        cloud_to_covariances(bad_offset)

    bad_row_step = covariances_to_cloud(header(), np.zeros((2, 3)), np.stack([np.eye(3)] * 2), np.ones(2))
    bad_row_step.row_step = 100
    with pytest.raises(ValueError, match="row_step"):
        cloud_to_covariances(bad_row_step)

    nan_cloud = covariances_to_cloud(header(), np.zeros((1, 3)), np.eye(3)[None], [1.0])
    raw = bytearray(nan_cloud.data)
    raw[0:4] = struct.pack("<f", float("nan"))
    nan_cloud.data = array.array("B", bytes(raw))
    with pytest.raises(ValueError, match="x: non-finite"):
        cloud_to_covariances(nan_cloud)

    indefinite = covariances_to_cloud(header(), np.zeros((1, 3)), np.eye(3)[None], [1.0])
    raw = bytearray(indefinite.data)
    raw[24:32] = struct.pack("<d", 5.0)  # cov_xy = 5 with unit variances
    indefinite.data = array.array("B", bytes(raw))
    with pytest.raises(ValueError, match="positive semi-definite"):
        cloud_to_covariances(indefinite)


def test_cloud_encoder_validation():
    with pytest.raises(ValueError, match="covariances"):
        covariances_to_cloud(header(), np.zeros((2, 3)), np.stack([np.eye(3)] * 3), np.ones(2))
    with pytest.raises(ValueError, match="uncertainty"):
        covariances_to_cloud(header(), np.zeros((2, 3)), np.stack([np.eye(3)] * 2), [1.0, np.inf])
    with pytest.raises(ValueError, match="covariances.*symmetric"):
        covariances_to_cloud(header(), np.zeros((1, 3)), np.triu(np.ones((3, 3)))[None], [1.0])
    with pytest.raises(ValueError, match="FLOAT32"):
        covariances_to_cloud(header(), [[1e39, 0.0, 0.0]], np.eye(3)[None], [1.0])


# --------------------------------------------------------------------------- occupancy grid


def grid_message(width=4, height=3, resolution=0.05, data=None, frame_id="map") -> OccupancyGrid:
    msg = OccupancyGrid(header=header(frame_id))
    msg.info.width, msg.info.height, msg.info.resolution = width, height, resolution
    msg.info.origin = xytheta_to_pose([-1.0, 2.0, 0.5])
    msg.data = list(range(width * height)) if data is None else data
    return msg


def test_grid_to_map_row_order_and_origin():
    occupancy = occupancy_grid_to_map(grid_message())
    assert isinstance(occupancy, OccupancyMap)
    assert occupancy.data.shape == (3, 4) and occupancy.data.dtype == np.int8
    np.testing.assert_array_equal(occupancy.data[0], [0, 1, 2, 3])  # row 0 = first row of data
    np.testing.assert_array_equal(occupancy.data[2], [8, 9, 10, 11])
    assert occupancy.origin == pytest.approx((-1.0, 2.0, 0.5))
    assert occupancy.resolution == pytest.approx(0.05)
    assert occupancy.frame_id == "map"


def test_grid_to_map_copies_data():
    msg = grid_message()
    occupancy = occupancy_grid_to_map(msg)
    msg.data[0] = 100
    assert occupancy.data[0, 0] == 0


@settings(max_examples=30, deadline=None)
@given(
    cells=hnp.arrays(np.int8, hnp.array_shapes(min_dims=2, max_dims=2, max_side=40),
                     elements=st.integers(-1, 100)),
    resolution=st.floats(1e-3, 10.0),
    origin=st.tuples(coordinates, coordinates, angles),
)
def test_map_grid_round_trip(cells, resolution, origin):
    occupancy = OccupancyMap(cells, resolution, origin, "world")
    msg = map_to_occupancy_grid(occupancy, header(""))
    assert msg.header.frame_id == "world"
    assert (msg.info.width, msg.info.height) == (cells.shape[1], cells.shape[0])
    assert msg.info.map_load_time == msg.header.stamp
    assert isinstance(msg.data, array.array) and msg.data.typecode == "b"
    back = occupancy_grid_to_map(msg)
    np.testing.assert_array_equal(back.data, cells)
    assert back.resolution == pytest.approx(resolution)
    assert back.origin[:2] == pytest.approx(origin[:2])
    assert angle_difference(back.origin[2], origin[2]) == pytest.approx(0.0, abs=1e-12)


def test_map_to_grid_frame_mismatch():
    occupancy = OccupancyMap(np.zeros((2, 2), np.int8), 0.1, (0.0, 0.0, 0.0), "map")
    assert map_to_occupancy_grid(occupancy).header.frame_id == "map"
    with pytest.raises(ValueError, match="header.frame_id"):
        map_to_occupancy_grid(occupancy, header("odom"))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(data=[0] * 11), "data"),
        (dict(data=[0] * 13), "data"),
        (dict(width=0, data=[]), "info.width"),
        (dict(height=0, data=[]), "info.height"),
        (dict(resolution=0.0), "info.resolution"),
        (dict(resolution=-0.1), "info.resolution"),
        (dict(resolution=float("nan")), "info.resolution"),
        (dict(data=[0] * 11 + [101]), "data"),
        (dict(data=[0] * 11 + [-2]), "data"),
        (dict(frame_id=""), "header.frame_id"),
    ],
)
def test_bad_grid_raises_map_error(kwargs, field):
    with pytest.raises(MapError, match=field):
        occupancy_grid_to_map(grid_message(**kwargs))


def test_bad_grid_origin_raises_map_error():
    msg = grid_message()
    msg.info.origin.position.x = float("nan")
    with pytest.raises(MapError, match="info.origin.position"):
        occupancy_grid_to_map(msg)
    msg = grid_message()
    msg.info.origin.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    with pytest.raises(MapError, match="info.origin.orientation"):
        occupancy_grid_to_map(msg)
    assert issubclass(MapError, ValueError)


def test_large_grid_round_trips():
    """A 2000 × 2000 grid both ways (the conversion times are printed by benchmarks/bench_test_timings.py)."""
    rng = np.random.default_rng(1)
    cells = rng.integers(-1, 101, size=(2000, 2000)).astype(np.int8)
    occupancy = OccupancyMap(cells, 0.05, (0.0, 0.0, 0.0), "map")
    msg = map_to_occupancy_grid(occupancy, header())
    assert (msg.info.width, msg.info.height) == (2000, 2000) and len(msg.data) == 2000 * 2000
    # Row-major from the bottom row (OccupancyGrid convention): cell (row r, col c) is data[r * width + c].
    assert msg.data[0] == cells[0, 0] and msg.data[1] == cells[0, 1] and msg.data[2000] == cells[1, 0]
    assert msg.data[-1] == cells[-1, -1]
    back = occupancy_grid_to_map(msg)
    np.testing.assert_array_equal(back.data, cells)


# --------------------------------------------------------------------------- beacons


@settings(max_examples=50, deadline=None)
@given(xy=hnp.arrays(np.float64, st.tuples(st.integers(0, 10), st.just(2)), elements=coordinates))
def test_beacons_round_trip(xy):
    msg = beacons_to_pose_array(header(), xy)
    assert isinstance(msg, PoseArray) and len(msg.poses) == len(xy)
    assert all(p.orientation.w == 1.0 for p in msg.poses)
    back = pose_array_to_beacons(msg)
    assert back.shape == (len(xy), 2)
    np.testing.assert_array_equal(back, xy)


def test_beacon_order_and_validation():
    msg = PoseArray(poses=[Pose(position=Point(x=float(i), y=-float(i))) for i in range(3)])
    np.testing.assert_array_equal(pose_array_to_beacons(msg), [[0, 0], [1, -1], [2, -2]])
    msg.poses[1].position.y = float("nan")
    with pytest.raises(ValueError, match=r"poses\[1\]\.position\.y"):
        pose_array_to_beacons(msg)
    with pytest.raises(ValueError, match="xy"):
        beacons_to_pose_array(header(), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="xy"):
        beacons_to_pose_array(header(), [[0.0, np.inf]])


# --------------------------------------------------------------------------- markers


def test_covariance_markers_structure():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.3], [2.0, 1.0, 0.6]])
    covs = np.stack([np.diag([0.04, 0.01, 0.001]) * (k + 1) for k in range(3)])
    array_msg = covariance_markers(header(), poses, covs, sigmas=(1.0, 3.0), namespace="brm")
    markers = array_msg.markers
    assert markers[0].action == Marker.DELETEALL
    assert len(markers) == 1 + 1 + 2 * 3
    drawn = markers[1:]
    assert all(m.type == Marker.LINE_STRIP and m.action == Marker.ADD for m in drawn)
    assert all(m.ns == "brm" and m.header.frame_id == "map" for m in markers)
    ids = [m.id for m in drawn]
    assert len(set(ids)) == len(ids)
    path_marker = drawn[0]
    assert [(p.x, p.y) for p in path_marker.points] == [(0.0, 0.0), (1.0, 0.5), (2.0, 1.0)]
    ellipses = drawn[1:]
    for m in ellipses:
        assert len(m.points) == 37
        assert (m.points[0].x, m.points[0].y) == (m.points[-1].x, m.points[-1].y)
        assert m.scale.x > 0 and m.pose.orientation.w == 1.0
    one_sigma, three_sigma = ellipses[:3], ellipses[3:]
    colors = {(m.color.r, m.color.g, m.color.b) for m in one_sigma}
    assert len(colors) == 1
    assert colors.isdisjoint({(m.color.r, m.color.g, m.color.b) for m in three_sigma})
    # Waypoint 0, 3 sigma: semi-major = 3 * sqrt(0.04) = 0.6 along x.
    first = three_sigma[0].points[0]
    assert (first.x, first.y) == pytest.approx((0.6, 0.0))


def test_covariance_markers_small_paths():
    empty = covariance_markers(header(), np.zeros((0, 3)), np.zeros((0, 3, 3)))
    assert [m.action for m in empty.markers] == [Marker.DELETEALL]
    single = covariance_markers(header(), np.zeros((1, 3)), np.eye(3)[None])
    assert single.markers[0].action == Marker.DELETEALL
    assert len(single.markers) == 3  # no one-point path strip, two ellipses


def test_covariance_markers_validation():
    with pytest.raises(ValueError, match="covariances"):
        covariance_markers(header(), np.zeros((2, 3)), np.eye(3)[None])
    with pytest.raises(ValueError, match=r"sigmas\[1\]"):
        covariance_markers(header(), np.zeros((1, 3)), np.eye(3)[None], sigmas=(1.0, -2.0))
    bad = np.eye(3)
    bad[0, 1] = bad[1, 0] = 3.0
    with pytest.raises(ValueError, match="positive semi-definite"):
        covariance_markers(header(), np.zeros((1, 3)), bad[None])


# --------------------------------------------------------------------------- diagnostics


def test_planning_status_and_array():
    status = planning_status("brm: planning", "WARN", "slow query",
                             {"nodes": 120, "cost": 0.1, "state": "searching", "ok": True})
    assert isinstance(status, DiagnosticStatus)
    assert status.level == DiagnosticStatus.WARN
    assert [(kv.key, kv.value) for kv in status.values] == [
        ("nodes", "120"), ("cost", "0.1"), ("state", "searching"), ("ok", "True")
    ]
    assert planning_status("x", "OK", "", {}).level == DiagnosticStatus.OK
    assert planning_status("x", "error", "", {}).level == DiagnosticStatus.ERROR
    diag = diagnostic_array(header(), [status])
    assert diag.status == [status] and diag.header == header()


@pytest.mark.parametrize(
    "args, field",
    [
        (("x", "STALE", "", {}), "level"),
        (("x", "FATAL", "", {}), "level"),
        (("", "OK", "", {}), "name"),
        (("x", "OK", "", {"cost": float("nan")}), "cost"),
        (("x", "OK", "", {"bad": object()}), "bad"),
    ],
)
def test_planning_status_validation(args, field):
    with pytest.raises(ValueError, match=field):
        planning_status(*args)


# --------------------------------------------------------------------------- time


@settings(max_examples=200, deadline=None)
@given(t=st.floats(0.0, 2.0e9))
def test_time_round_trip(t):
    stamp = seconds_to_time(t)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert time_to_seconds(stamp) == pytest.approx(t, abs=1e-9 * max(1.0, t) + 1e-9)


def test_time_examples_and_carry():
    assert seconds_to_time(1.5) == Time(sec=1, nanosec=500_000_000)
    assert seconds_to_time(2.9999999999) == Time(sec=3, nanosec=0)
    assert time_to_seconds(Time(sec=3, nanosec=250_000_000)) == 3.25


def test_add_seconds_is_exact_in_nanoseconds():
    stamp = Time(sec=1_700_000_000, nanosec=999_999_999)
    later = add_seconds(stamp, 1e-9)
    assert later == Time(sec=1_700_000_001, nanosec=0)
    assert stamp == Time(sec=1_700_000_000, nanosec=999_999_999)  # input unchanged
    assert add_seconds(Time(sec=10, nanosec=100), -0.5) == Time(sec=9, nanosec=500_000_100)


@pytest.mark.parametrize("t", [-1.0, float("nan"), float("inf"), 2.0**31])
def test_seconds_to_time_rejects(t):
    with pytest.raises(ValueError, match=r"^t: "):
        seconds_to_time(t)


def test_add_seconds_rejects():
    with pytest.raises(ValueError, match="dt"):
        add_seconds(Time(sec=1), float("nan"))
    with pytest.raises(ValueError, match="non-negative"):
        add_seconds(Time(sec=1), -2.0)


# --------------------------------------------------------------------------- wire format


def test_every_message_survives_cdr_serialisation():
    """Serialise/deserialise through the rmw layer (no node, no DDS traffic)."""
    serialization = pytest.importorskip("rclpy.serialization", reason="rclpy is not installed (pip install -e '.[ros]')")
    h = header()
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.5], [2.0, 1.0, 1.0]])
    covs = np.stack([np.diag([0.1, 0.2, 0.3])] * 3)
    occupancy = OccupancyMap(np.arange(-1, 11, dtype=np.int8).reshape(3, 4), 0.05, (1.0, 2.0, 0.3), "map")
    wire = lambda msg: serialization.deserialize_message(  # noqa: E731
        serialization.serialize_message(msg), type(msg))

    np.testing.assert_allclose(path_to_poses(wire(poses_to_path(h, poses, [0.0, 1.0, 2.0]))), poses)
    back_poses, back_covs, back_unc = cloud_to_covariances(wire(covariances_to_cloud(h, poses, covs, [1, 2, 3])))
    np.testing.assert_allclose(back_poses, poses, rtol=1e-7)
    np.testing.assert_array_equal(back_covs, covs)
    mean, cov = pose_with_covariance_stamped_to_gaussian(
        wire(gaussian_to_pose_with_covariance_stamped(h, poses[1], covs[0])))
    np.testing.assert_allclose(mean, poses[1])
    np.testing.assert_array_equal(cov, covs[0])
    np.testing.assert_array_equal(pose_array_to_beacons(wire(beacons_to_pose_array(h, poses[:, :2]))),
                                  poses[:, :2])
    grid = occupancy_grid_to_map(wire(map_to_occupancy_grid(occupancy, h)))
    np.testing.assert_array_equal(grid.data, occupancy.data)
    assert grid.resolution == pytest.approx(0.05, rel=1e-7)  # MapMetaData.resolution is float32
    markers = wire(covariance_markers(h, poses, covs))
    assert markers.markers[0].action == Marker.DELETEALL and len(markers.markers) == 8
    status = wire(diagnostic_array(h, [planning_status("brm", "ERROR", "no path", {"cost": 1.5})]))
    assert status.status[0].level == DiagnosticStatus.ERROR
