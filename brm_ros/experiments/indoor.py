"""``indoor`` (paper Fig. 7): rooms and corridors about 70 m across, BRM vs PRM shortest path.

Map: :func:`.maps.indoor_map` (70 m × 36 m at 0.1 m): south, central and north
corridors joined by west, middle and east ones, rooms off the central
corridor. Start in the south corridor (12, 2.5), goal in the north corridor
(30, 33.5). Beacons (:data:`.maps.INDOOR_BEACONS`) line the west and
north-west corridors and a few rooms; none covers the middle corridor (the
short way) or the goal's stretch of the north corridor. Project models
(range 12 m, walls block), 500 uniform nodes with k = 20 neighbours (with
k = 10 the corridor nodes' nearest neighbours are mostly behind room walls and
the middle corridor drops out of the roadmap), 0.2 m steps; each plan is
executed ``runs`` times (``--quick``: 2).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from . import maps
from .examples import WORLD_BUILDERS, ExampleConfig, make_world, run_example

NAME = "indoor"
TITLE = "Indoor example, rooms and corridors ~70 m across (paper Fig. 7)"


def config(quick: bool = False, seed: int = 2009, layouts=None, runs=None) -> ExampleConfig:
    base = ExampleConfig(NAME, quick, seed, runs=2 if quick else 40, samples=500,
                         sampler="uniform", k=20, step_length=0.2, robot_radius=0.2, max_range=12.0, speed=1.0)
    return dataclasses.replace(base, runs=runs) if runs else base


def build(cfg: ExampleConfig):
    world = make_world(cfg, maps.indoor_map(0.1), maps.INDOOR_BEACONS)
    return world, np.array(maps.INDOOR_START), np.array(maps.INDOOR_GOAL)


WORLD_BUILDERS[NAME] = build


def run(cfg: ExampleConfig, executor, out_dir: str):
    return run_example(cfg, executor, out_dir, "Indoor (70 m × 36 m)")
