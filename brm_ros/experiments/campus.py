"""``campus`` (paper Fig. 8): a campus-scale map, about 1 km a side, BRM / min-max BRM vs shortest path.

Map: :func:`.maps.campus_map` (1000 m × 1000 m at 1 m): 110 m city blocks
with 16 m streets, one to three buildings per block, some open quads; the
robot must stay outside the buildings. Start in the bottom-right corner,
goal in the top-left corner, both on the street along the border.
Beacons: 21 Gaussian clusters (std 20 m, 4 each, on free cells, every 75 m)
forming a chain up the east side and along the north edge, the last one
about 170 m from the goal, plus 15 scattered uniformly, minus those within
150 m of the goal (so the arrival belief depends on the route). Range 40 m
(σ = 0.05 m + 1 % of the distance), buildings block; 2,500 medial-axis
nodes, 1 m EKF steps (a coarser step for the larger scale: one set of
readings per metre), robot radius 1 m; BRM, min-max BRM and the shortest
path, each executed ``runs`` times (12) at 5 m/s.
``--quick``: the same recipe on 250 m, 200 nodes, 2 per cluster, no
scattered beacon within 40 m of the goal, 1 run.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..scenarios.synthetic import random_free_beacons
from . import maps
from .examples import WORLD_BUILDERS, ExampleConfig, make_world, run_example

NAME = "campus"
TITLE = "Campus-scale example, ~1 km a side (paper Fig. 8)"

#: Cluster centres as fractions of the side: a chain up the east side and along the north edge.
CLUSTERS = tuple([(0.9, y) for y in np.arange(0.1, 0.86, 0.075)] + [(x, 0.9) for x in np.arange(0.825, 0.14, -0.075)])
#: Beacons scattered uniformly over the free space besides the clusters.
SCATTERED = 15


def config(quick: bool = False, seed: int = 2009, layouts=None, runs=None) -> ExampleConfig:
    base = ExampleConfig(NAME, quick, seed, runs=1 if quick else 12, samples=200 if quick else 2500,
                         sampler="medial_axis", k=10, step_length=1.0, robot_radius=1.0, max_range=40.0, speed=5.0,
                         methods=("brm", "minmax", "shortest"))
    return dataclasses.replace(base, runs=runs) if runs else base


def build(cfg: ExampleConfig):
    size = 250.0 if cfg.quick else 1000.0
    occupancy = maps.campus_map(size=size, resolution=1.0)
    edge = border_street_centre(size)
    beacons = maps.clustered_beacons(occupancy, np.array(CLUSTERS) * size, per_cluster=2 if cfg.quick else 4,
                                     spread=0.02 * size, seed=cfg.seed)
    scattered = random_free_beacons(occupancy, SCATTERED, seed=cfg.seed)
    # Nothing within 150 m (quick: 40 m) of the goal: the arrival belief must depend on the route.
    scattered = scattered[np.hypot(*(scattered - (0.0, size)).T) > (40.0 if cfg.quick else 150.0) + edge]
    beacons = np.concatenate([beacons, scattered])
    world = make_world(cfg, occupancy, beacons)
    start = nearest_free(world, (size - edge, edge))
    goal = nearest_free(world, (edge, size - edge))
    return world, np.array([*start, np.pi / 2]), goal


def border_street_centre(size: float, block: float = 110.0, street: float = 16.0) -> float:
    """Distance from the map edge to the centre line of the street along the border (m)."""
    offset = 0.5 * (size - int(size // block) * block)
    return 0.5 * (offset + 0.5 * street)


def nearest_free(world, xy) -> np.ndarray:
    """The centre of the free (inflated-obstacle-free) cell nearest ``xy``."""
    free = np.argwhere(~world.inflated)
    centres = world.occupancy_map.cell_to_world(free)
    return centres[int(np.argmin(np.hypot(*(centres - np.asarray(xy, float)).T)))]


WORLD_BUILDERS[NAME] = build


def run(cfg: ExampleConfig, executor, out_dir: str):
    return run_example(cfg, executor, out_dir, "Campus (1 km × 1 km)" if not cfg.quick else "Campus (quick, 250 m)")
