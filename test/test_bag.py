"""Bag files: round trips, an independent reader, bags written by others, damaged files, bad input."""
from __future__ import annotations

import logging
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from brm_ros.bag import BagError, BagReader, BagWriter, QosProfileRecord
from brm_ros.bag.errors import MessageTypeError, SchemaError
from brm_ros.bag.schema import message_definition

T0 = 1_700_000_000_000_000_000  # a stamp in 2023, nanoseconds
LATCHED = QosProfileRecord(depth=1, durability="transient_local")


def header(frame: str = "map", sec: int = 1_700_000_000, nanosec: int = 5):
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame)


def pose(x: float, y: float, yaw_z: float = 0.0):
    from geometry_msgs.msg import Point, Pose, Quaternion
    # float() matters: rclpy does not check field types, and an int in a float64 field serialises as garbage
    return Pose(position=Point(x=float(x), y=float(y), z=0.25),
                orientation=Quaternion(z=float(yaw_z), w=(1 - yaw_z**2) ** 0.5))


def sample_messages() -> dict[str, object]:
    """One populated message of every type the project publishes or subscribes to.

    float32 fields get values a float32 holds exactly, so that decoded messages compare equal.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseArray, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Vector3
    from nav_msgs.msg import MapMetaData, OccupancyGrid, Odometry, Path
    from sensor_msgs.msg import PointCloud2, PointField, Range
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    grid = OccupancyGrid(header=header(), info=MapMetaData(resolution=0.0625, width=4, height=3,
                                                           origin=pose(-1.0, -2.0)))
    grid.data = [0, 100, -1, 50, 0, 0, 100, 100, -1, -1, 0, 7]
    path = Path(header=header(), poses=[PoseStamped(header=header(), pose=pose(i * 0.5, -i * 0.25, 0.1 * i))
                                        for i in range(4)])
    odom = Odometry(header=header("odom"), child_frame_id="base_link")
    odom.pose.pose = pose(1.5, 2.5, 0.3)
    odom.pose.covariance = [float(i) / 10 for i in range(36)]
    odom.twist.twist.linear.x = 0.4
    odom.twist.covariance = [float(-i) for i in range(36)]
    cloud = PointCloud2(header=header(), height=1, width=2, is_bigendian=False, point_step=12, row_step=24,
                        is_dense=True, fields=[PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                                               for i, n in enumerate("xyz")])
    cloud.data = bytes(range(24))
    marker = Marker(header=header(), ns="ellipses", id=3, type=Marker.LINE_STRIP, action=Marker.ADD,
                    pose=pose(0.0, 1.0), scale=Vector3(x=0.05), color=ColorRGBA(r=1.0, a=0.75), text="edge 3")
    marker.points = [pose(i, i).position for i in range(5)]
    markers = MarkerArray(markers=[marker, Marker(header=header(), ns="text", id=4, action=Marker.DELETEALL)])
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name="brm/planner", message="slow",
                              hardware_id="cpu", values=[KeyValue(key="ms", value="12.5")])
    return {
        "/header": header("base_link"),
        "/map": grid,
        "/plan": path,
        "/odom": odom,
        "/beacons": PoseArray(header=header(), poses=[pose(1, 2), pose(3, 4)]),
        "/goal_pose": PoseStamped(header=header(), pose=pose(7.0, 8.0, 0.5)),
        "/initialpose": PoseWithCovarianceStamped(
            header=header(), pose=PoseWithCovariance(pose=pose(0.5, 0.5), covariance=[0.1] * 36)),
        "/uwb/range": Range(header=header("uwb"), radiation_type=Range.INFRARED, field_of_view=0.125,
                            min_range=0.25, max_range=30.0, range=4.25),
        "/covariances": cloud,
        "/belief_markers": markers,
        "/diagnostics": DiagnosticArray(header=header(), status=[status]),
    }


def write_samples(path: Path, repeats: int = 2, **writer_options) -> list[tuple[str, object, int]]:
    written = []
    with BagWriter(path, **writer_options) as bag:
        bag.add_topic("/map", "nav_msgs/msg/OccupancyGrid", qos=LATCHED)
        for r in range(repeats):
            for i, (topic, msg) in enumerate(sample_messages().items()):
                stamp = T0 + r * 1_000_000_000 + i * 10_000_000
                bag.write(topic, msg, stamp)
                written.append((topic, msg, stamp))
    return written


# -- round trips ---------------------------------------------------------------


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_every_project_type_round_trips(tmp_path, compression):
    written = write_samples(tmp_path / "bag", compression=compression)
    reader = BagReader(tmp_path / "bag")
    assert reader.problems == []
    read = [(m.topic, m.message, m.stamp_ns) for m in reader.read_messages()]
    assert read == written
    assert reader.message_count == len(written)
    types = {t.name: t.type for t in reader.topics}
    assert types["/map"] == "nav_msgs/msg/OccupancyGrid"
    assert types["/belief_markers"] == "visualization_msgs/msg/MarkerArray"
    assert reader.topic("/map").offered_qos_profiles == [LATCHED]
    assert reader.topic("/odom").offered_qos_profiles == [QosProfileRecord()]


def test_serialized_iteration_and_topic_filter(tmp_path):
    written = write_samples(tmp_path / "bag")
    reader = BagReader(tmp_path / "bag")
    items = list(reader)
    assert [(t, s) for t, _, s, _ in items] == [(t, s) for t, _, s in written]
    assert all(isinstance(data, bytes) and data[:2] == b"\x00\x01" for _, _, _, data in items)  # CDR LE header
    only = list(reader.read_serialized(["/map", "/odom"]))
    assert {m.topic for m in only} == {"/map", "/odom"} and len(only) == 4
    assert [m.stamp_ns for m in only] == sorted(m.stamp_ns for m in only)


ROS_TEXT = st.text(st.characters(exclude_characters="\x00", exclude_categories=("Cs",)), max_size=20)
FINITE = st.floats(allow_nan=False, width=64)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(poses=st.lists(st.tuples(FINITE, FINITE, ROS_TEXT, st.integers(0, 10**12)), min_size=1, max_size=20))
def test_round_trip_is_exact_for_arbitrary_values_and_out_of_order_stamps(poses):
    from geometry_msgs.msg import PoseStamped

    directory = Path(tempfile.mkdtemp())
    try:
        written = []
        with BagWriter(directory / "bag", chunk_size=256) as bag:
            for x, y, frame, offset in poses:
                msg = PoseStamped(header=header(frame), pose=pose(x, y))
                bag.write("/p", msg, T0 + offset)
                written.append((T0 + offset, msg))
        reader = BagReader(directory / "bag")
        read = [(m.stamp_ns, m.message) for m in reader.read_messages()]
        assert sorted(read, key=lambda item: item[0]) == read  # log-time order
        assert sorted(read, key=lambda i: (i[0], i[1].header.frame_id, i[1].pose.position.x)) == \
            sorted(written, key=lambda i: (i[0], i[1].header.frame_id, i[1].pose.position.x))
        assert reader.duration_ns == max(o for *_, o in poses) - min(o for *_, o in poses)
    finally:
        shutil.rmtree(directory)


# -- an independent reader -------------------------------------------------------


def test_mcap_ros2_decodes_what_the_writer_wrote(tmp_path):
    from mcap_ros2.decoder import DecoderFactory

    write_samples(tmp_path / "bag", repeats=1)
    mcap_file = tmp_path / "bag" / "bag_0.mcap"
    with open(mcap_file, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header_record = reader.get_header()
        decoded = {channel.topic: (schema, channel, msg)
                   for schema, channel, _, msg in reader.iter_decoded_messages()}
    assert header_record.profile == "ros2"
    schema, channel, grid = decoded["/map"]
    assert schema.name == "nav_msgs/msg/OccupancyGrid" and schema.encoding == "ros2msg"
    assert schema.data.decode() == message_definition("nav_msgs/msg/OccupancyGrid")[1]
    assert channel.message_encoding == "cdr"
    assert yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]["durability"] == "transient_local"
    assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
    assert grid.header.frame_id == "map" and grid.header.stamp.sec == 1_700_000_000
    assert (grid.info.width, grid.info.height) == (4, 3)
    assert list(grid.data) == [0, 100, -1, 50, 0, 0, 100, 100, -1, -1, 0, 7]
    assert grid.info.origin.position.x == -1.0
    _, _, odom = decoded["/odom"]
    assert odom.child_frame_id == "base_link" and list(odom.pose.covariance)[35] == pytest.approx(3.5)
    _, _, cloud = decoded["/covariances"]
    assert bytes(cloud.data) == bytes(range(24)) and [f.name for f in cloud.fields] == ["x", "y", "z"]
    _, _, markers = decoded["/belief_markers"]
    assert markers.markers[0].text == "edge 3" and len(markers.markers[0].points) == 5
    _, _, diagnostics = decoded["/diagnostics"]
    assert diagnostics.status[0].values[0].value == "12.5"
    _, _, path = decoded["/plan"]
    assert [p.pose.position.x for p in path.poses] == [0.0, 0.5, 1.0, 1.5]
    _, _, rng = decoded["/uwb/range"]
    assert rng.range == pytest.approx(4.25) and rng.radiation_type == 1


def test_metadata_yaml_matches_the_file(tmp_path):
    written = write_samples(tmp_path / "run7", repeats=3)
    bag = tmp_path / "run7"
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run7_0.mcap"]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(bag / "run7_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        embedded = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    stats = summary.statistics
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == stats.message_count == len(written)
    assert info["starting_time"]["nanoseconds_since_epoch"] == stats.message_start_time == written[0][2]
    assert info["duration"]["nanoseconds"] == stats.message_end_time - stats.message_start_time
    assert info["relative_file_paths"] == ["run7_0.mcap"]
    assert info["files"][0]["path"] == "run7_0.mcap" and info["files"][0]["message_count"] == len(written)
    by_topic = {channel.topic: channel for channel in summary.channels.values()}
    listed = {entry["topic_metadata"]["name"]: entry for entry in info["topics_with_message_count"]}
    assert set(listed) == set(by_topic)
    for name, entry in listed.items():
        channel = by_topic[name]
        meta = entry["topic_metadata"]
        assert meta["type"] == summary.schemas[channel.schema_id].name
        assert meta["serialization_format"] == channel.message_encoding == "cdr"
        assert entry["message_count"] == stats.channel_message_counts[channel.id] == \
            sum(1 for t, _, _ in written if t == name)
        assert meta["offered_qos_profiles"] == yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert meta["type_description_hash"] == channel.metadata["topic_type_hash"]
    # the copy rosbag2 embeds for lone-file playback says the same
    (record,) = embedded
    assert yaml.safe_load(record.metadata["serialized_metadata"]) == info


# -- bags written by others --------------------------------------------------------


def write_foreign(path: Path, schema_names: dict[str, str], messages: list[tuple[str, dict, int]],
                  qos: dict[str, str] | None = None) -> None:
    """Write an MCAP with mcap_ros2's own writer (as rosbag2 would lay it out)."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as stream, Writer(stream) as writer:
        schemas = {}
        for topic, name in schema_names.items():
            definition = message_definition(name)[1] if "/" in name and "nonexistent" not in name \
                else "int32 x\n"
            schemas[topic] = writer.register_msgdef(name, definition)
        for topic, fields, stamp in messages:
            writer.write_message(topic, schemas[topic], fields, log_time=stamp, publish_time=stamp)


