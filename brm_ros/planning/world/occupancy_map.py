"""Occupancy-grid map: the planner's model of free space.

Conventions follow ``nav_msgs/OccupancyGrid``: ``data[row, col]`` is an int8 in
0..100 (occupancy probability in percent) or -1 (unknown); row 0 is the bottom
of the map (smallest y), column 0 the left (smallest x); ``origin`` is the world
pose (x, y, yaw) of the lower-left corner of cell (0, 0).

Grid-local coordinates: a world point ``p`` maps to
``(u, v) = R(-yaw) (p - (x, y)) / resolution``, measured in cells, so cell
``(row, col)`` covers ``col <= u < col + 1`` and ``row <= v < row + 1``.

:func:`load_map_yaml` reads the Nav2 ``map_server`` YAML + image format.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from brm_ros.core.yaw_quaternion import yaw_through_quaternion


class MapError(ValueError):
    """A map that cannot be used; the message names the offending field."""


#: world_to_cell's error for a point beyond 2**62 cells (where the int64 index would overflow) or not finite.
_FAR_FROM_THE_MAP = "xy: world coordinates must be finite (and within 2**62 cells of the map)"


@dataclass(frozen=True)
class OccupancyMap:
    """An occupancy grid with its placement in the world.

    Parameters
    ----------
    data : ndarray, shape (H, W), int8
        Occupancy in percent (0 free .. 100 occupied), -1 unknown. Row 0 is the
        bottom row (y = origin y).
    resolution : float
        Cell edge length in metres (> 0). Kept as :func:`canonical_resolution`
        of the value given: ``nav_msgs/MapMetaData`` carries it as a float32,
        so a map read from a file and the same map received on ``/map`` get
        the same number (and the same roadmap).
    origin : tuple of float, (x, y, yaw)
        World pose of the lower-left corner of cell (0, 0), metres and radians.
    frame_id : str
        Frame of the map (``map``).
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame_id: str = "map"

    def __post_init__(self) -> None:
        data = np.asarray(self.data)
        if data.ndim != 2 or data.shape[0] < 1 or data.shape[1] < 1:
            raise MapError(f"data: expected a non-empty 2-D grid, got shape {data.shape}")
        if not np.isfinite(self.resolution) or self.resolution <= 0:
            raise MapError(f"resolution: must be a positive number of metres, got {self.resolution!r}")
        with np.errstate(over="ignore", under="ignore"):
            resolution = canonical_resolution(self.resolution)
        if not np.isfinite(resolution) or resolution <= 0:
            raise MapError(f"resolution: must fit a float32 (as nav_msgs/MapMetaData carries it), "
                           f"got {self.resolution!r}")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not all(np.isfinite(origin)):
            raise MapError(f"origin: expected finite [x, y, yaw], got {self.origin!r}")
        data = data.astype(np.int8, copy=False)
        if np.any((data < -1) | (data > 100)):
            raise MapError("data: values must be -1 (unknown) or 0..100")
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "resolution", resolution)

    @property
    def height(self) -> int:
        """Number of rows (cells along y)."""
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        """Number of columns (cells along x)."""
        return int(self.data.shape[1])

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent of the grid along its own x and y axes, metres: ``(W res, H res)``."""
        return (self.width * self.resolution, self.height * self.resolution)

    def world_to_local(self, xy: np.ndarray) -> np.ndarray:
        """Continuous grid-local coordinates in cells.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            World points (x, y) in metres.

        Returns
        -------
        ndarray, shape (..., 2), float
            ``(u, v)``: ``u`` along the grid's column axis, ``v`` along its row
            axis, in cells; the grid covers ``0 <= u < W``, ``0 <= v < H``.
        """
        xy = _as_points(xy, "xy")
        if xy.shape == (2,):
            return np.array(self._local_of_one(*xy.tolist()))
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx = xy[..., 0] - ox
        dy = xy[..., 1] - oy
        # Rotate by -yaw: the grid is the world rotated by +yaw about the origin.
        u = (c * dx + s * dy) / self.resolution
        v = (-s * dx + c * dy) / self.resolution
        return np.stack([u, v], axis=-1)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Index of the cell containing each world point.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            World points (x, y) in metres; must be finite.

        Returns
        -------
        ndarray, shape (..., 2), int64
            ``(row, col)``; may lie outside the grid (check with :meth:`contains`).
        """
        xy = _as_points(xy, "xy")
        if xy.shape == (2,):                    # one point (the simulator's contact test, every step)
            u, v = self._local_of_one(*xy.tolist())
            if not (abs(u) < 2.0**62 and abs(v) < 2.0**62):
                raise MapError(_FAR_FROM_THE_MAP)
            return np.array((math.floor(v), math.floor(u)), dtype=np.int64)
        uv = np.floor(self.world_to_local(xy))
        # Beyond 2**62 cells the int64 index would overflow silently.
        if not np.all(np.abs(uv) < 2.0**62):
            raise MapError(_FAR_FROM_THE_MAP)
        return np.stack([uv[..., 1], uv[..., 0]], axis=-1).astype(np.int64)

    def _local_of_one(self, x: float, y: float) -> tuple[float, float]:
        """:meth:`world_to_local` of one point, on Python floats (the same operations, without numpy's overhead)."""
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - ox, y - oy
        return (c * dx + s * dy) / self.resolution, (-s * dx + c * dy) / self.resolution

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """World position of cell centres.

        Parameters
        ----------
        rc : array_like, shape (..., 2)
            Cell indices ``(row, col)`` (need not lie inside the grid).

        Returns
        -------
        ndarray, shape (..., 2), float
            World (x, y) of the centre of each cell, metres.
        """
        rc = _as_points(rc, "rc")
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        lx = (rc[..., 1] + 0.5) * self.resolution
        ly = (rc[..., 0] + 0.5) * self.resolution
        return np.stack([ox + c * lx - s * ly, oy + s * lx + c * ly], axis=-1)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether world points lie inside the grid's bounds.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            World points (x, y) in metres. Non-finite points are outside.

        Returns
        -------
        ndarray, shape (...), bool
            True where ``0 <= u < W`` and ``0 <= v < H`` (half-open, matching
            :meth:`world_to_cell`).
        """
        uv = self.world_to_local(xy)
        with np.errstate(invalid="ignore"):
            return (
                (uv[..., 0] >= 0) & (uv[..., 0] < self.width)
                & (uv[..., 1] >= 0) & (uv[..., 1] < self.height)
            )

    def obstacle_mask(self, unknown_is_occupied: bool = True, occupied_min: int = 65) -> np.ndarray:
        """Cells the robot must not enter.

        Parameters
        ----------
        unknown_is_occupied : bool
            Whether unknown cells (-1) count as obstacles.
        occupied_min : int
            A known cell with occupancy ``>= occupied_min`` percent is an
            obstacle; 0..101 (101: no known cell is an obstacle).

        Returns
        -------
        ndarray, shape (H, W), bool
        """
        if isinstance(occupied_min, bool) or not isinstance(occupied_min, (int, np.integer)) \
                or not 0 <= occupied_min <= 101:
            raise MapError(f"occupied_min: must be an integer percentage in 0..101, got {occupied_min!r}")
        unknown = self.data < 0
        mask = (self.data >= occupied_min) & ~unknown
        if unknown_is_occupied:
            mask |= unknown
        return mask


def canonical_resolution(resolution: float) -> float:
    """The cell size as every source of the same map gives it: the shortest decimal of its float32.

    ``nav_msgs/MapMetaData.resolution`` is a float32, so map_server's 0.05
    arrives as 0.05000000074505806. Rounding to float32 and back to the
    shortest decimal that rounds to that float32 (numpy's unique formatting) gives 0.05
    from either value; every float that rounds to the same float32 gives the
    same result, and the function is idempotent. At most a float32 ulp
    (~6e-8 relative) from the value given.
    """
    return float(np.format_float_scientific(np.float32(resolution), unique=True))


def _as_points(xy: Any, field: str) -> np.ndarray:
    """``xy`` as a float array of shape (..., 2), or a MapError naming ``field``."""
    try:
        arr = np.asarray(xy, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MapError(f"{field}: expected numbers of shape (..., 2): {exc}") from None
    if arr.ndim < 1 or arr.shape[-1] != 2:
        raise MapError(f"{field}: expected shape (..., 2), got {arr.shape}")
    return arr


# --------------------------------------------------------------------------
# Nav2 map_server YAML + image loading
# --------------------------------------------------------------------------
#
# Semantics follow nav2_map_server (map_io.cpp, loadMapYaml/loadMapFromFile):
#   * shade = mean of the pixel's channels on 0..1, channels = R, G, B (a grey
#     pixel contributes its value three times); in *trinary* mode an image with
#     an alpha channel also averages in alpha (opaque = 1), so a transparent
#     pixel is darker: (R + G + B + A) / 4.
#   * occ = shade if negate else 1 - shade.
#   * trinary: occupied_thresh < occ -> 100; occ < free_thresh -> 0; else -1.
#   * scale:   alpha not fully opaque -> -1; then as trinary, except values in
#              between become rint((occ - free) / (occupied - free) * 100)
#              (rint: round half to even, like std::rint).
#   * raw:     value = round(shade * 255) (negate ignored, as in Nav2);
#              kept if 0..100, else -1.
#   * image row 0 (top) becomes grid row H - 1.
# Unlike map_server we also validate resolution and the thresholds, so a bad
# file fails here with a message naming the field instead of loading garbage.

MAP_MODES = ("trinary", "scale", "raw")
_REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")


def load_map_yaml(path: str | os.PathLike) -> OccupancyMap:
    """Load a map in the Nav2 ``map_server`` format.

    Parameters
    ----------
    path : str or path-like
        The map YAML. Keys: ``image`` (relative to the YAML's folder, or
        absolute), ``resolution`` [m/cell], ``origin`` [x, y, yaw], ``negate``
        (0/1 or true/false), ``occupied_thresh``, ``free_thresh`` and optional
        ``mode`` (``trinary`` default, ``scale``, ``raw``; case-insensitive).
        Images: anything Pillow reads in grey, grey+alpha, palette, RGB or RGBA
        (PGM and PNG in practice).

    Returns
    -------
    OccupancyMap
        ``data`` of shape (H, W) for an image of H rows and W columns,
        ``frame_id`` ``"map"``.

    Raises
    ------
    MapError
        The message starts with the offending field (``yaml``, ``image``,
        ``resolution``, ...) and ends with ``(in <path>)``.
    """
    path = os.fspath(path)
    doc = _read_map_yaml(path)

    def fail(field: str, problem: str) -> MapError:
        return MapError(f"{field}: {problem} (in {path})")

    for key in _REQUIRED_KEYS:
        if key not in doc:
            raise fail(key, "required key is missing")

    image = doc["image"]
    if not isinstance(image, str) or not image.strip():
        raise fail("image", f"must be a non-empty file name, got {image!r}")
    image_path = image if os.path.isabs(image) else os.path.join(os.path.dirname(path), image)

    resolution = _number(doc["resolution"], "resolution", fail)
    if not resolution > 0:
        raise fail("resolution", f"must be > 0, got {resolution!r}")

    origin = doc["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise fail("origin", f"must be a list [x, y, yaw], got {origin!r}")
    origin_xyt = tuple(_number(v, "origin", fail) for v in origin)
    # map_server publishes the yaw as a quaternion: decode it as a /map subscriber does (same bits).
    origin_xyt = (origin_xyt[0], origin_xyt[1], yaw_through_quaternion(origin_xyt[2]))

    negate = doc["negate"]
    if isinstance(negate, bool):
        negate_flag = negate
    elif isinstance(negate, int) and negate in (0, 1):
        negate_flag = bool(negate)
    else:
        raise fail("negate", f"must be 0, 1, true or false, got {negate!r}")

    occupied = _number(doc["occupied_thresh"], "occupied_thresh", fail)
    free = _number(doc["free_thresh"], "free_thresh", fail)
    if not 0.0 <= occupied <= 1.0:
        raise fail("occupied_thresh", f"must be in [0, 1], got {occupied!r}")
    if not 0.0 <= free <= 1.0:
        raise fail("free_thresh", f"must be in [0, 1], got {free!r}")
    if not free < occupied:
        raise fail("free_thresh", f"must be < occupied_thresh ({occupied!r}), got {free!r}")

    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in MAP_MODES:
        raise fail("mode", f"must be one of {', '.join(MAP_MODES)}, got {mode!r}")

    rgb, alpha = _read_image(image_path, fail)
    cells = pixels_to_occupancy(rgb, alpha, mode.lower(), negate_flag, occupied, free)
    # Image row 0 is the top of the picture; OccupancyGrid row 0 is the bottom.
    return OccupancyMap(np.ascontiguousarray(np.flipud(cells)), resolution, origin_xyt, "map")


def pixels_to_occupancy(
    rgb: np.ndarray,
    alpha: np.ndarray | None,
    mode: str,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
) -> np.ndarray:
    """Occupancy values of image pixels by the map_server rules.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3)
        Colour channels on 0..255 (grey images repeat the grey value).
    alpha : ndarray, shape (H, W), or None
        Alpha on 0..255 (255 opaque), None if the image has no alpha channel.
    mode : {"trinary", "scale", "raw"}
    negate : bool
        Whether dark means free (ignored by ``raw``, as in Nav2).
    occupied_thresh, free_thresh : float
        Thresholds on occupancy probability, ``0 <= free < occupied <= 1``.

    Returns
    -------
    ndarray, shape (H, W), int8
        0..100 or -1, in image row order (row 0 = top).
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    channel_sum = rgb.sum(axis=-1)
    n_channels = 3
    if mode == "trinary" and alpha is not None:
        # map_server averages alpha in with the colours in trinary mode only.
        channel_sum = channel_sum + np.asarray(alpha, dtype=np.float64)
        n_channels = 4
    shade = channel_sum / n_channels / 255.0
    occ = shade if negate else 1.0 - shade

    if mode == "raw":
        value = np.floor(shade * 255.0 + 0.5)  # std::round, values are >= 0
        return np.where(value <= 100, value, -1).astype(np.int8)

    out = np.full(occ.shape, -1, dtype=np.int8)
    occupied = occupied_thresh < occ
    free = ~occupied & (occ < free_thresh)
    out[occupied] = 100
    out[free] = 0
    if mode == "scale":
        between = ~occupied & ~free
        scaled = np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0)
        out[between] = scaled[between].astype(np.int8)
        if alpha is not None:
            out[np.asarray(alpha) < 255] = -1
    elif mode != "trinary":
        raise MapError(f"mode: must be one of {', '.join(MAP_MODES)}, got {mode!r}")
    return out


