"""Simulated UWB ranges (doc/models.md).

A beacon at true distance ``d`` that is *visible* returns one reading::

    r = d + μ_bias(d) + v,   v ~ N(0, σ_bias(d)²)

with the planner's :class:`~brm_ros.core.range_model.RangeModel`. Visible means
what the planner assumes: within ``max_range`` (and not at the beacon itself)
and, when a map is given and ``model.line_of_sight`` is set, no occupied cell
on the straight line between robot and beacon. The cells holding the robot
and the beacon themselves do not block, so a beacon mounted in a wall cell is
seen (``collision.segments_free(..., ignore_endpoint_cells=True)``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from brm_ros.core.range_model import LineOfSight, RangeModel, beacon_distances, visible_beacons
from brm_ros.core.validation import finite_array
from brm_ros.planning.world.collision import segments_free
from brm_ros.planning.world.occupancy_map import OccupancyMap

#: Reported ``max_range`` margin: readings up to the mean reading at
#: ``model.max_range`` plus this many noise standard deviations.
READING_MARGIN_STD = 5.0


@dataclass(frozen=True)
class RangeReadings:
    """The readings of one sensor sweep.

    Attributes
    ----------
    beacon_indices : ndarray, shape (K,), int
        Index (row of the beacon array) of each beacon that answered, ascending.
    ranges : ndarray, shape (K,)
        The biased, noisy readings, metres.
    """

    beacon_indices: np.ndarray
    ranges: np.ndarray

    def __len__(self) -> int:
        return int(self.beacon_indices.shape[0])


def grid_line_of_sight(grid: OccupancyMap, blocked) -> LineOfSight:
    """Pairwise line-of-sight test on a grid, as :func:`visible_beacons` asks it.

    Parameters
    ----------
    grid : OccupancyMap
    blocked : array_like, shape (H, W), bool
        Cells that stop the radio (the raw obstacle mask, not inflated).

    Returns
    -------
    callable
        ``(points (P, 2), beacons (P, 2)) -> (P,) bool``; the endpoint cells
        never block, and a segment leaving the grid is never in sight.
    """
    blocked = np.asarray(blocked, dtype=bool)

    def line_of_sight(points: np.ndarray, beacons: np.ndarray) -> np.ndarray:
        return segments_free(grid, blocked, points, beacons, ignore_endpoint_cells=True)

    return line_of_sight


def sample_ranges(position, beacons, model: RangeModel, rng: np.random.Generator,
                  line_of_sight: Optional[LineOfSight] = None) -> RangeReadings:
    """One reading from every visible beacon.

    Parameters
    ----------
    position : array_like, shape (2,) or (3,)
        True robot position (a heading, if given, is ignored).
    beacons : array_like, shape (B, 2)
        Beacon positions, metres.
    model : RangeModel
    rng : numpy.random.Generator
        One standard normal is drawn per visible beacon, in index order.
    line_of_sight : callable, optional
        From :func:`grid_line_of_sight`; without it walls do not block.

    Returns
    -------
    RangeReadings
    """
    position = finite_array("position", position)
    if position.shape not in ((2,), (3,)):
        raise ValueError(f"position: expected shape (2,) or (3,), got {position.shape}")
    beacons = finite_array("beacons", beacons, trailing_shape=(2,)).reshape(-1, 2)
    if beacons.shape[0] == 0:
        return RangeReadings(np.zeros(0, dtype=np.int64), np.zeros(0))
    visible = visible_beacons(position[:2], beacons, model, line_of_sight)
    indices = np.flatnonzero(visible)
    distance = beacon_distances(position[:2], beacons[indices])
    readings = model.expected_range(distance) + model.noise_std(distance) * rng.standard_normal(indices.shape)
    return RangeReadings(indices.astype(np.int64), readings)


def reading_limits(model: RangeModel) -> tuple[float, float]:
    """Plausible span of readings, for ``sensor_msgs/Range`` ``min_range``/``max_range``.

    Returns
    -------
    min_range : float
        0 m: a time-of-flight range is not negative.
    max_range : float
        ``h(max_range) + READING_MARGIN_STD σ_bias(max_range)``: a reading of a
        beacon at the model's range limit lies below it with overwhelming
        probability (the message says consumers discard readings beyond it).
    """
    limit = model.max_range
    return 0.0, float(model.expected_range(limit) + READING_MARGIN_STD * model.noise_std(limit))