def test_reads_a_lone_mcap_from_mcap_ros2_with_both_schema_name_forms(tmp_path):
    from geometry_msgs.msg import Point
    from std_msgs.msg import String

    lone = tmp_path / "foreign.mcap"
    write_foreign(lone, {"/chatter": "std_msgs/msg/String", "/point": "geometry_msgs/Point"},
                  [("/chatter", {"data": "hello"}, T0), ("/point", {"x": 1.0, "y": 2.0, "z": 3.0}, T0 + 5),
                   ("/chatter", {"data": "world"}, T0 + 10)])
    reader = BagReader(lone)
    assert [(t.name, t.type, t.message_count) for t in reader.topics] == [
        ("/chatter", "std_msgs/msg/String", 2), ("/point", "geometry_msgs/msg/Point", 1)]
    assert reader.topic("/chatter").offered_qos_profiles == []  # none recorded: playback uses the default
    assert reader.duration_ns == 10 and reader.start_time_ns == T0
    assert [m.message for m in reader.read_messages()] == [String(data="hello"), Point(x=1.0, y=2.0, z=3.0),
                                                           String(data="world")]


def test_reads_a_directory_without_metadata_yaml(tmp_path):
    bag = tmp_path / "nometa"
    bag.mkdir()
    write_foreign(bag / "nometa_1.mcap", {"/a": "std_msgs/msg/String"}, [("/a", {"data": "second"}, T0 + 100)])
    write_foreign(bag / "nometa_0.mcap", {"/a": "std_msgs/msg/String"}, [("/a", {"data": "first"}, T0)])
    reader = BagReader(bag)
    assert [p.name for p in reader.files] == ["nometa_0.mcap", "nometa_1.mcap"]
    assert [m.message.data for m in reader.read_messages()] == ["first", "second"]
    assert reader.topic("/a").message_count == 2


