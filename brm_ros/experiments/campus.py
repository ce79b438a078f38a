"""``campus`` (paper Fig. 8): a campus-scale map, about 1 km a side, BRM / min-max BRM vs shortest path.

Map: :func:`.maps.campus_map` (1000 m × 1000 m at 1 m): 110 m city blocks
with 16 m streets, one to three buildings per block, some open quads; the
robot must stay outside the buildings. Start in the bottom-right corner;
goal on the west border street where it meets the interior street nearest
0.55 of the height ((6.5, 554.5) m).

Beacons (redesigned so that the goal belief depends on the route *and* every
prediction stays where an EKF means something):

* **street lights**: one beacon at every street crossing and one half-way
  along every block's side (every 55 m along each street, jitter 3 m), so a
  robot on a street is never more than ~30 m from a light: predicted σ on
  the way stays well under a metre on every route. (A first version with
  lights at the crossings only, 110 m apart, predicted up to 6-10 m on the
  way, and the executed filters were lost on re-acquiring a single light:
  median true goal errors ~100 m for BRM and shortest path.)
* **a dark goal pocket**: no street light within ``GOAL_DARK`` = 100 m of the
  goal, so every route drives its last ~70 m or more without a reading;
* **a gateway**: 3 beacons (spread 3 m) on the west street 60 m *north* of
  the goal, out of range (40 m) of the goal and of the goal's own street
  (buildings block the radio). A route that comes down the west street
  re-localises there 60 m before the goal; one that arrives along the goal's
  street from the east (the shortest path) or up the west street from the
  south does not.

The previous design (a beacon chain along the east and north edges, ~170 m
of dark before the goal on every route, the middle of the campus dark)
predicted σ up to 64 m on the way and 11.4 m at the goal for every route:
far outside the EKF linearisation's range, and the goal belief hardly
depended on the route (plain BRM 130.5037 vs min-max 130.4921 in trace).

Range 40 m (σ = 0.05 m + 1 % of the distance), buildings block; 2,500
medial-axis nodes, 1 m EKF steps (one set of readings per metre), robot
radius 1 m; the objective is the trace of the position block of Σ at the goal
(what the experiment scores); BRM, min-max BRM and the shortest path, each
executed ``runs`` times (12) at 5 m/s.
``--quick``: the same recipe on 400 m (a 3 × 3 block grid, 16 crossings),
300 nodes, 1 run.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from . import maps
from .examples import WORLD_BUILDERS, ExampleConfig, make_world, run_example

NAME = "campus"
TITLE = "Campus-scale example, ~1 km a side (paper Fig. 8)"

#: The goal: the crossing of the west border street with the interior street nearest this height (fraction).
GOAL_HEIGHT = 0.55
#: No street light within this distance of the goal (m): every route drives its last stretch in the dark.
GOAL_DARK = 100.0
#: The gateway: a small cluster on the west street, this far north of the goal (m), its spread (m) and size.
#: It is seen only from the west street's block north of the goal (buildings block the radio), so a route
#: that comes down the west street re-localises 45 m before the goal; one that arrives along the goal's
#: own street or up the west street does not.
GATEWAY_DISTANCE, GATEWAY_SPREAD, GATEWAY_BEACONS = 60.0, 3.0, 3


def config(quick: bool = False, seed: int = 2009, layouts=None, runs=None) -> ExampleConfig:
    base = ExampleConfig(NAME, quick, seed, runs=1 if quick else 12, samples=300 if quick else 2500,
                         sampler="medial_axis", k=10, step_length=1.0, robot_radius=1.0, max_range=40.0, speed=5.0,
                         methods=("brm", "minmax", "shortest"), measure_block="position")
    return dataclasses.replace(base, runs=runs) if runs else base


def street_lines(size: float, block: float = 110.0) -> np.ndarray:
    """Centre lines of the streets (x or y, m): the border streets and those between the blocks.

    Parameters
    ----------
    size : float
        Map side (m).
    block : float
        Block pitch of :func:`.maps.campus_map` (m).

    Returns
    -------
    ndarray, shape (count + 1,)
        Increasing coordinates; the same along x and y (the map is square).
    """
    count = int(size // block)
    offset = 0.5 * (size - count * block)
    lines = offset + block * np.arange(count + 1)
    lines[0], lines[-1] = border_street_centre(size, block), size - border_street_centre(size, block)
    return lines


def build(cfg: ExampleConfig):
    """The campus world, start pose and goal (see the module docstring).

    Parameters
    ----------
    cfg : ExampleConfig
        ``cfg.quick`` selects the 400 m map; ``cfg.seed`` the jitter of the lights and the gateway.

    Returns
    -------
    world : PlanningWorld
        Street lights (outside the dark goal pocket) first, the gateway's beacons last.
    start : ndarray, shape (3,)
        Bottom-right corner, heading north.
    goal : ndarray, shape (2,)
    """
    size = 400.0 if cfg.quick else 1000.0
    occupancy = maps.campus_map(size=size, resolution=1.0)
    lines = street_lines(size)
    bare = make_world(cfg, occupancy, np.zeros((0, 2)))
    start = nearest_free(bare, (lines[-1], lines[0]))
    goal = nearest_free(bare, (lines[0], lines[np.argmin(np.abs(lines[1:-1] - GOAL_HEIGHT * size)) + 1]))
    lights = maps.clustered_beacons(occupancy, street_light_positions(lines), per_cluster=1,
                                    spread=STREET_LIGHT_SPREAD, seed=cfg.seed)
    lights = lights[np.hypot(*(lights - goal).T) > GOAL_DARK]
    gateway = maps.clustered_beacons(occupancy, [goal + (0.0, GATEWAY_DISTANCE)], per_cluster=GATEWAY_BEACONS,
                                     spread=GATEWAY_SPREAD, seed=cfg.seed + 1)
    world = make_world(cfg, occupancy, np.concatenate([lights, gateway]))
    return world, np.array([*start, np.pi / 2]), goal


#: Street lights at every crossing and half-way along every block, placed with this jitter (m).
STREET_LIGHT_SPREAD = 3.0


def street_light_positions(lines: np.ndarray) -> np.ndarray:
    """Nominal street-light positions: every crossing of ``lines`` and the middle of every block's side.

    Parameters
    ----------
    lines : ndarray, shape (L,)
        Street centre lines (:func:`street_lines`).

    Returns
    -------
    ndarray, shape (N, 2)
        Positions (m), before the jitter of :data:`STREET_LIGHT_SPREAD`.
    """
    middles = 0.5 * (lines[:-1] + lines[1:])
    along = np.sort(np.concatenate([lines, middles]))
    return np.array([(x, y) for x in lines for y in along] + [(x, y) for x in middles for y in lines])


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
    return run_example(cfg, executor, out_dir, "Campus (1 km × 1 km)" if not cfg.quick else "Campus (quick, 400 m)")
