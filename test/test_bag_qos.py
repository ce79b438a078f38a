"""Offered-QoS YAML and metadata.yaml handling (brm_ros.bag.qos / brm_ros.bag.metadata)."""
from __future__ import annotations

import pytest
import yaml

from brm_ros.bag.errors import BagError
from brm_ros.bag.metadata import BagMetadata, FileMetadata, TopicMetadata, load_metadata_text
from brm_ros.bag.qos import (DURATION_INFINITE_NS, QosProfileRecord, as_profile_records, dump_qos_profiles,
                             parse_qos_profiles, playback_profile, profile_from_rclpy)

LATCHED = QosProfileRecord(history="keep_last", depth=1, reliability="reliable", durability="transient_local",
                           deadline_ns=DURATION_INFINITE_NS, lifespan_ns=DURATION_INFINITE_NS,
                           liveliness="automatic", liveliness_lease_duration_ns=DURATION_INFINITE_NS)

LATCHED_YAML = """\
- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""

# What rosbag2 up to Iron (metadata version <= 8) stores: the rmw enum integers.
HUMBLE_YAML = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n"
               "    nsec: 4294967295\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n"
               "  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false")


def test_dump_matches_rosbag2_layout_exactly():
    assert dump_qos_profiles([LATCHED]) == LATCHED_YAML
    assert dump_qos_profiles([]) == ""


def test_dump_parses_back_and_with_several_publishers():
    other = LATCHED.with_changes(reliability="best_effort", durability="volatile", depth=5)
    text = dump_qos_profiles([LATCHED, other])
    assert parse_qos_profiles(text) == [LATCHED, other]
    assert len(yaml.safe_load(text)) == 2


def test_legacy_integer_enums_and_foxy_infinite_are_understood():
    (profile,) = parse_qos_profiles(HUMBLE_YAML)
    assert profile.history == "unknown" and profile.depth == 0
    assert profile.reliability == "reliable" and profile.durability == "transient_local"
    assert profile.liveliness == "automatic"
    assert profile.deadline_ns == DURATION_INFINITE_NS  # Fast-DDS Foxy "infinite"
    assert profile.lifespan_ns == DURATION_INFINITE_NS
    assert profile.liveliness_lease_duration_ns == 0


@pytest.mark.parametrize("text", [
    "- history: keep_last\n  reliability: sometimes\n",
    "- history: 17\n",
    "not: a list",
    "- [1, 2]",
    "- deadline: 5",
    ": : :",
])
def test_bad_qos_yaml_is_a_bag_error(text):
    with pytest.raises(BagError):
        parse_qos_profiles(text)


def test_record_validates_its_fields():
    with pytest.raises(BagError):
        QosProfileRecord(durability="sticky")
    with pytest.raises(BagError):
        QosProfileRecord(depth=-1)
    with pytest.raises(BagError):
        QosProfileRecord(deadline_ns=-5)


def test_playback_profile_follows_rosbag2_adaptation():
    graph_reported = LATCHED.with_changes(history="unknown", depth=0)
    played = playback_profile([graph_reported, graph_reported])
    assert played.durability == "transient_local" and played.reliability == "reliable"
    assert played.history == "keep_last" and played.depth == 10
    assert playback_profile([LATCHED]) == LATCHED
    # publishers that disagree on a compatibility policy: fall back to the default
    assert playback_profile([LATCHED, LATCHED.with_changes(durability="volatile")]) == QosProfileRecord()
    assert playback_profile([]) == QosProfileRecord()


def test_rclpy_profiles_convert_both_ways():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from brm_ros.bag.ros_qos import subscription_qos_for, to_rclpy_profile

    profile = QoSProfile(depth=3, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
    record = profile_from_rclpy(profile)
    assert (record.history, record.depth, record.reliability, record.durability) == \
        ("keep_last", 3, "best_effort", "transient_local")
    back = to_rclpy_profile(record)
    assert back.history == HistoryPolicy.KEEP_LAST and back.depth == 3
    assert back.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert back.reliability == ReliabilityPolicy.BEST_EFFORT
    assert to_rclpy_profile(LATCHED).deadline.nanoseconds == DURATION_INFINITE_NS
    assert as_profile_records(None) == [QosProfileRecord()]
    assert as_profile_records([profile, LATCHED]) == [record, LATCHED]
    with pytest.raises(BagError):
        as_profile_records(object())
    request = subscription_qos_for([profile, QoSProfile(depth=1)], depth=7)
    assert request.reliability == ReliabilityPolicy.BEST_EFFORT
    assert request.durability == DurabilityPolicy.VOLATILE and request.depth == 7
    latched_request = subscription_qos_for([to_rclpy_profile(LATCHED)])
    assert latched_request.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert latched_request.reliability == ReliabilityPolicy.RELIABLE


def sample_metadata() -> BagMetadata:
    return BagMetadata(
        duration_ns=1_500_000_000, starting_time_ns=1_700_000_000_123_456_789, message_count=3,
        topics=[TopicMetadata("/map", "nav_msgs/msg/OccupancyGrid", offered_qos_profiles=[LATCHED],
                              type_description_hash="RIHS01_" + "0" * 64, message_count=1),
                TopicMetadata("/odom", "nav_msgs/msg/Odometry", message_count=2)],
        relative_file_paths=["bag_0.mcap"],
        files=[FileMetadata("bag_0.mcap", 1_700_000_000_123_456_789, 1_500_000_000, 3)],
        ros_distro="jazzy")


def test_metadata_dump_has_rosbag2_version_9_layout():
    document = yaml.safe_load(sample_metadata().dump())
    info = document["rosbag2_bagfile_information"]
    assert list(info) == ["version", "storage_identifier", "duration", "starting_time", "message_count",
                          "topics_with_message_count", "compression_format", "compression_mode",
                          "relative_file_paths", "files", "custom_data", "ros_distro"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["duration"] == {"nanoseconds": 1_500_000_000}
    assert info["starting_time"] == {"nanoseconds_since_epoch": 1_700_000_000_123_456_789}
    meta = info["topics_with_message_count"][0]["topic_metadata"]
    assert list(meta) == ["name", "type", "serialization_format", "offered_qos_profiles",
                          "type_description_hash"]
    assert meta["offered_qos_profiles"] == yaml.safe_load(LATCHED_YAML)  # a sequence in version 9
    assert info["files"][0] == {"path": "bag_0.mcap",
                                "starting_time": {"nanoseconds_since_epoch": 1_700_000_000_123_456_789},
                                "duration": {"nanoseconds": 1_500_000_000}, "message_count": 3}


def test_metadata_round_trips():
    original = sample_metadata()
    assert load_metadata_text(original.dump()) == original
    assert load_metadata_text(original.dump(top_level=False)) == original


def test_version_5_metadata_with_qos_string_is_read():
    text = f"""rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 10
  starting_time:
    nanoseconds_since_epoch: 20
  message_count: 1
  topics_with_message_count:
    - topic_metadata:
        name: /map
        type: nav_msgs/msg/OccupancyGrid
        serialization_format: cdr
        offered_qos_profiles: {yaml.safe_dump(HUMBLE_YAML).strip()}
      message_count: 1
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - old_0.mcap
  files:
    - path: old_0.mcap
      starting_time:
        nanoseconds_since_epoch: 20
      duration:
        nanoseconds: 10
      message_count: 1
"""
    metadata = load_metadata_text(text)
    assert metadata.version == 5 and metadata.ros_distro == ""
    (topic,) = metadata.topics
    assert topic.offered_qos_profiles[0].durability == "transient_local"
    assert topic.type_description_hash == ""


@pytest.mark.parametrize("text", [
    "rosbag2_bagfile_information: 3",
    "rosbag2_bagfile_information: {storage_identifier: mcap}",
    "rosbag2_bagfile_information: {version: 9, topics_with_message_count: 5}",
    "rosbag2_bagfile_information: {version: 9, topics_with_message_count: [{topic_metadata: {name: /a}}]}",
    "rosbag2_bagfile_information: {version: nine}",
    "{{{",
])
def test_bad_metadata_is_a_bag_error(text):
    with pytest.raises(BagError):
        load_metadata_text(text)
