"""Tests of brm_ros.planning.world.beacons.load_beacons_yaml."""
from __future__ import annotations

import numpy as np
import pytest

from brm_ros.planning.world.beacons import BeaconFileError, load_beacons_yaml, parse_beacons


def write(tmp_path, text: str) -> str:
    path = tmp_path / "beacons.yaml"
    path.write_text(text)
    return str(path)


def test_mapping_entries_with_and_without_ids(tmp_path):
    path = write(tmp_path, "beacons:\n"
                           "  - {id: 7, x: 1.0, y: 2.0}\n"
                           "  - {x: 3, y: -4.5}\n"        # id defaults to its index, 1
                           "  - {id: 0, x: 0.5, y: 0.25, z: 2.0, name: hall}\n")
    ids, xy = load_beacons_yaml(path)
    assert ids == [7, 1, 0]
    assert xy.dtype == float and xy.shape == (3, 2)
    np.testing.assert_array_equal(xy, [[1.0, 2.0], [3.0, -4.5], [0.5, 0.25]])


def test_plain_list_of_pairs(tmp_path):
    ids, xy = load_beacons_yaml(write(tmp_path, "- [1.0, 2.0]\n- [3.5, -1]\n"))
    assert ids == [0, 1]
    np.testing.assert_array_equal(xy, [[1.0, 2.0], [3.5, -1.0]])


def test_pairs_inside_a_beacons_key(tmp_path):
    ids, xy = load_beacons_yaml(write(tmp_path, "beacons: [[1, 2], {x: 3, y: 4}]\n"))
    assert ids == [0, 1]
    np.testing.assert_array_equal(xy, [[1.0, 2.0], [3.0, 4.0]])


@pytest.mark.parametrize("text", ["beacons: []\n", "beacons:\n", "[]\n"])
def test_no_beacons(tmp_path, text):
    ids, xy = load_beacons_yaml(write(tmp_path, text))
    assert ids == [] and xy.shape == (0, 2)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("beacons:\n  - {x: 1, y: 2}\n  - {x: 1}\n", "beacons[1]: missing 'y'"),
        ("beacons:\n  - {y: 2}\n", "beacons[0]: missing 'x'"),
        ("beacons:\n  - {x: .nan, y: 2}\n", "beacons[0]: 'x' must be finite"),
        ("beacons:\n  - {x: 1, y: -.inf}\n", "beacons[0]: 'y' must be finite"),
        ("beacons:\n  - {x: '1.0', y: 2}\n", "beacons[0]: 'x' must be a number"),
        ("beacons:\n  - {x: true, y: 2}\n", "beacons[0]: 'x' must be a number"),
        ("beacons:\n  - {id: 3, x: 1, y: 2}\n  - {id: 3, x: 2, y: 2}\n",
         "beacons[1]: duplicate id 3 (already used by beacons[0])"),
        # an implicit id (the index) colliding with an explicit one
        ("beacons:\n  - {id: 1, x: 1, y: 2}\n  - {x: 2, y: 2}\n", "beacons[1]: duplicate id 1"),
        ("beacons:\n  - {id: a, x: 1, y: 2}\n", "beacons[0]: id must be an integer"),
        ("beacons:\n  - {id: 1.5, x: 1, y: 2}\n", "beacons[0]: id must be an integer"),
        ("- [1, 2]\n- [1, 2, 3]\n", "beacons[1]: expected an [x, y] pair"),
        ("- [1, .nan]\n", "beacons[0]: 'y' must be finite"),
        ("- 5\n", "beacons[0]: expected"),
        ("beacons: {x: 1, y: 2}\n", "beacons: expected a list"),
        ("anchors: []\n", "beacons: required key is missing"),
        ("beacons: [\n", "malformed YAML"),
    ],
)
def test_errors_name_the_entry(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(ValueError) as info:
        load_beacons_yaml(path)
    assert isinstance(info.value, BeaconFileError)
    assert fragment in str(info.value)
    assert str(info.value).endswith(f"(in {path})")


def test_missing_file(tmp_path):
    with pytest.raises(BeaconFileError, match="cannot read"):
        load_beacons_yaml(tmp_path / "none.yaml")


def test_parse_beacons_on_a_document():
    ids, xy = parse_beacons({"beacons": [{"id": 2, "x": 1, "y": 1}]})
    assert ids == [2] and xy.tolist() == [[1.0, 1.0]]
