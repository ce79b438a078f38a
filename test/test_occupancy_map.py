"""Tests of OccupancyMap geometry and the Nav2 map_server loader.

Expected cell values are worked out by hand from nav2_map_server's rules
(map_io.cpp, loadMapFromFile):

* shade = mean of the channels / 255 with channels R, G, B (grey counts three
  times) and, in trinary mode only, alpha as a fourth channel;
* occ = shade if negate else 1 - shade;
* trinary: occupied_thresh < occ -> 100, occ < free_thresh -> 0, else -1;
* scale: alpha < 255 -> -1, else as trinary but in-between values
  rint((occ - free) / (occupied - free) * 100);
* raw: round(shade * 255) if <= 100 else -1 (negate ignored);
* image row 0 (top) -> grid row H - 1.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from brm_ros.planning.world.occupancy_map import MapError, OccupancyMap, load_map_yaml

DEFAULT_KEYS = {
    "image": "map.pgm",
    "resolution": "0.05",
    "origin": "[0.0, 0.0, 0.0]",
    "negate": "0",
    "occupied_thresh": "0.65",
    "free_thresh": "0.25",
}


def write_pgm(path, rows) -> None:
    """Binary 8-bit PGM; ``rows`` top row first."""
    h, w = len(rows), len(rows[0])
    path.write_bytes(b"P5\n%d %d\n255\n" % (w, h) + bytes(v for row in rows for v in row))


def write_png(path, pixels, pil_mode: str) -> None:
    """PNG from an (H, W, C) uint8 array (C = 2 LA, 3 RGB, 4 RGBA); top row first."""
    img = Image.fromarray(np.asarray(pixels, dtype=np.uint8))
    assert img.mode == pil_mode
    img.save(path, format="PNG")


def write_yaml(folder, drop=(), **overrides) -> str:
    """map.yaml in ``folder`` with DEFAULT_KEYS, overrides (YAML text) and ``drop``ped keys."""
    keys = {**DEFAULT_KEYS, **overrides}
    text = "".join(f"{k}: {v}\n" for k, v in keys.items() if k not in drop)
    path = folder / "map.yaml"
    path.write_text(text)
    return str(path)


def load_row(tmp_path, pixels, **yaml_keys) -> list[int]:
    """Load a one-row grey PGM and return its cell values, left to right."""
    write_pgm(tmp_path / "map.pgm", [pixels])
    return load_map_yaml(write_yaml(tmp_path, **yaml_keys)).data[0].tolist()


def load_png_row(tmp_path, pixels, pil_mode: str, **yaml_keys) -> list[int]:
    """Load a one-row PNG (pixels: list of tuples) and return its cell values."""
    write_png(tmp_path / "map.png", [pixels], pil_mode)
    return load_map_yaml(write_yaml(tmp_path, image="map.png", **yaml_keys)).data[0].tolist()


# ----------------------------------------------------------------- trinary

class TestTrinary:
    def test_thresholds_negate_0(self, tmp_path):
        # occ = 1 - p/255: 0 -> 1; 89 -> 0.6510 (> 0.65); 90 -> 0.6471;
        # 191 -> 0.2510; 192 -> 0.2471 (< 0.25); 255 -> 0.
        assert load_row(tmp_path, [0, 89, 90, 191, 192, 255]) == [100, 100, -1, -1, 0, 0]

    @pytest.mark.parametrize("negate", ["1", "true", "True"])
    def test_thresholds_negate_1(self, tmp_path, negate):
        # occ = p/255: 0 -> 0; 63 -> 0.2471; 64 -> 0.2510; 165 -> 0.6471; 166 -> 0.6510.
        got = load_row(tmp_path, [0, 63, 64, 165, 166, 255], negate=negate)
        assert got == [0, 0, -1, -1, 100, 100]

    def test_negate_false_keyword(self, tmp_path):
        assert load_row(tmp_path, [0, 255], negate="false") == [100, 0]

    def test_occ_equal_to_occupied_thresh_is_not_occupied(self, tmp_path):
        # black: occ = 1.0 exactly; 1.0 < 1.0 is false -> unknown.
        assert load_row(tmp_path, [0, 255], occupied_thresh="1.0") == [-1, 0]

    def test_occ_equal_to_free_thresh_is_not_free(self, tmp_path):
        # white: occ = 0.0 exactly; 0.0 < 0.0 is false -> unknown.
        assert load_row(tmp_path, [0, 255], free_thresh="0.0") == [100, -1]

    def test_exact_mid_range_boundaries_via_alpha(self, tmp_path):
        # Grey 85 with alpha 0 in trinary: shade = (3*85 + 0)/4/255 = 0.25
        # exactly, occ = 0.75 exactly.
        px = [(85, 0)]
        assert load_png_row(tmp_path, px, "LA", occupied_thresh="0.75") == [-1]
        assert load_png_row(tmp_path, px, "LA", occupied_thresh="0.7499") == [100]
        # negate: occ = 0.25 exactly
        assert load_png_row(tmp_path, px, "LA", negate="1", free_thresh="0.25") == [-1]
        assert load_png_row(tmp_path, px, "LA", negate="1", free_thresh="0.2501") == [0]

    def test_colour_is_the_plain_channel_mean(self, tmp_path):
        # green: mean 85 -> occ 0.667 -> 100 (luminance would give 150 -> unknown);
        # yellow: mean 170 -> occ 0.333 -> -1 (luminance would give free);
        # (60, 90, 120): mean 90 -> occ 0.647 -> -1; white -> 0.
        px = [(0, 255, 0), (255, 255, 0), (60, 90, 120), (255, 255, 255)]
        assert load_png_row(tmp_path, px, "RGB") == [100, -1, -1, 0]

    def test_alpha_is_averaged_in(self, tmp_path):
        # (r+g+b+a)/4: opaque white 255 -> 0; transparent white 191.25 -> occ 0.25 -> -1;
        # opaque black 63.75 -> occ 0.75 -> 100; transparent black 0 -> 100;
        # white at alpha 128: 223.25 -> occ 0.1245 -> 0.
        px = [(255, 255, 255, 255), (255, 255, 255, 0), (0, 0, 0, 255), (0, 0, 0, 0),
              (255, 255, 255, 128)]
        assert load_png_row(tmp_path, px, "RGBA") == [0, -1, 100, 100, 0]

    def test_mode_key_is_case_insensitive(self, tmp_path):
        assert load_row(tmp_path, [0, 90, 255], mode="TriNary") == [100, -1, 0]

    def test_palette_png(self, tmp_path):
        img = Image.new("P", (3, 1))
        img.putpalette([0, 0, 0, 255, 255, 255, 0, 255, 0] + [0] * (768 - 9))
        img.putdata([0, 1, 2])
        img.save(tmp_path / "map.png")
        # black -> 100, white -> 0, green (mean 85) -> 100
        assert load_map_yaml(write_yaml(tmp_path, image="map.png")).data[0].tolist() == [100, 0, 100]


# ----------------------------------------------------------------- scale

class TestScale:
    def test_in_between_values_are_scaled(self, tmp_path):
        # occ = 1 - p/255, scaled = rint((occ - 0.25) / 0.4 * 100):
        # 0 -> 100; 89 -> occ 0.651 -> 100; 90 -> 0.647 -> 99.26 -> 99;
        # 128 -> 0.498 -> 62.01 -> 62; 150 -> 0.412 -> 40.44 -> 40;
        # 191 -> 0.251 -> 0.245 -> 0; 192 -> 0.247 -> free 0; 255 -> 0.
        got = load_row(tmp_path, [0, 89, 90, 128, 150, 191, 192, 255], mode="scale")
        assert got == [100, 100, 99, 62, 40, 0, 0, 0]

    def test_negate(self, tmp_path):
        # occ = p/255: 128 -> 0.502 -> 62.99 -> 63; 255 -> 100; 0 -> 0.
        assert load_row(tmp_path, [128, 255, 0], mode="scale", negate="1") == [63, 100, 0]

    def test_transparent_is_unknown_and_alpha_not_averaged(self, tmp_path):
        # opaque grey 128 -> 62 (averaging alpha in would give 31);
        # alpha 254 or 0 -> unknown; opaque white -> 0.
        px = [(128, 128, 128, 255), (128, 128, 128, 254), (0, 0, 0, 0), (255, 255, 255, 255)]
        assert load_png_row(tmp_path, px, "RGBA", mode="scale") == [62, -1, -1, 0]

    def test_grey_alpha(self, tmp_path):
        assert load_png_row(tmp_path, [(150, 255), (150, 200)], "LA", mode="Scale") == [40, -1]

    def test_thresholds_exactly_hit(self, tmp_path):
        # black: occ 1.0 == occupied_thresh -> not "occupied" but scaled: rint(1.0*100) = 100;
        # white: occ 0.0 == free_thresh -> scaled: 0.
        got = load_row(tmp_path, [0, 255], mode="scale", occupied_thresh="1.0", free_thresh="0.0")
        assert got == [100, 0]


# ----------------------------------------------------------------- raw

class TestRaw:
    @pytest.mark.parametrize("negate", ["0", "1"])
    def test_values_pass_through_and_negate_is_ignored(self, tmp_path, negate):
        got = load_row(tmp_path, [0, 1, 50, 100, 101, 205, 255], mode="raw", negate=negate)
        assert got == [0, 1, 50, 100, -1, -1, -1]

    def test_colour_mean_rounded(self, tmp_path):
        # means 100, 101, 1/3, 2/3, 85; alpha ignored
        px = [(99, 100, 101, 255), (100, 101, 102, 255), (0, 0, 1, 255), (0, 1, 1, 0),
              (0, 0, 255, 0)]
        assert load_png_row(tmp_path, px, "RGBA", mode="RAW") == [100, -1, 0, 1, 85]


# ------------------------------------------------------- geometry and layout

def test_top_image_row_becomes_last_grid_row(tmp_path):
    write_pgm(tmp_path / "map.pgm", [[0, 0], [255, 255], [255, 0]])  # top, middle, bottom
    grid = load_map_yaml(write_yaml(tmp_path, resolution="1.0"))
    assert grid.data.tolist() == [[0, 100], [0, 0], [100, 100]]
    assert grid.data.flags["C_CONTIGUOUS"]
    assert (grid.height, grid.width) == (3, 2)
    # world (0.5, 2.5) is in the top-left of the picture
    row, col = grid.world_to_cell([0.5, 2.5])
    assert grid.data[row, col] == 100 and (row, col) == (2, 0)


def test_loaded_metadata(tmp_path):
    write_pgm(tmp_path / "map.pgm", [[255, 0, 255]])
    grid = load_map_yaml(write_yaml(tmp_path, resolution="0.1", origin="[-1.5, 2, 0.25]"))
    assert grid.resolution == 0.1
    assert grid.origin == (-1.5, 2.0, 0.25)
    assert grid.frame_id == "map"
    assert grid.data.dtype == np.int8


def test_origin_and_yaw_in_world_to_cell(tmp_path):
    # yaw = 90 deg: the grid's +u axis is world +y, its +v axis is world -x.
    write_pgm(tmp_path / "map.pgm", [[255, 255, 255], [255, 255, 255]])
    grid = load_map_yaml(write_yaml(tmp_path, resolution="0.5", origin=f"[1.0, 2.0, {math.pi / 2}]"))
    # (0.75, 2.75): offset (-0.25, 0.75) -> u = 0.75/0.5 = 1.5, v = 0.25/0.5 = 0.5
    # (0.4, 3.2): offset (-0.6, 1.2) -> u = 2.4, v = 1.2
    assert grid.world_to_cell([[0.75, 2.75], [0.4, 3.2]]).tolist() == [[0, 1], [1, 2]]
    # centre of cell (1, 2): local (1.25, 0.75) m -> world (1 - 0.75, 2 + 1.25)
    np.testing.assert_allclose(grid.cell_to_world([1, 2]), [0.25, 3.25], atol=1e-12)
    # (1.5, 2.5): offset (0.5, 0.5) -> v = -1: outside
    assert grid.contains([[0.4, 3.2], [1.5, 2.5]]).tolist() == [True, False]


class TestGeometry:
    grid = OccupancyMap(np.zeros((4, 6), np.int8), 0.05, (-10.0, -5.0, 0.0))

    def test_world_to_cell_with_offset_origin(self):
        # (0.13, 0.07) m from the origin -> col 2.6 -> 2, row 1.4 -> 1
        assert self.grid.world_to_cell([-9.87, -4.93]).tolist() == [1, 2]
        assert self.grid.world_to_cell(np.zeros((2, 3, 2)) + [-9.87, -4.93]).shape == (2, 3, 2)

    def test_cell_to_world_gives_centres(self):
        np.testing.assert_allclose(self.grid.cell_to_world([[0, 0], [3, 5]]),
                                   [[-9.975, -4.975], [-9.725, -4.825]], atol=1e-12)

    def test_contains_is_half_open(self):
        # grid spans x in [-10, -9.7), y in [-5, -4.8)
        pts = [[-10.0, -5.0], [-9.7001, -4.8001], [-9.7, -4.9], [-9.8, -4.8], [-10.0001, -4.9],
               [np.nan, -4.9]]
        assert self.grid.contains(pts).tolist() == [True, True, False, False, False, False]

    def test_round_trip_on_rotated_grid(self):
        grid = OccupancyMap(np.zeros((30, 40), np.int8), 0.07, (3.0, -2.0, 2.3))
        rng = np.random.default_rng(1)
        rc = np.stack([rng.integers(-5, 35, 200), rng.integers(-5, 45, 200)], axis=1)
        assert np.array_equal(grid.world_to_cell(grid.cell_to_world(rc)), rc)
        assert np.array_equal(grid.contains(grid.cell_to_world(rc)),
                              (rc[:, 0] >= 0) & (rc[:, 0] < 30) & (rc[:, 1] >= 0) & (rc[:, 1] < 40))

    def test_one_point_gives_the_cell_and_local_coordinates_of_a_batch(self):
        """The one-point path (the simulator's contact test) against the batched arrays, bit for bit."""
        grid = OccupancyMap(np.zeros((30, 40), np.int8), 0.07, (3.0, -2.0, 2.3))
        rng = np.random.default_rng(2)
        points = np.concatenate([rng.uniform(-5, 5, (300, 2)),
                                 grid.cell_to_world(rng.integers(-5, 45, (100, 2))),   # cell centres
                                 [[3.0, -2.0], [-0.0, 0.0]]])                         # the origin itself
        cells, local = grid.world_to_cell(points), grid.world_to_local(points)
        for i, point in enumerate(points):
            assert np.array_equal(grid.world_to_cell(point), cells[i]), i
            assert grid.world_to_cell(point).dtype == np.int64
            assert np.array_equal(grid.world_to_local(point), local[i]), i
        axis_aligned = OccupancyMap(np.zeros((4, 6), np.int8), 0.05, (-10.0, -5.0, 0.0))
        edges = np.array([[-10.0, -5.0], [-9.95, -4.95], [-9.7, -4.8], [-10.05, -5.05]])   # on cell edges
        assert [axis_aligned.world_to_cell(p).tolist() for p in edges] == axis_aligned.world_to_cell(edges).tolist()

    def test_bad_points(self):
        with pytest.raises(MapError, match="^xy:"):
            self.grid.world_to_cell([1.0, 2.0, 3.0])
        with pytest.raises(MapError, match="^xy:"):
            self.grid.world_to_cell([np.nan, 2.0])
        with pytest.raises(MapError, match="^xy:"):
            self.grid.world_to_cell([1e300, 2.0])
        with pytest.raises(MapError, match="^rc:"):
            self.grid.cell_to_world([[1, 2, 3]])


class TestObstacleMask:
    grid = OccupancyMap(np.array([[-1, 0, 64], [65, 100, 30]], np.int8), 0.05)

    def test_defaults(self):
        assert self.grid.obstacle_mask().tolist() == [[True, False, False], [True, True, False]]

    def test_unknown_free(self):
        got = self.grid.obstacle_mask(unknown_is_occupied=False)
        assert got.tolist() == [[False, False, False], [True, True, False]]

    def test_occupied_min_is_inclusive(self):
        got = self.grid.obstacle_mask(occupied_min=30)
        assert got.tolist() == [[True, False, True], [True, True, True]]

    @pytest.mark.parametrize("bad", [102, -1, 1.5, True, "65"])
    def test_bad_occupied_min(self, bad):
        with pytest.raises(MapError, match="^occupied_min:"):
            self.grid.obstacle_mask(occupied_min=bad)


# ------------------------------------------------------------- image paths

def test_image_path_relative_to_yaml_folder(tmp_path, monkeypatch):
    (tmp_path / "maps" / "imgs").mkdir(parents=True)
    write_pgm(tmp_path / "maps" / "imgs" / "a.pgm", [[0, 255]])
    yaml_path = write_yaml(tmp_path / "maps", image="imgs/a.pgm")
    monkeypatch.chdir(tmp_path)  # the cwd must not matter
    assert load_map_yaml(yaml_path).data.tolist() == [[100, 0]]


def test_absolute_image_path(tmp_path):
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "maps").mkdir()
    write_pgm(tmp_path / "elsewhere" / "a.pgm", [[255, 0]])
    yaml_path = write_yaml(tmp_path / "maps", image=str(tmp_path / "elsewhere" / "a.pgm"))
    assert load_map_yaml(yaml_path).data.tolist() == [[0, 100]]


