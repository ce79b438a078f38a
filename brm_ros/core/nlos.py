"""What a UWB reading through walls is expected to be: the NLOS moments per wall.

A reading whose straight line to its beacon crosses ``k`` walls is expected
long by ``k b`` with ``k (b² + s²)`` more variance, ``b`` the mean bias per
wall and ``s`` the extra std per √wall: the first two moments of the
simulator's NLOS law (:mod:`brm_ros.sim.faults`: a Gamma(k, b) delay plus
N(0, k s²)). The NLOS-aware localizer (:mod:`brm_ros.localization.nlos`)
and the planner's through-wall range model
(:class:`brm_ros.planning.world.planning_world.PlanningWorld`, ``roadmap.nlos_max_walls``) use it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NlosModel:
    """Mean and spread of the extra delay of a reading per wall crossed.

    Attributes
    ----------
    bias_per_wall : float
        Mean extra range per wall, m (>= 0).
    std_per_wall : float
        Extra std per √wall beyond the exponential's own, m (>= 0).
    """

    bias_per_wall: float = 0.3
    std_per_wall: float = 0.1

    def __post_init__(self) -> None:
        for name in ("bias_per_wall", "std_per_wall"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")

    def moments(self, walls: int) -> tuple[float, float]:
        """``(extra_bias, extra_variance)`` of a reading through ``walls`` walls (m, m²)."""
        walls = int(walls)
        return walls * self.bias_per_wall, walls * (self.bias_per_wall ** 2 + self.std_per_wall ** 2)

    def extra_variance(self, walls) -> np.ndarray:
        """``k (b² + s²)`` for an array of wall counts ``k`` (m², shape of ``walls``)."""
        return np.asarray(walls, dtype=float) * (self.bias_per_wall ** 2 + self.std_per_wall ** 2)
