"""UWB range-beacon measurement model (paper §8.1; doc/models.md).

A beacon ``b`` at ``(x_b, y_b)`` at true distance ``d`` returns::

    r = d + μ_bias(d) + v,   v ~ N(0, σ_bias(d)²)
    μ_bias(d) = bias_slope · d + bias_offset
    σ_bias(d) = std_slope · d + std_offset

so ``h(s) = bias_offset + (1 + bias_slope) d`` and the Jacobian is
``H = (1 + bias_slope) [cos β, sin β, 0]`` with ``β = atan2(y - y_b, x - x_b)``:
a range carries no heading information. ``Q = σ_bias(d)²``. Beacons count only
when visible: within ``max_range`` and, when a line-of-sight test is given, not
hidden behind occupied cells (an extension the paper motivates).

The paper fits these lines to line-of-sight data between 1 and 14 m but prints
them only as a plot; the defaults below are of the same order and are
configuration (``config/brm_planner.yaml``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .validation import finite_array, nonnegative, positive

#: ``line_of_sight(points (P, 2), beacons (P, 2)) -> (P,) bool``, pairwise: is
#: beacon ``p`` in sight from point ``p``. Only pairs within range are asked.
LineOfSight = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: Below this distance (metres) the bearing to a beacon is undefined; such a
#: beacon contributes no information rather than a NaN.
MIN_BEARING_DISTANCE = 1e-9


#: :func:`visible_beacons` finds the pairs in range with a k-d tree from this many (position, beacon)
#: pairs and this many beacons on (the same mask; below, the dense test is quicker).
SPARSE_PAIRS, SPARSE_BEACONS = 200_000, 16


@dataclass(frozen=True)
class RangeModel:
    """Distance-dependent bias and noise of UWB ranges.

    Attributes
    ----------
    bias_slope : float
        μ_m, bias growth per metre of distance (m/m).
    bias_offset : float
        μ_c, bias at zero distance (m).
    std_slope : float
        σ_m, noise std growth per metre (m/m), >= 0.
    std_offset : float
        σ_c, noise std at zero distance (m), > 0 so that Q > 0.
    max_range : float
        Beacons farther than this (m) give no reading.
    line_of_sight : bool
        Whether occupied cells block a beacon (used when a grid is available).
    """

    bias_slope: float = 0.01
    bias_offset: float = 0.05
    std_slope: float = 0.01
    std_offset: float = 0.05
    max_range: float = 12.0
    line_of_sight: bool = True

    def __post_init__(self) -> None:
        finite_array("bias_slope", self.bias_slope)
        finite_array("bias_offset", self.bias_offset)
        if self.bias_slope <= -1.0:
            raise ValueError(f"bias_slope: must be > -1 (range must grow with distance), got {self.bias_slope!r}")
        nonnegative("std_slope", self.std_slope)
        positive("std_offset", self.std_offset)
        positive("max_range", self.max_range)

    def bias_mean(self, distance) -> np.ndarray:
        """μ_bias(d) = bias_slope · d + bias_offset, shape of ``distance``."""
        return self.bias_slope * np.asarray(distance, dtype=float) + self.bias_offset

    def noise_std(self, distance) -> np.ndarray:
        """σ_bias(d) = std_slope · d + std_offset, shape of ``distance``."""
        return self.std_slope * np.asarray(distance, dtype=float) + self.std_offset

    def expected_range(self, distance) -> np.ndarray:
        """h = d + μ_bias(d), the mean reading at true distance ``d``."""
        distance = np.asarray(distance, dtype=float)
        return distance + self.bias_mean(distance)

    def unbiased_distance(self, reading) -> np.ndarray:
        """Invert the mean bias: the distance whose expected reading is ``reading``."""
        return (np.asarray(reading, dtype=float) - self.bias_offset) / (1.0 + self.bias_slope)


def beacon_distances(positions, beacons) -> np.ndarray:
    """Euclidean distances from positions to beacons.

    Parameters
    ----------
    positions : array_like, shape (..., 2) or (..., 3)
        Robot positions (a heading column, if present, is ignored).
    beacons : array_like, shape (B, 2)

    Returns
    -------
    ndarray, shape (..., B)
    """
    positions = finite_array("positions", positions)[..., :2]
    beacons = finite_array("beacons", beacons, trailing_shape=(2,))
    return np.linalg.norm(positions[..., None, :] - beacons, axis=-1)


def visible_beacons(positions, beacons, model: RangeModel,
                    line_of_sight: Optional[LineOfSight] = None) -> np.ndarray:
    """Which beacons give a reading at each position.

    Parameters
    ----------
    positions : array_like, shape (..., 2) or (..., 3)
    beacons : array_like, shape (B, 2)
    model : RangeModel
    line_of_sight : callable, optional
        Pairwise ``(points (P, 2), beacons (P, 2)) -> (P,) bool``, asked only
        for pairs within range; applied only when ``model.line_of_sight`` is true.

    Returns
    -------
    ndarray, shape (..., B), bool
        Within ``max_range`` (and in line of sight) and not at the beacon itself.
    """
    positions = finite_array("positions", positions)[..., :2]
    beacons = finite_array("beacons", beacons, trailing_shape=(2,))
    flat = positions.reshape(-1, 2)
    if len(flat) * beacons.shape[0] >= SPARSE_PAIRS and beacons.shape[0] >= SPARSE_BEACONS:
        point_index, beacon_index = _pairs_within_range(flat, beacons, model.max_range)
        visible = np.zeros((len(flat), beacons.shape[0]), dtype=bool)
        visible[point_index, beacon_index] = True
        visible = visible.reshape(positions.shape[:-1] + (beacons.shape[0],))
    else:
        offset = positions[..., None, :] - beacons
        squared = offset[..., 0] ** 2 + offset[..., 1] ** 2
        visible = (squared <= model.max_range ** 2) & (squared > MIN_BEARING_DISTANCE ** 2)
        point_index = beacon_index = None
    if line_of_sight is not None and model.line_of_sight and visible.any():
        if point_index is None:
            point_index, beacon_index = np.nonzero(visible.reshape(-1, beacons.shape[0]))
        sight = np.asarray(line_of_sight(flat[point_index], beacons[beacon_index]), dtype=bool)
        visible = visible.copy()
        visible.reshape(-1, beacons.shape[0])[point_index[~sight], beacon_index[~sight]] = False
    return visible


def _pairs_within_range(flat: np.ndarray, beacons: np.ndarray, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """(point, beacon) index pairs of :func:`visible_beacons`' range test, row-major order, by a k-d tree.

    The tree's radius is a little over ``max_range``, so it finds a superset
    of the pairs in range; each found pair is then decided by the same
    squared-distance expression as the dense test, so the mask is the same
    bits. On a site with hundreds of beacons of 12 m range each point is near
    a few: this skips the (positions × beacons) arithmetic.

    Parameters
    ----------
    flat : ndarray, shape (P, 2)
    beacons : ndarray, shape (B, 2)
    max_range : float
    """
    from scipy.spatial import cKDTree

    flat = np.ascontiguousarray(flat, dtype=float)
    radius = max_range * (1.0 + 1e-9) + 1e-9
    near = cKDTree(flat).sparse_distance_matrix(cKDTree(beacons), radius, output_type="ndarray")
    point, beacon = near["i"].astype(np.int64), near["j"].astype(np.int64)
    offset_x = flat[point, 0] - beacons[beacon, 0]
    offset_y = flat[point, 1] - beacons[beacon, 1]
    squared = offset_x ** 2 + offset_y ** 2
    keep = (squared <= max_range ** 2) & (squared > MIN_BEARING_DISTANCE ** 2)
    point, beacon = point[keep], beacon[keep]
    order = np.lexsort((beacon, point))
    return point[order], beacon[order]


def range_jacobians(states, beacons, model: RangeModel) -> tuple[np.ndarray, np.ndarray]:
    """Measurement Jacobians and variances for every (state, beacon) pair.

    Parameters
    ----------
    states : array_like, shape (..., 3)
    beacons : array_like, shape (B, 2)
    model : RangeModel

    Returns
    -------
    H : ndarray, shape (..., B, 3)
        ``(1 + bias_slope) [cos β, sin β, 0]``; zero where the distance is below
        :data:`MIN_BEARING_DISTANCE`.
    Q : ndarray, shape (..., B)
        ``σ_bias(d)²``.
    """
    states = finite_array("states", states, trailing_shape=(3,))
    beacons = finite_array("beacons", beacons, trailing_shape=(2,))
    offset = states[..., None, :2] - beacons
    distance = np.linalg.norm(offset, axis=-1)
    safe = np.where(distance > MIN_BEARING_DISTANCE, distance, np.inf)
    H = np.zeros(offset.shape[:-1] + (3,))
    H[..., :2] = (1.0 + model.bias_slope) * offset / safe[..., None]
    return H, model.noise_std(distance) ** 2


def measurement_information(states, beacons, model: RangeModel, visible=None) -> np.ndarray:
    """Information added by one reading of every visible beacon: M = Σ Hᵢᵀ Qᵢ⁻¹ Hᵢ.

    Parameters
    ----------
    states : array_like, shape (..., 3)
    beacons : array_like, shape (B, 2)
    model : RangeModel
    visible : array_like of bool, shape (..., B), optional
        Mask from :func:`visible_beacons`; by default all beacons within
        ``max_range`` (no line-of-sight test).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Symmetric PSD; the heading row and column are zero.
    """
    states = finite_array("states", states, trailing_shape=(3,))
    beacons = finite_array("beacons", beacons, trailing_shape=(2,))
    if visible is None:
        visible = visible_beacons(states, beacons, model)
    visible = np.broadcast_to(np.asarray(visible, dtype=bool), states.shape[:-1] + (beacons.shape[0],))
    if beacons.shape[0] == 0:
        return np.zeros(states.shape[:-1] + (3, 3))
    # Sum over the visible (state, beacon) pairs only: usually a few of B.
    flat_states = states.reshape(-1, 3)
    state_index, beacon_index = np.nonzero(visible.reshape(-1, beacons.shape[0]))
    offset = flat_states[state_index, :2] - beacons[beacon_index]
    distance = np.hypot(offset[:, 0], offset[:, 1])
    bearing_defined = distance > MIN_BEARING_DISTANCE
    state_index, offset, distance = state_index[bearing_defined], offset[bearing_defined], distance[bearing_defined]
    # (1 + μ_m)² u uᵀ / σ(d)², u = offset / d.
    weight = (1.0 + model.bias_slope) ** 2 / (model.noise_std(distance) ** 2 * distance ** 2)
    count = flat_states.shape[0]
    information = np.zeros((count, 3, 3))
    xx = np.bincount(state_index, weight * offset[:, 0] ** 2, minlength=count)
    xy = np.bincount(state_index, weight * offset[:, 0] * offset[:, 1], minlength=count)
    yy = np.bincount(state_index, weight * offset[:, 1] ** 2, minlength=count)
    information[:, 0, 0], information[:, 0, 1], information[:, 1, 0], information[:, 1, 1] = xx, xy, xy, yy
    return information.reshape(states.shape[:-1] + (3, 3))
