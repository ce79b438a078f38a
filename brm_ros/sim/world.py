"""The simulated world (map and beacons) and a :class:`Simulation` built from settings."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Optional

import numpy as np

from brm_ros.planning.world.beacons import load_beacons_yaml
from brm_ros.planning.world.occupancy_map import OccupancyMap, load_map_yaml

from brm_ros.core.walls import grid_wall_count

from .contact import footprint_contact
from .faults import fault_generator
from .settings import SimSettings, resolve_config_path
from .simulation import Simulation, sample_initial_pose, seeded_generators
from .uwb import grid_line_of_sight


@dataclass(frozen=True)
class SimulatedWorld:
    """Map and beacons of a simulation.

    Attributes
    ----------
    grid : OccupancyMap or None
        The map (frame set to the simulation's ``frame_id``); None: open space.
    blocked : ndarray, shape (H, W), bool, or None
        Cells that stop the radio (raw obstacle mask of ``grid``).
    beacon_ids : list of int
        Ids from the beacon file (topics use the list index instead).
    beacons : ndarray, shape (B, 2)
        Beacon positions, metres, map frame.
    """

    grid: Optional[OccupancyMap]
    blocked: Optional[np.ndarray]
    beacon_ids: list
    beacons: np.ndarray


def load_world(settings: SimSettings) -> SimulatedWorld:
    """Read the map and beacon files named by the settings.

    Raises
    ------
    ValueError
        Unreadable or malformed files (the message names the file).
    """
    grid = blocked = None
    map_path = resolve_config_path(settings.map_yaml)
    if map_path is not None:
        grid = dataclasses.replace(load_map_yaml(map_path), frame_id=settings.frame_id)
        blocked = grid.obstacle_mask(settings.map_unknown_is_occupied, settings.map_occupied_min)
    ids, beacons = [], np.zeros((0, 2))
    beacons_path = resolve_config_path(settings.beacons_yaml)
    if beacons_path is not None:
        ids, beacons = load_beacons_yaml(beacons_path)
    return SimulatedWorld(grid, blocked, list(ids), np.asarray(beacons, dtype=float).reshape(-1, 2))


def build_simulation(settings: SimSettings, world: SimulatedWorld) -> Simulation:
    """A seeded :class:`Simulation`: true start drawn from ``N(initial_pose, diag(initial_pose_variance))``.

    Active faults get the seed's fault stream, and with a map the wall
    counter (NLOS) and the footprint contact test (wall contact) on its raw
    obstacle mask.
    """
    initial_rng, motion_rng, range_rng = seeded_generators(settings.seed)
    start = sample_initial_pose(settings.initial_pose, settings.initial_pose_variance, initial_rng)
    line_of_sight = None if world.grid is None else grid_line_of_sight(world.grid, world.blocked)
    faults = settings.faults
    fault_kwargs = {}
    if faults.active:
        fault_kwargs = {"faults": faults, "fault_rng": fault_generator(settings.seed)}
        if world.grid is not None:
            fault_kwargs["wall_count"] = grid_wall_count(world.grid, world.blocked)
            fault_kwargs["touches"] = footprint_contact(world.grid, world.blocked, faults.footprint_radius)
    return Simulation(
        initial_pose=start,
        control_noise=settings.control_noise,
        range_model=settings.range_model,
        beacons=world.beacons,
        follower=settings.follower,
        control_period=settings.control_period,
        motion_rng=motion_rng,
        range_rng=range_rng,
        odometry_every=settings.odometry_every,
        range_every=settings.range_every,
        line_of_sight=line_of_sight,
        steer_on=settings.steer_on,
        **fault_kwargs,
    )