def test_reads_a_humble_style_bag_directory(tmp_path):
    """metadata.yaml version 5 with a QoS *string* of enum integers supplies the QoS."""
    bag = tmp_path / "humble"
    bag.mkdir()
    write_foreign(bag / "humble_0.mcap", {"/map": "nav_msgs/msg/OccupancyGrid"},
                  [("/map", {"info": {"width": 1, "height": 1}, "data": [100]}, T0)])
    qos = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n"
           "    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
           "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
           "  avoid_ros_namespace_conventions: false")
    metadata = {"rosbag2_bagfile_information": {
        "version": 5, "storage_identifier": "mcap", "relative_file_paths": ["humble_0.mcap"],
        "duration": {"nanoseconds": 0}, "starting_time": {"nanoseconds_since_epoch": T0}, "message_count": 1,
        "topics_with_message_count": [{"message_count": 1, "topic_metadata": {
            "name": "/map", "type": "nav_msgs/msg/OccupancyGrid", "serialization_format": "cdr",
            "offered_qos_profiles": qos}}],
        "compression_format": "", "compression_mode": "",
        "files": [{"path": "humble_0.mcap", "starting_time": {"nanoseconds_since_epoch": T0},
                   "duration": {"nanoseconds": 0}, "message_count": 1}]}}
    (bag / "metadata.yaml").write_text(yaml.safe_dump(metadata))
    reader = BagReader(bag)
    (profile,) = reader.topic("/map").offered_qos_profiles
    assert profile.durability == "transient_local" and profile.reliability == "reliable"
    (item,) = reader.read_messages()
    assert list(item.message.data) == [100]