# ------------------------------------------------------------------ errors

def expect_error(yaml_path: str, field: str, fragment: str = "") -> str:
    with pytest.raises(MapError) as info:
        load_map_yaml(yaml_path)
    message = str(info.value)
    assert message.startswith(f"{field}: "), message
    assert message.endswith(f"(in {yaml_path})"), message
    assert fragment in message
    return message


@pytest.fixture
def folder(tmp_path):
    write_pgm(tmp_path / "map.pgm", [[0, 255]])
    return tmp_path


def test_resolution_error_message_is_exact(folder):
    path = write_yaml(folder, resolution="-0.05")
    assert expect_error(path, "resolution") == f"resolution: must be > 0, got -0.05 (in {path})"


@pytest.mark.parametrize("key", list(DEFAULT_KEYS))
def test_missing_key(folder, key):
    expect_error(write_yaml(folder, drop=(key,)), key, "missing")


@pytest.mark.parametrize(
    "field, value, fragment",
    [
        ("resolution", "0", "> 0"),
        ("resolution", ".nan", "finite"),
        ("resolution", ".inf", "finite"),
        ("resolution", "abc", "number"),
        ("resolution", "true", "number"),
        ("origin", "[0.0, 0.0]", "[x, y, yaw]"),
        ("origin", "[0.0, 0.0, .nan]", "finite"),
        ("origin", "[0.0, a, 0.0]", "number"),
        ("origin", "abc", "[x, y, yaw]"),
        ("negate", "2", "0, 1"),
        ("negate", "maybe", "0, 1"),
        ("negate", "0.5", "0, 1"),
        ("occupied_thresh", "1.5", "[0, 1]"),
        ("occupied_thresh", "-0.1", "[0, 1]"),
        ("occupied_thresh", "high", "number"),
        ("occupied_thresh", ".nan", "finite"),
        ("free_thresh", "-0.1", "[0, 1]"),
        ("free_thresh", "0.7", "< occupied_thresh"),
        ("free_thresh", "0.65", "< occupied_thresh"),
        ("mode", "bogus", "trinary, scale, raw"),
        ("mode", "3", "trinary, scale, raw"),
        ("image", '""', "non-empty"),
        ("image", "5", "non-empty"),
    ],
)
def test_bad_value_names_its_field(folder, field, value, fragment):
    expect_error(write_yaml(folder, **{field: value}), field, fragment)


def test_missing_image_file(folder):
    expect_error(write_yaml(folder, image="nope.pgm"), "image", "not found")


def test_unreadable_image(folder):
    (folder / "junk.pgm").write_bytes(b"this is not an image")
    expect_error(write_yaml(folder, image="junk.pgm"), "image", "cannot read")


def test_image_is_a_directory(folder):
    (folder / "adir").mkdir()
    expect_error(write_yaml(folder, image="adir"), "image")


def test_unsupported_pixel_format(folder):
    (folder / "deep.pgm").write_bytes(b"P5\n2 1\n65535\n" + bytes([0, 1, 255, 255]))
    expect_error(write_yaml(folder, image="deep.pgm"), "image", "unsupported")


def test_missing_yaml_file(tmp_path):
    expect_error(str(tmp_path / "none.yaml"), "yaml", "cannot read")


@pytest.mark.parametrize("text", ["image: [unclosed\n", "a: b: c\n", "- 1\n- 2\n", "", "\x00\xff"])
def test_malformed_yaml(tmp_path, text):
    path = tmp_path / "map.yaml"
    path.write_bytes(text.encode("latin-1"))
    expect_error(str(path), "yaml")