def _read_map_yaml(path: str) -> dict:
    """The YAML document at ``path`` as a dict, or a MapError naming ``yaml``."""
    import yaml  # local: only map loading needs PyYAML

    from brm_ros.parameters.files import safe_load_yaml

    try:
        with open(path, "r", encoding="utf-8") as stream:
            doc = safe_load_yaml(stream)
    except OSError as exc:
        raise MapError(f"yaml: cannot read the map file: {exc.strerror or exc} (in {path})") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise MapError(f"yaml: malformed YAML: {exc} (in {path})") from None
    if not isinstance(doc, dict):
        raise MapError(f"yaml: expected a mapping of keys, got {type(doc).__name__} (in {path})")
    return doc


def _number(value: Any, field: str, fail) -> float:
    """A finite float from a YAML scalar, or the error ``fail(field, ...)``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(field, f"must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise fail(field, f"must be finite, got {value!r}")
    return value


def _read_image(image_path: str, fail) -> tuple[np.ndarray, np.ndarray | None]:
    """Pixels of an image file as (rgb (H, W, 3) uint8, alpha (H, W) uint8 or None)."""
    from PIL import Image, UnidentifiedImageError  # local: only map loading needs Pillow

    try:
        with Image.open(image_path) as img:
            img.load()
            mode = img.mode
            has_transparency = "transparency" in img.info
            if mode == "1":
                img, mode = img.convert("L"), "L"
            if mode == "P" or (mode in ("L", "RGB") and has_transparency):
                # Palette colours and tRNS transparency: let Pillow expand them.
                with_alpha = has_transparency or (mode == "P" and _palette_has_alpha(img))
                mode = "RGBA" if with_alpha else "RGB"
                img = img.convert(mode)
            if mode not in ("L", "LA", "RGB", "RGBA"):
                raise fail("image", f"unsupported pixel format {mode!r} in {image_path} "
                                    "(use 8-bit grey, grey+alpha, palette, RGB or RGBA)")
            pixels = np.asarray(img, dtype=np.uint8)
    except FileNotFoundError:
        raise fail("image", f"file not found: {image_path}") from None
    except (OSError, UnidentifiedImageError, Image.DecompressionBombError, ValueError) as exc:
        if isinstance(exc, MapError):
            raise
        raise fail("image", f"cannot read {image_path}: {exc}") from None
    if pixels.ndim == 2:
        pixels = pixels[..., np.newaxis]
    if pixels.shape[0] < 1 or pixels.shape[1] < 1:
        raise fail("image", f"empty image {image_path}")
    if mode in ("L", "LA"):
        rgb = np.repeat(pixels[..., :1], 3, axis=-1)
    else:
        rgb = pixels[..., :3]
    alpha = pixels[..., -1] if mode in ("LA", "RGBA") else None
    return rgb, alpha


def _palette_has_alpha(img) -> bool:
    """Whether a palette image's palette carries alpha."""
    return getattr(img, "palette", None) is not None and "A" in img.palette.mode