def test_unknown_type_is_skipped_with_one_warning(tmp_path, caplog):
    lone = tmp_path / "mixed.mcap"
    messages = [("/thing", {"x": i}, T0 + 2 * i) for i in range(5)] + \
        [("/chatter", {"data": str(i)}, T0 + 2 * i + 1) for i in range(5)]
    write_foreign(lone, {"/thing": "nonexistent_msgs/msg/Thing", "/chatter": "std_msgs/msg/String"}, messages)
    reader = BagReader(lone)
    assert reader.topic("/thing").type == "nonexistent_msgs/msg/Thing"
    with caplog.at_level(logging.WARNING, logger="brm_ros.bag"):
        decoded = list(reader.read_messages())
        decoded_again = list(reader.read_messages())
    assert [m.message.data for m in decoded] == ["0", "1", "2", "3", "4"] == \
        [m.message.data for m in decoded_again]
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1
    assert "/thing" in warnings[0].getMessage() and "5 messages" in warnings[0].getMessage()
    assert len(list(reader.read_serialized())) == 10  # raw bytes are still there


# -- damaged files -------------------------------------------------------------------


def write_many(path: Path, count: int = 300, chunk_size: int = 2048):
    from std_msgs.msg import String
    with BagWriter(path, chunk_size=chunk_size) as bag:
        for i in range(count):
            bag.write("/chatter", String(data=f"message {i:04d} " + "x" * 40), T0 + i * 1_000_000)


