"""The planner's model of the world: the occupancy map, beacons, collision checks and their grids.

Public names
------------
:class:`OccupancyMap`, :func:`load_map_yaml`, :class:`MapError`
    The map (``nav_msgs/OccupancyGrid`` semantics) and its loader (:mod:`.occupancy_map`).
:func:`load_beacons_yaml`, :class:`BeaconFileError`
    Beacon positions from a YAML file (:mod:`.beacons`).
:class:`PlanningWorld`
    Map + inflation + beacons + models: what the roadmap is built on (:mod:`.planning_world`).

:mod:`.collision` (exact swept-footprint checks, with compiled kernels) and :mod:`.geometry2d` are used by
the roadmap and the simulator.
"""
from brm_ros.planning.world.beacons import BeaconFileError, load_beacons_yaml
from brm_ros.planning.world.occupancy_map import MapError, OccupancyMap, load_map_yaml
from brm_ros.planning.world.planning_world import PlanningWorld

__all__ = ["BeaconFileError", "MapError", "OccupancyMap", "PlanningWorld", "load_beacons_yaml", "load_map_yaml"]
