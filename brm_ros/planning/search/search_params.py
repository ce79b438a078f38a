"""The search's settings (``search.*``): which method, which measure, which constraints.

:class:`SearchParams` owns the defaults; :mod:`brm_ros.planning.schema`
declares the ROS parameters from its fields.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np

from brm_ros.planning.search.dispatch import METHODS
from brm_ros.planning.search.measures import make_measure


@dataclass(frozen=True)
class SearchParams:
    """``search.*`` parameters: which search, which uncertainty measure, which constraints.

    Attributes
    ----------
    method : str
        ``brm``, ``brm-ekf``, ``minmax``, ``shortest``, ``exact`` or ``bounded``.
    measure, measure_block : str
        See :func:`brm_ros.planning.search.measures.make_measure`.
    max_planning_time : float
        Seconds (0 = no limit).
    max_collision_probability : float
        δ in (0, 1]: every EKF step's collision probability bound (1 = off).
    length_weight : float
        ``exact``: cost = measure at the goal + weight × length [1/m].
    max_uncertainty : float
        ``exact``: bound on the measure at every node (0 = none).
    dominance_tolerance : float
        ``exact``: ε of the PSD dominance test.
    label_budget : int
        ``exact``: labels before the best plan so far is returned;
        ``bounded``: labels of the exact search, then a plan that keeps the
        bound (incomplete) or TIMEOUT.
    max_edges : int
        ``exact``: only walks of at most this many edges (0 = no limit).
    max_position_sigma : float
        ``bounded``: the largest position σ = √tr Σxy [m] after any EKF step
        (0 = unset; ``bounded`` requires it).
    """

    method: str = "brm"
    measure: str = "trace"
    measure_block: str = "full"
    max_planning_time: float = 5.0
    max_collision_probability: float = 1.0
    length_weight: float = 0.0
    max_uncertainty: float = 0.0
    dominance_tolerance: float = 1e-5
    label_budget: int = 20_000
    max_edges: int = 0
    max_position_sigma: float = 0.0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"search.method: unknown method {self.method!r} (choose from {', '.join(METHODS)})")
        make_measure(self.measure, self.measure_block)
        if not np.isfinite(self.max_planning_time) or self.max_planning_time < 0:
            raise ValueError(f"search.max_planning_time: must be >= 0 s, got {self.max_planning_time!r}")
        if not 0.0 < float(self.max_collision_probability) <= 1.0:
            raise ValueError("search.max_collision_probability: must be in (0, 1], got "
                             f"{self.max_collision_probability!r}")
        for name in ("length_weight", "max_uncertainty", "dominance_tolerance", "max_position_sigma"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"search.{name}: must be a finite number >= 0, got {getattr(self, name)!r}")
        if int(self.label_budget) != self.label_budget or self.label_budget < 1:
            raise ValueError(f"search.label_budget: must be a positive integer, got {self.label_budget!r}")
        if int(self.max_edges) != self.max_edges or self.max_edges < 0:
            raise ValueError(f"search.max_edges: must be an integer >= 0 (0 = no limit), got {self.max_edges!r}")

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> "SearchParams":
        values = {key[len("search."):]: value for key, value in params.items() if key.startswith("search.")}
        if "max_planning_time" in params:
            values["max_planning_time"] = float(params["max_planning_time"])
        unknown = set(values) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"search.{sorted(unknown)[0]}: unknown parameter")
        return cls(**values)

    def plan_options(self) -> dict:
        """Keyword arguments of :func:`plan_query` for the constraints and the exact search."""
        return {"max_collision_probability": float(self.max_collision_probability),
                "length_weight": float(self.length_weight),
                "max_uncertainty": float(self.max_uncertainty) or None,
                "dominance_tolerance": float(self.dominance_tolerance),
                "label_budget": int(self.label_budget),
                "max_edges": int(self.max_edges) or None,
                "max_position_sigma": float(self.max_position_sigma) or None}


__all__ = ["SearchParams"]