@pytest.mark.parametrize("keep_fraction", [0.3, 0.6, 0.95])
def test_truncated_file_yields_the_messages_before_the_damage_then_errors(tmp_path, keep_fraction):
    write_many(tmp_path / "full")
    data = (tmp_path / "full" / "full_0.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"  # a lone file cut short, as a killed recorder leaves it
    cut.write_bytes(data[:int(len(data) * keep_fraction)])
    reader = BagReader(cut)
    assert len(reader.problems) == 1 and "truncated or corrupt" in reader.problems[0]
    assert 0 < reader.message_count <= 300
    assert reader.message_count < 300 or keep_fraction > 0.9  # a cut in the summary section loses no message
    received = []
    with pytest.raises(BagError, match="truncated or corrupt"):
        for item in reader.read_messages():
            received.append(item.message.data)
    assert received == [f"message {i:04d} " + "x" * 40 for i in range(reader.message_count)]


def test_truncated_file_inside_a_bag_directory(tmp_path):
    write_many(tmp_path / "bag")
    mcap_file = tmp_path / "bag" / "bag_0.mcap"
    mcap_file.write_bytes(mcap_file.read_bytes()[:-200])  # footer and part of the summary gone
    reader = BagReader(tmp_path / "bag")
    assert reader.problems
    count = 0
    with pytest.raises(BagError):
        for _ in reader:
            count += 1
    assert count == reader.message_count == 300  # every chunk was complete


def test_corrupt_chunk_is_detected(tmp_path):
    write_many(tmp_path / "bag")
    mcap_file = tmp_path / "bag" / "bag_0.mcap"
    data = bytearray(mcap_file.read_bytes())
    position = data.find(b"message 0150")
    data[position:position + 4] = b"XXXX"  # the chunk CRC no longer matches
    mcap_file.write_bytes(bytes(data))
    reader = BagReader(tmp_path / "bag")
    received = []
    with pytest.raises(BagError, match="truncated or corrupt"):
        for item in reader.read_messages():
            received.append(item.message.data)
    assert 0 < len(received) < 150
    assert received[0].startswith("message 0000")


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all", b"\x89MCAP0\r\n"])
def test_non_mcap_or_empty_files_are_clear_errors(tmp_path, content):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    if content.startswith(b"\x89MCAP0"):
        reader = BagReader(path)  # only the magic: nothing readable, said so
        assert reader.message_count == 0 and reader.problems
    else:
        with pytest.raises(BagError, match="not an MCAP file"):
            BagReader(path)


def test_bad_bag_paths_are_clear_errors(tmp_path):
    with pytest.raises(BagError, match="no bag at"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="not a bag"):
        BagReader(tmp_path / "empty")
    (tmp_path / "sqlite").mkdir()
    (tmp_path / "sqlite" / "x_0.db3").write_bytes(b"SQLite format 3\x00")
    with pytest.raises(BagError, match="sqlite3"):
        BagReader(tmp_path / "sqlite")
    write_many(tmp_path / "listed", count=3)
    (tmp_path / "listed" / "listed_0.mcap").rename(tmp_path / "listed" / "renamed.mcap")
    with pytest.raises(BagError, match="listed_0.mcap, which is missing"):
        BagReader(tmp_path / "listed")
    reader = BagReader(tmp_path / "listed" / "renamed.mcap")
    with pytest.raises(BagError, match="no topic '/nope'"):
        reader.topic("/nope")


# -- writer input checks ----------------------------------------------------------------


def test_writer_refuses_bad_input(tmp_path):
    from std_msgs.msg import Int32, String

    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "something").write_text("x")
    with pytest.raises(BagError, match="not empty"):
        BagWriter(tmp_path / "full")
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "c", compression="bzip2")
    with BagWriter(tmp_path / "ok") as bag:
        with pytest.raises(BagError, match="topic name"):
            bag.add_topic("no_slash", String)
        with pytest.raises(MessageTypeError):
            bag.add_topic("/a", "NotAType")
        with pytest.raises(SchemaError, match="no definition"):
            bag.add_topic("/a", "std_msgs/msg/NoSuchThing")
        bag.add_topic("/s", String)
        bag.add_topic("/s", "std_msgs/String")  # same type again: fine
        with pytest.raises(BagError, match="added with type std_msgs/msg/String"):
            bag.add_topic("/s", Int32)
        with pytest.raises(BagError, match="carries std_msgs/msg/String"):
            bag.write("/s", Int32(data=1), T0)
        with pytest.raises(BagError, match="nanoseconds"):
            bag.write("/s", String(), 1.5)
        with pytest.raises(BagError, match=r"\[0, 2\*\*64\)"):
            bag.write("/s", String(), -1)
        with pytest.raises(BagError, match="add_topic first"):
            bag.write_serialized("/unknown", b"\x00\x01\x00\x00", T0)
        with pytest.raises(BagError, match="must be bytes"):
            bag.write_serialized("/s", "text", T0)
        with pytest.raises(BagError, match="not a ROS message"):
            bag.write("/s", "text", T0)
        bag.write("/s", String(data="kept"), T0)
    with pytest.raises(BagError, match="closed"):
        bag.write("/s", String(data="late"), T0)
    bag.close()  # idempotent
    assert [m.message.data for m in BagReader(tmp_path / "ok").read_messages()] == ["kept"]


