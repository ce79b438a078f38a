"""The ``brm_planner`` parameters, validated as a whole (ROS-free).

Every parameter is declared in :data:`brm_ros.planning.schema.PLANNER` (the shared
``motion.*`` / ``range.*`` model, ``roadmap.*``, ``search.*`` and the node's
own); :func:`planner_settings_from` checks a complete set against it and
builds the typed :class:`PlannerSettings` the node's core works with.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from brm_ros.parameters.model import control_noise_from, range_model_from
from brm_ros.nodes.schemas import node_schema
from brm_ros.parameters import covariance_from_list
from brm_ros.planning.schema import PLANNER_NODE
from brm_ros.planning.planner import SearchParams
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams

NODE_NAME = "brm_planner"
#: Input topic names (read-only after start-up).
TOPIC_PARAMETERS = tuple(p.name for p in PLANNER_NODE.parameters if p.name.endswith("_topic"))
#: Every ``brm_planner`` parameter with its default (from the schema).
PLANNER_DEFAULTS: dict[str, Any] = node_schema(NODE_NAME).defaults()
#: Parameters fixed at start-up (a change is refused).
READ_ONLY_PARAMETERS = node_schema(NODE_NAME).read_only
#: Parameters that shape the roadmap: a change rebuilds it.
MODEL_PREFIXES = ("motion.", "range.", "roadmap.")
#: Parameters that name a world source: a change loads it.
WORLD_SOURCE_PARAMETERS = ("map_yaml", "beacons_yaml", "beacons")


def model_parameters(params: Mapping[str, Any]) -> dict[str, Any]:
    """The ``motion.*``, ``range.*`` and ``roadmap.*`` entries (what a roadmap depends on)."""
    return {key: value for key, value in params.items() if key.startswith(MODEL_PREFIXES)}


def plain(value: Any) -> Any:
    """Parameter value as plain Python (ROS gives arrays as ``array.array``)."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    try:
        return list(value)
    except TypeError:
        return value


def beacons_from_flat_list(values, key: str = "beacons") -> np.ndarray:
    """``[x0, y0, x1, y1, ...]`` as a ``(B, 2)`` array (``B`` may be 0).

    Raises
    ------
    ValueError
        Odd length, non-numbers or non-finite values.
    """
    parameter = replace(node_schema(NODE_NAME)["beacons"], name=key)
    return np.asarray(parameter.check(values), dtype=float).reshape(-1, 2)


@dataclass(frozen=True)
class PlannerSettings:
    """Validated ``brm_planner`` parameters (units in ``doc/parameters.md``).

    Attributes
    ----------
    frame_id : str
        Frame of maps, beacons, poses and plans.
    search : SearchParams
        Search method, measure and ``max_planning_time``.
    roadmap : RoadmapParams
    default_start_covariance : ndarray, shape (3, 3)
    start_tolerance : float
        [m] a service start this close to the latest belief takes its covariance.
    nominal_speed, nominal_turn_rate : float
        [m/s], [rad/s] for the expected arrival time of each waypoint (turn rate 0: turns are free).
    replan_on_belief : bool
    replan_min_interval : float
        [s] between belief-triggered replans.
    replan_gate : float
        Replan when the belief mean's squared Mahalanobis distance from the
        active plan (χ²(2) under the prediction) exceeds this; 0 = off.
    replan_covariance_ratio : float
        Replan when the belief's variance in some direction exceeds the
        prediction's by this factor; 0 = off.
    replan_period : float
        [s] replan the active goal at least this often; 0 = off.
    publish_markers : bool
    map_yaml, beacons_yaml : str
        Files loaded at start-up ("" = none); relative names are relative to ``config/``.
    beacons : ndarray, shape (B, 2)
        The ``beacons`` parameter (B = 0 when unset).
    topics : dict
        Input topic names.
    """

    frame_id: str
    search: SearchParams
    roadmap: RoadmapParams
    default_start_covariance: np.ndarray
    start_tolerance: float
    nominal_speed: float
    nominal_turn_rate: float
    replan_on_belief: bool
    replan_min_interval: float
    replan_gate: float
    replan_covariance_ratio: float
    replan_period: float
    publish_markers: bool
    map_yaml: str
    beacons_yaml: str
    beacons: np.ndarray
    topics: dict


def planner_parameters(params: Mapping[str, Any]) -> dict[str, Any]:
    """Every ``brm_planner`` parameter, checked one by one: the given values over the defaults.

    Raises
    ------
    ValueError
        Naming the first unknown or bad parameter.
    """
    return node_schema(NODE_NAME).complete({key: plain(value) for key, value in params.items()})


def planner_settings_from(params: Mapping[str, Any]) -> PlannerSettings:
    """Validate a complete parameter set.

    Parameters
    ----------
    params : mapping
        Dotted names to values; missing names take their defaults.

    Returns
    -------
    PlannerSettings

    Raises
    ------
    ValueError
        Naming the first bad parameter (unknown names included).
    """
    p = planner_parameters(params)
    control_noise_from(p)
    range_model_from(p)
    try:
        roadmap = RoadmapParams.from_parameters(p)
    except (TypeError, ValueError) as error:
        raise ValueError(f"roadmap.{error}") from None
    search = SearchParams.from_parameters({**{k: v for k, v in p.items() if k.startswith("search.")},
                                           "max_planning_time": p["max_planning_time"]})
    node_only = {name: p[name] for name in (
        "frame_id", "start_tolerance", "nominal_speed", "nominal_turn_rate", "replan_on_belief",
        "replan_min_interval", "replan_gate", "replan_covariance_ratio", "replan_period", "publish_markers",
        "map_yaml", "beacons_yaml")}
    return PlannerSettings(
        **node_only,
        search=search,
        roadmap=roadmap,
        default_start_covariance=covariance_from_list(p["default_start_covariance"], "default_start_covariance"),
        beacons=np.asarray(p["beacons"], dtype=float).reshape(-1, 2),
        topics={key: p[key] for key in TOPIC_PARAMETERS},
    )


__all__ = ["MODEL_PREFIXES", "NODE_NAME", "PLANNER_DEFAULTS", "PlannerSettings", "READ_ONLY_PARAMETERS",
           "TOPIC_PARAMETERS", "WORLD_SOURCE_PARAMETERS", "beacons_from_flat_list", "model_parameters", "plain",
           "planner_parameters", "planner_settings_from"]
