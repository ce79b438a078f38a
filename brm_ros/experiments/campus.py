"""``campus`` (paper Fig. 8): a campus-scale map, about 1 km a side, BRM vs PRM shortest path.

Map: :func:`.maps.campus_map` (1000 m × 1000 m at 1 m): 110 m city blocks
with 16 m streets, one to three buildings per block, some open quads; the
robot must stay outside the buildings. Start bottom-right (960, 40), goal
top-left (40, 960). Beacons: twelve Gaussian clusters (std 20 m, 6 each, on
free cells) forming a chain up the east side and along the north edge, ending
about 120 m short of the goal, plus 15 scattered uniformly over the campus (so the diagonal has a
few). Range 40 m (σ = 0.05 m + 1 % of
the distance), buildings block; 2,500 uniform nodes, 1 m EKF steps (a
coarser step for the larger scale: one set of readings per metre), robot
radius 1 m; each plan is executed ``runs`` times at 5 m/s.
``--quick``: the same recipe on 250 m, 200 nodes, 2 runs.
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
CLUSTERS = ((0.9, 0.1), (0.9, 0.25), (0.9, 0.4), (0.9, 0.55), (0.9, 0.7), (0.9, 0.85), (0.75, 0.9), (0.6, 0.9),
            (0.45, 0.9), (0.3, 0.9), (0.15, 0.9))
#: Beacons scattered uniformly over the free space besides the clusters.
SCATTERED = 15


def config(quick: bool = False, seed: int = 2009, layouts=None, runs=None) -> ExampleConfig:
    base = ExampleConfig(NAME, quick, seed, runs=2 if quick else 20, samples=200 if quick else 2500,
                         sampler="uniform", k=10, step_length=1.0, robot_radius=1.0, max_range=40.0, speed=5.0)
    return dataclasses.replace(base, runs=runs) if runs else base


def build(cfg: ExampleConfig):
    size = 250.0 if cfg.quick else 1000.0
    occupancy = maps.campus_map(size=size, resolution=1.0)
    beacons = maps.clustered_beacons(occupancy, np.array(CLUSTERS) * size, per_cluster=4 if cfg.quick else 6,
                                     spread=0.02 * size, seed=cfg.seed)
    scattered = random_free_beacons(occupancy, SCATTERED, seed=cfg.seed)
    beacons = np.concatenate([beacons, scattered])
    world = make_world(cfg, occupancy, beacons)
    return world, np.array([0.96 * size, 0.04 * size, np.pi / 2]), np.array([0.04 * size, 0.96 * size])


WORLD_BUILDERS[NAME] = build


def run(cfg: ExampleConfig, executor, out_dir: str):
    return run_example(cfg, executor, out_dir, "Campus (1 km × 1 km)" if not cfg.quick else "Campus (quick, 250 m)")
