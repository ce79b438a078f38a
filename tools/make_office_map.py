#!/usr/bin/env python3
"""Write the bundled default map: an office floor with two routes west -> east.

Outputs (deterministic; rerunning reproduces the same bytes for the map files):

* ``config/maps/office.pgm`` + ``config/maps/office.yaml``: Nav2 map_server
  format, trinary, 0.05 m cells, origin (0, 0, 0) so world (0, 0) is the
  lower-left corner of the 40 m x 24 m floor.
* ``config/maps/office_beacons.yaml``: UWB beacon positions.
* ``doc/office_map.png``: a picture of the map, beacons and both routes.

Layout (metres, walls 0.2 m thick)::

    y=24 +--------------------------------------------------------------+
         | north corridor (y 21..23.8) |  hall   | north corridor       |
    y=21 +--door--+-----door-----+     | (table) +--door--+--door--+door+
         | west   |   office A   |     |         |office B|office C| E  |
         | lobby  |              |     |         |        |        | a  |
    y=13 | (start)+==============+=====+=========+========+========+ s  |
         |  (3,12)   central corridor  y 11..13  (no beacons)  (37,12) t  |
    y=11 |        +====door======+====door=======+==door==+==door==+    |
         |        |  south offices (dead ends, no beacons)  |        |    |
    y=5  +--door--+              |               |         |       +door+
         | store  |              |               |         |       |store|
    y=0  +--------------------------------------------------------------+
         x=0     x=6.2          x=14            x=22      x=28    x=34  x=40

* Short route (about 34 m): start (3, 12) -> central corridor -> goal (37, 12).
  No beacon can be seen from it between x = 6.2 and x = 34.
* Long route (about 54.8 m, 61 % longer): start -> lobby north door (3, 21) ->
  north corridor (y = 22.4) -> through the hall (doors at x = 14 and x = 22) ->
  east room north door (37, 21) -> goal. Beacons line it.

Run from the repository root: ``python3 tools/make_office_map.py``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

RESOLUTION = 0.05          # [m/cell]
WIDTH_M, HEIGHT_M = 40.0, 24.0
WALL = 0.2                 # [m] wall thickness

# Map_server grey levels (as written by map_saver): free 254, occupied 0.
FREE_PIXEL, WALL_PIXEL = 254, 0

START = (3.0, 12.0)
GOAL = (37.0, 12.0)

# Waypoints of the two routes, for the picture and the tests' expectations.
SHORT_ROUTE = [START, GOAL]
LONG_ROUTE = [START, (3.0, 22.4), (37.0, 22.4), GOAL]

# Axis-aligned rectangles (x0, x1, y0, y1) in metres.
WALLS = [
    # outer walls
    (0.0, WIDTH_M, 0.0, WALL),
    (0.0, WIDTH_M, HEIGHT_M - WALL, HEIGHT_M),
    (0.0, WALL, 0.0, HEIGHT_M),
    (WIDTH_M - WALL, WIDTH_M, 0.0, HEIGHT_M),
    # central corridor (y 11..13), walls along both sides
    (6.0, 34.2, 10.8, 11.0),
    (6.0, 34.2, 13.0, 13.2),
    # west lobby / east room side walls facing the corridor block
    (6.0, 6.2, 0.0, 21.0),
    (34.0, 34.2, 0.0, 21.0),
    # storerooms south of the lobby and of the east room
    (0.0, 6.2, 5.0, 5.2),
    (34.0, WIDTH_M, 5.0, 5.2),
    # south side of the north corridor (offices and rooms below it)
    (0.0, 14.2, 20.8, 21.0),
    (22.0, WIDTH_M, 20.8, 21.0),
    # hall (x 14.2..22, y 13.2..23.8) spans the corridor's height
    (14.0, 14.2, 13.0, HEIGHT_M),
    (22.0, 22.2, 13.0, HEIGHT_M),
    # north offices: divider between office B and office C
    (28.0, 28.2, 13.0, 21.0),
    # south offices: dividers
    (14.0, 14.2, 0.0, 11.0),
    (22.0, 22.2, 0.0, 11.0),
    (28.0, 28.2, 0.0, 11.0),
    # a meeting table in the hall
    (16.5, 19.5, 15.5, 17.5),
]

DOORS = [
    # the central corridor opens fully (2 m) into the lobby and the east room
    (6.0, 6.2, 11.0, 13.0),
    (34.0, 34.2, 11.0, 13.0),
    # storeroom doors
    (2.2, 3.8, 5.0, 5.2),
    (36.2, 37.8, 5.0, 5.2),
    # onto the north corridor: lobby, office A, office B, office C, east room
    (2.2, 3.8, 20.8, 21.0),
    (9.2, 10.8, 20.8, 21.0),
    (24.2, 25.8, 20.8, 21.0),
    (30.2, 31.8, 20.8, 21.0),
    (36.2, 37.8, 20.8, 21.0),
    # hall doors, in line with the north corridor
    (14.0, 14.2, 21.6, 23.2),
    (22.0, 22.2, 21.6, 23.2),
    # south offices onto the central corridor (dead ends)
    (9.3, 10.7, 10.8, 11.0),
    (17.3, 18.7, 10.8, 11.0),
    (24.3, 25.7, 10.8, 11.0),
    (30.3, 31.7, 10.8, 11.0),
]

# (x, y): clustered near the start and along the long route; none can be
# seen from the central corridor, and none from the goal room, so that the
# uncertainty on arrival depends on the route taken (the last beacon contact
# of the short route is 26 m before the goal, that of the long route about
# 10 m). The one at x = 0.175 sits in the innermost cell of the outer wall (a
# wall-mounted anchor).
BEACONS = [
    (0.175, 16.0),   # lobby, west wall
    (5.0, 7.0),      # lobby, south-east
    (5.5, 20.4),     # lobby, by the north door
    (7.5, 23.6),     # north corridor, west part
    (12.5, 21.2),    # north corridor, by office A
    (18.0, 20.5),    # hall
    (20.5, 23.6),    # hall, by the east door
    (26.0, 23.6),    # north corridor, east part
    (31.5, 21.2),    # north corridor, by office C
]


def rasterise(walls, doors, resolution: float, width_m: float, height_m: float) -> np.ndarray:
    """Occupancy of the floor plan.

    Parameters
    ----------
    walls, doors : list of (x0, x1, y0, y1)
        Rectangles in metres; a cell is wall if its centre lies in a wall
        rectangle and in no door rectangle.
    resolution : float
        Cell size, metres.
    width_m, height_m : float
        Floor extent, metres.

    Returns
    -------
    ndarray, shape (H, W), bool
        True for wall; row 0 is the bottom (y = 0).
    """
    cols = int(round(width_m / resolution))
    rows = int(round(height_m / resolution))
    cx = (np.arange(cols) + 0.5) * resolution
    cy = (np.arange(rows) + 0.5) * resolution

    def cover(rects) -> np.ndarray:
        out = np.zeros((rows, cols), dtype=bool)
        for x0, x1, y0, y1 in rects:
            out |= ((cy >= y0) & (cy < y1))[:, None] & ((cx >= x0) & (cx < x1))[None, :]
        return out

    return cover(walls) & ~cover(doors)


def map_yaml_text(image_name: str) -> str:
    """The map_server YAML for the office image."""
    return (
        "# Office floor, 40 m x 24 m, generated by tools/make_office_map.py.\n"
        "# Nav2 map_server format; world (0, 0) is the lower-left corner.\n"
        f"image: {image_name}\n"
        "mode: trinary\n"
        f"resolution: {RESOLUTION}\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.25\n"
    )


def beacons_yaml_text() -> str:
    """The beacon file, with its format documented at the top."""
    lines = [
        "# UWB beacons of the office map (config/maps/office.yaml), generated by",
        "# tools/make_office_map.py. World coordinates in metres, map frame.",
        "#",
        "# Format:",
        "#   beacons:",
        "#     - {id: 0, x: 1.0, y: 2.0}   # id optional, defaults to the list index",
        "#     - [3.5, 2.0]                # a bare [x, y] pair is accepted too",
        "# A file may also be just a list of [x, y] pairs. Ids must be unique.",
        "# Read with brm_ros.planning.world.beacons.load_beacons_yaml.",
        "beacons:",
    ]
    lines += [f"  - {{id: {i}, x: {x}, y: {y}}}" for i, (x, y) in enumerate(BEACONS)]
    return "\n".join(lines) + "\n"


def write_map_files(out_dir: Path) -> tuple[Path, Path, Path]:
    """Write office.pgm, office.yaml and office_beacons.yaml into ``out_dir``."""
    from PIL import Image

    out_dir.mkdir(parents=True, exist_ok=True)
    walls = rasterise(WALLS, DOORS, RESOLUTION, WIDTH_M, HEIGHT_M)
    # Image row 0 is the top of the picture: flip the bottom-up grid.
    pixels = np.where(np.flipud(walls), WALL_PIXEL, FREE_PIXEL).astype(np.uint8)
    pgm = out_dir / "office.pgm"
    Image.fromarray(pixels).save(pgm, format="PPM")  # binary P5
    yaml_path = out_dir / "office.yaml"
    yaml_path.write_text(map_yaml_text(pgm.name))
    beacons_path = out_dir / "office_beacons.yaml"
    beacons_path.write_text(beacons_yaml_text())
    return pgm, yaml_path, beacons_path


def route_length(route) -> float:
    """Length of a polyline of (x, y) waypoints, metres."""
    pts = np.asarray(route, dtype=float)
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def render_png(map_yaml: Path, beacons_yaml: Path, png: Path) -> None:
    """Draw the map, beacons, start/goal and both routes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sys.path.insert(0, str(REPO))
    from brm_ros.planning.world.beacons import load_beacons_yaml
    from brm_ros.planning.world.occupancy_map import load_map_yaml

    grid = load_map_yaml(map_yaml)
    ids, xy = load_beacons_yaml(beacons_yaml)
    w, h = grid.size_m
    fig, ax = plt.subplots(figsize=(12, 7.6), dpi=100)
    ax.imshow(grid.obstacle_mask(), origin="lower", cmap="Greys", extent=(0, w, 0, h),
              interpolation="nearest")
    for route, colour, label in ((SHORT_ROUTE, "tab:red", "short route (no beacons)"),
                                 (LONG_ROUTE, "tab:blue", "long route (beacons)")):
        pts = np.asarray(route)
        ax.plot(pts[:, 0], pts[:, 1], "--", color=colour, lw=2,
                label=f"{label}: {route_length(route):.1f} m")
    ax.scatter(xy[:, 0], xy[:, 1], marker="^", s=90, color="tab:orange", edgecolor="k",
               zorder=5, label="beacons")
    for beacon_id, (x, y) in zip(ids, xy):
        ax.annotate(str(beacon_id), (x, y), textcoords="offset points", xytext=(5, -12), fontsize=9)
    ax.plot(*START, "o", color="tab:green", ms=11, mec="k", label=f"start {START}")
    ax.plot(*GOAL, "*", color="tab:green", ms=16, mec="k", label=f"goal {GOAL}")
    ax.set_xlim(-0.5, w + 0.5)
    ax.set_ylim(-0.5, h + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("office.yaml: 40 m x 24 m, 0.05 m cells")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, fontsize=9)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, metadata={"Software": None})
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=REPO / "config" / "maps",
                        help="folder for office.pgm, office.yaml, office_beacons.yaml")
    parser.add_argument("--png", type=Path, default=REPO / "doc" / "office_map.png",
                        help="picture of the map")
    parser.add_argument("--no-png", action="store_true", help="skip the picture")
    args = parser.parse_args(argv)
    _, map_yaml, beacons_yaml = write_map_files(args.out_dir)
    if not args.no_png:
        render_png(map_yaml, beacons_yaml, args.png)
    print(f"wrote {args.out_dir}; short route {route_length(SHORT_ROUTE):.1f} m, "
          f"long route {route_length(LONG_ROUTE):.1f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
