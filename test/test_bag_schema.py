"""Schema text of brm_ros.bag.schema: rosbag2's ros2msg layout, dependency resolution, errors."""
from __future__ import annotations

from pathlib import Path

import pytest

from brm_ros.bag.errors import MessageTypeError, SchemaError
from brm_ros.bag.schema import (SEPARATOR, DefinitionSource, message_definition, msg_dependencies,
                                type_description_hash)
from brm_ros.bag.typenames import import_message_class, normalize_type_name, parse_type_name, type_name_of

PROJECT_TYPES = [
    "std_msgs/msg/Header",
    "nav_msgs/msg/OccupancyGrid",
    "nav_msgs/msg/Path",
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/PoseArray",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "sensor_msgs/msg/Range",
    "sensor_msgs/msg/PointCloud2",
    "visualization_msgs/msg/MarkerArray",
    "diagnostic_msgs/msg/DiagnosticArray",
    "rosgraph_msgs/msg/Clock",
]


def share_file(type_name: str) -> str:
    """The installed .msg file of a type, read independently of the module under test."""
    from ament_index_python.packages import get_package_share_directory
    parsed = parse_type_name(type_name)
    path = Path(get_package_share_directory(parsed.package)) / "msg" / f"{parsed.name}.msg"
    return path.read_text()


def split_definitions(text: str) -> tuple[str, dict[str, str]]:
    """Split a ros2msg schema into the root text and {MSG name: text}."""
    delimiter = f"\n{SEPARATOR}\nMSG: "
    root, *rest = text.split(delimiter)
    parts = {}
    for chunk in rest:
        name, _, body = chunk.partition("\n")
        assert name not in parts, f"{name} appears twice"
        parts[name] = body
    return root, parts


def test_header_definition_is_file_then_time_with_rosbag2_delimiter():
    encoding, text = message_definition("std_msgs/msg/Header")
    assert encoding == "ros2msg"
    expected = (share_file("std_msgs/msg/Header") + "\n" + "=" * 80 + "\nMSG: builtin_interfaces/Time\n"
                + share_file("builtin_interfaces/msg/Time"))
    assert text == expected


def test_occupancy_grid_lists_each_dependency_once_in_rosbag2_order():
    _, text = message_definition("nav_msgs/OccupancyGrid")
    root, parts = split_definitions(text)
    assert root == share_file("nav_msgs/msg/OccupancyGrid")
    # depth first, each definition's dependencies in sorted order, each type once
    assert list(parts) == ["nav_msgs/MapMetaData", "builtin_interfaces/Time", "geometry_msgs/Pose",
                           "geometry_msgs/Point", "geometry_msgs/Quaternion", "std_msgs/Header"]
    for name, body in parts.items():
        assert body == share_file(name)


@pytest.mark.parametrize("type_name", PROJECT_TYPES)
def test_every_project_type_has_a_complete_definition(type_name):
    from mcap_ros2._dynamic import generate_dynamic  # independent ros2msg parser

    encoding, text = message_definition(type_name)
    assert encoding == "ros2msg"
    decoders = generate_dynamic(type_name, text)
    assert type_name in decoders
    root, parts = split_definitions(text)
    # every non-primitive field type of every definition is itself present
    defined = {parse_type_name(type_name).short, *parts}
    for name, body in [(parse_type_name(type_name).short, root), *parts.items()]:
        for dependency in msg_dependencies(body, name.split("/")[0]):
            assert dependency in defined, f"{dependency} (used by {name}) missing"


def test_type_hash_matches_the_graph_format():
    value = type_description_hash("nav_msgs/msg/OccupancyGrid")
    assert value.startswith("RIHS01_") and len(value) == len("RIHS01_") + 64
    assert type_description_hash("nav_msgs/msg/NoSuchType") == ""


def test_dependency_parsing_handles_arrays_bounds_constants_relative_and_header():
    text = "\n".join([
        "# a comment with a Type inside: geometry_msgs/Pose",
        "Header header",
        "Bar[] bars",
        "Bar[3] three_bars",
        "Baz[<=4] bounded",
        "string<=5 short_name",
        "string<=5[<=10] names",
        "wstring wide",
        "int8 LEVEL = 3",
        'string NAME="a # not a comment"',
        "std_msgs/String label  # trailing comment",
        "float64[36] covariance",
    ])
    assert msg_dependencies(text, "demo_msgs") == [
        "demo_msgs/Bar", "demo_msgs/Baz", "std_msgs/Header", "std_msgs/String"]


