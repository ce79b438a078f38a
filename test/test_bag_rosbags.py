"""Cross-check against ``rosbags``, an independent pure-Python rosbag2 implementation.

Skipped when ``rosbags`` is not installed.  Our bags must read in rosbags
(metadata.yaml, MCAP layout, QoS, CDR), and rosbag2 bags that rosbags writes
(metadata versions 8 and 9) must read here.
"""
from __future__ import annotations

import pytest

rosbags = pytest.importorskip("rosbags", reason="rosbags (the [test] extra) is not installed")

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime  # noqa: E402
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from brm_ros.bag import BagReader, BagWriter, QosProfileRecord  # noqa: E402

T0 = 1_700_000_000_000_000_000
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def test_rosbags_reads_our_bag(tmp_path):
    from nav_msgs.msg import OccupancyGrid, Odometry

    with BagWriter(tmp_path / "ours") as bag:
        bag.add_topic("/map", OccupancyGrid, qos=QosProfileRecord(depth=1, durability="transient_local"))
        grid = OccupancyGrid()
        grid.header.frame_id = "map"
        grid.info.width, grid.info.height = 2, 1
        grid.data = [0, 100]
        bag.write("/map", grid, T0)
        odom = Odometry(child_frame_id="base_link")
        odom.pose.covariance = [float(i) for i in range(36)]
        for i in range(3):
            bag.write("/odom", odom, T0 + (i + 1) * 1_000)
    with Reader(tmp_path / "ours") as reader:
        assert reader.message_count == 4 and reader.start_time == T0
        connections = {c.topic: c for c in reader.connections}
        assert connections["/map"].msgtype == "nav_msgs/msg/OccupancyGrid"
        assert connections["/odom"].msgcount == 3
        (offered,) = connections["/map"].ext.offered_qos_profiles
        assert offered.durability == QosDurability.TRANSIENT_LOCAL and offered.depth == 1
        decoded = [(c.topic, TYPESTORE.deserialize_cdr(raw, c.msgtype)) for c, _, raw in reader.messages()]
    assert decoded[0][0] == "/map" and list(decoded[0][1].data) == [0, 100]
    assert decoded[0][1].header.frame_id == "map"
    assert [m.child_frame_id for _, m in decoded[1:]] == ["base_link"] * 3
    assert list(decoded[1][1].pose.covariance)[35] == 35.0


@pytest.mark.parametrize("version", [8, 9])
def test_we_read_rosbags_written_bags(tmp_path, version):
    infinite = QosTime(sec=9223372036, nsec=854775807)
    latched = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                  infinite, infinite, QosLiveliness.AUTOMATIC, infinite, False)
    string_type = TYPESTORE.types["std_msgs/msg/String"]
    path = tmp_path / f"theirs{version}"
    with Writer(path, version=version, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=TYPESTORE,
                                           offered_qos_profiles=[latched])
        for i in range(3):
            writer.write(connection, T0 + i, TYPESTORE.serialize_cdr(string_type(data=f"hi {i}"),
                                                                     "std_msgs/msg/String"))
    reader = BagReader(path)
    assert reader.metadata is not None and reader.metadata.version == version
    topic = reader.topic("/chatter")
    assert (topic.type, topic.message_count) == ("std_msgs/msg/String", 3)
    (offered,) = topic.offered_qos_profiles
    assert offered.durability == "transient_local" and offered.reliability == "reliable"
    assert [m.message.data for m in reader.read_messages()] == ["hi 0", "hi 1", "hi 2"]
    assert reader.duration_ns == 2