def test_preserialised_bytes_are_written_verbatim(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    data = serialize_message(String(data="raw"))
    with BagWriter(tmp_path / "raw") as bag:
        bag.add_topic("/raw", "std_msgs/msg/String")
        bag.write_serialized("/raw", memoryview(data), T0, publish_time_ns=T0 - 5)
    (item,) = BagReader(tmp_path / "raw")
    assert item == (("/raw", "std_msgs/msg/String", T0, data))


def test_empty_bag_is_valid(tmp_path):
    BagWriter(tmp_path / "empty").close()
    reader = BagReader(tmp_path / "empty")
    assert reader.message_count == 0 and reader.topics == [] and reader.duration_ns == 0
    assert list(reader) == []


def test_a_writer_left_open_still_leaves_a_readable_file(tmp_path):
    """Simulates a killed recorder: the data on disk lacks the summary and metadata.yaml."""
    from std_msgs.msg import String

    bag = BagWriter(tmp_path / "killed", chunk_size=512)
    for i in range(100):
        bag.write("/chatter", String(data=f"{i:03d}" + "y" * 30), T0 + i)
    bag._stream.flush()  # what the OS would have on disk when the process dies
    snapshot = (tmp_path / "killed" / "killed_0.mcap").read_bytes()
    bag.close()
    (tmp_path / "copy").mkdir()
    (tmp_path / "copy" / "copy_0.mcap").write_bytes(snapshot)
    reader = BagReader(tmp_path / "copy")
    assert 0 < reader.message_count < 100 and reader.problems
    got = []
    with pytest.raises(BagError):
        for m in reader.read_messages():
            got.append(m.message.data[:3])
    assert got == [f"{i:03d}" for i in range(reader.message_count)]