def test_unparseable_field_type_is_a_clear_error():
    with pytest.raises(SchemaError, match="line 2"):
        msg_dependencies("int8 a\n9bad/Type b\n", "demo_msgs")


def make_package(prefix: Path, package: str, files: dict[str, str]) -> None:
    folder = prefix / "share" / package / "msg"
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)


def test_custom_packages_with_relative_names_and_cycles(tmp_path):
    make_package(tmp_path, "demo_msgs", {
        "Outer.msg": "Header header\nInner[] inners\nother_msgs/Leaf leaf\n",
        "Inner.msg": "other_msgs/Leaf leaf\nInner2 next\n",
        "Inner2.msg": "Outer back_reference\n",  # cycles are not valid ROS, but must not hang
    })
    make_package(tmp_path, "other_msgs", {"Leaf.msg": "float32 value"})
    make_package(tmp_path, "std_msgs", {"Header.msg": "builtin_interfaces/Time stamp\nstring frame_id\n"})
    make_package(tmp_path, "builtin_interfaces", {"Time.msg": "int32 sec\nuint32 nanosec\n"})
    source = DefinitionSource([tmp_path])
    _, text = source.full_definition("demo_msgs/msg/Outer")
    root, parts = split_definitions(text)
    assert root == "Header header\nInner[] inners\nother_msgs/Leaf leaf\n"
    assert list(parts) == ["demo_msgs/Inner", "demo_msgs/Inner2", "other_msgs/Leaf", "std_msgs/Header",
                           "builtin_interfaces/Time"]
    assert parts["other_msgs/Leaf"] == "float32 value"


def test_missing_definitions_are_clear_errors(tmp_path):
    make_package(tmp_path, "demo_msgs", {"Outer.msg": "Missing m\n"})
    source = DefinitionSource([tmp_path])
    with pytest.raises(SchemaError, match="demo_msgs/msg/Missing"):
        source.full_definition("demo_msgs/Outer")
    with pytest.raises(SchemaError, match="no definition of nope_msgs/msg/Thing"):
        source.full_definition("nope_msgs/msg/Thing")
    with pytest.raises(MessageTypeError):
        source.full_definition("not a type")


def test_idl_only_types_fall_back_to_ros2idl(tmp_path):
    folder = tmp_path / "share" / "idl_msgs" / "msg"
    folder.mkdir(parents=True)
    (folder / "Only.idl").write_text('#include "idl_msgs/msg/Part.idl"\nmodule idl_msgs { };\n')
    (folder / "Part.idl").write_text("module idl_msgs { module msg { struct Part { long x; }; }; };\n")
    encoding, text = DefinitionSource([tmp_path]).full_definition("idl_msgs/msg/Only")
    assert encoding == "ros2idl"
    assert text.startswith(f"{SEPARATOR}\nIDL: idl_msgs/msg/Only\n#include")
    assert f"\n{SEPARATOR}\nIDL: idl_msgs/msg/Part\nmodule idl_msgs" in text


@pytest.mark.parametrize("text, expected", [
    ("nav_msgs/msg/OccupancyGrid", "nav_msgs/msg/OccupancyGrid"),
    ("nav_msgs/OccupancyGrid", "nav_msgs/msg/OccupancyGrid"),
    (" std_msgs/Header ", "std_msgs/msg/Header"),
])
def test_type_names_normalise(text, expected):
    assert normalize_type_name(text) == expected


@pytest.mark.parametrize("text", ["", "Header", "a/b/c/d", "pkg//Type", "1pkg/Type", "pkg/msg/"])
def test_bad_type_names_are_rejected(text):
    with pytest.raises(MessageTypeError):
        parse_type_name(text)


def test_message_classes_round_trip_through_names():
    from nav_msgs.msg import OccupancyGrid
    assert type_name_of(OccupancyGrid) == "nav_msgs/msg/OccupancyGrid"
    assert type_name_of(OccupancyGrid()) == "nav_msgs/msg/OccupancyGrid"
    assert import_message_class("nav_msgs/OccupancyGrid") is OccupancyGrid
    with pytest.raises(MessageTypeError, match="not installed"):
        import_message_class("nav_msgs/msg/NoSuchType")
    with pytest.raises(MessageTypeError, match="not installed"):
        import_message_class("no_such_pkg_msgs/msg/Thing")
    with pytest.raises(MessageTypeError):
        type_name_of(42)
