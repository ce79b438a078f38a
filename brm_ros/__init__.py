"""brm_ros: belief-space planning with the Belief Roadmap (Prentice & Roy, IJRR 2009) for ROS 2.

The Python front door (no ROS needed)::

    from brm_ros import BeliefPlanner
    planner = BeliefPlanner.from_files("map.yaml", "beacons.yaml", seed=5)
    plan = planner.plan(start=(3.0, 12.0, 0.0), goal=(37.0, 12.0))

The names below are loaded on first use (PEP 562), so that importing one layer
(``brm_ros.core``, ``brm_ros.parameters``) does not load the planner above it.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public name -> the module that defines it.
_FRONT_DOOR = {
    "BeliefPlanner": "brm_ros.planning.planner",
    "FailureCode": "brm_ros.planning.errors",
    "Plan": "brm_ros.planning.search.plan",
    "PlanningError": "brm_ros.planning.errors",
}

if TYPE_CHECKING:                                   # for type checkers and IDEs
    from brm_ros.planning.errors import FailureCode, PlanningError
    from brm_ros.planning.planner import BeliefPlanner
    from brm_ros.planning.search.plan import Plan

__all__ = sorted(_FRONT_DOOR)


def __getattr__(name: str) -> Any:
    try:
        module = _FRONT_DOOR[name]
    except KeyError:
        raise AttributeError(f"module 'brm_ros' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value                         # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_FRONT_DOOR))
