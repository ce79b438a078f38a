"""Parameters of the ``brm_sim`` node, validated.

The parameters are declared in :data:`brm_ros.sim.schema.SIM` (name, type,
default, unit, range, description, read-only); the ROS node declares them
from there, and ROS-free use reads the same files through
:func:`brm_ros.nodes.schemas.load_node_parameters` (``config/brm_model.yaml`` for the
shared ``motion.*`` / ``range.*`` model, then ``config/brm_sim.yaml``): the
simulated robot *is* the planner's model.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from brm_ros.parameters.model import control_noise_from, range_model_from
from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.parameters import covariance_from_list
from brm_ros.sim import schema as sim_schema
from brm_ros.sim.schema import SIM_NODE
from brm_ros.resources import config_directory, config_file

from .controller import FollowerParameters
from .faults import FAULT_FIELDS, FaultParameters

NODE_NAME = "brm_sim"

#: Defaults of the node-only ``brm_sim`` parameters (from the schema).
SIM_DEFAULTS: dict[str, Any] = {p.name: p.default for p in SIM_NODE.parameters}


def sim_parameter_defaults() -> dict[str, Any]:
    """All ``brm_sim`` parameter names with their defaults (model ones included)."""
    return sim_schema.SIM.defaults()


@dataclass(frozen=True)
class SimSettings:
    """Validated ``brm_sim`` parameters (units in ``doc/parameters.md``)."""

    seed: int
    frame_id: str
    odom_frame_id: str
    base_frame_id: str
    plan_topic: str
    odom_topic: str
    ground_truth_topic: str
    range_topic: str
    beacons_topic: str
    map_topic: str
    belief_topic: str
    range_frame_prefix: str
    map_yaml: str
    beacons_yaml: str
    map_unknown_is_occupied: bool
    map_occupied_min: int
    initial_pose: np.ndarray
    initial_pose_variance: np.ndarray
    control_rate: float
    odometry_every: int
    range_every: int
    simulated_time: bool
    step_mode: bool
    real_time_factor: float
    steer_on: str
    follower: FollowerParameters
    control_noise: ControlNoise
    range_model: RangeModel
    faults: FaultParameters = FaultParameters()

    @property
    def control_period(self) -> float:
        """Seconds per control period."""
        return 1.0 / self.control_rate


def period_multiple(control_rate: float, rate: float, key: str) -> int:
    """How many control periods one period at ``rate`` spans (an integer >= 1).

    Raises
    ------
    ValueError
        ``rate`` does not divide ``control_rate``, naming ``key``.
    """
    ratio = control_rate / rate
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"{key}: {rate} Hz must divide control_rate {control_rate} Hz "
                         f"(control_rate / {key} must be a whole number >= 1)")
    return int(round(ratio))


def sim_settings_from(params: Mapping[str, Any]) -> SimSettings:
    """Validate ``brm_sim`` parameters; missing ones take their defaults.

    Parameters
    ----------
    params : mapping
        Dotted names to values.

    Returns
    -------
    SimSettings

    Raises
    ------
    ValueError
        Unknown names or bad values, naming the parameter.
    """
    p = sim_schema.SIM.complete(params)
    control_rate = p["control_rate"]
    variance = np.diag(covariance_from_list(p["initial_pose_variance"], "initial_pose_variance")).copy()
    try:
        follower = FollowerParameters(**{name: p[f"controller.{name}"]
                                         for name in ("speed", "max_turn_rate", "waypoint_tolerance",
                                                      "heading_tolerance")})
    except ValueError as error:
        raise ValueError(f"controller.{error}") from None
    try:
        faults = FaultParameters(**{name: p[f"faults.{name}"] for name in FAULT_FIELDS})
    except ValueError as error:
        raise ValueError(f"faults.{error}") from None
    node_only = {name: p[name] for name in (
        "seed", "frame_id", "odom_frame_id", "base_frame_id", "plan_topic", "odom_topic", "ground_truth_topic",
        "range_topic", "beacons_topic", "map_topic", "belief_topic", "range_frame_prefix", "map_yaml",
        "beacons_yaml", "map_unknown_is_occupied", "map_occupied_min", "simulated_time", "step_mode",
        "real_time_factor", "steer_on")}
    return SimSettings(
        **node_only,
        initial_pose=np.asarray(p["initial_pose"], dtype=float),
        initial_pose_variance=variance,
        control_rate=control_rate,
        odometry_every=period_multiple(control_rate, p["odometry_rate"], "odometry_rate"),
        range_every=period_multiple(control_rate, p["range_rate"], "range_rate"),
        follower=follower,
        control_noise=control_noise_from(p),
        range_model=range_model_from(p),
        faults=faults,
    )


def resolve_config_path(path: str) -> Optional[Path]:
    """A file named by a parameter: absolute as given, else relative to the config folder.

    The config folder is that of this install (:func:`brm_ros.resources.config_file`;
    :func:`config_directory` is re-exported here for the callers that import it
    from this module). Returns None for the empty string (no file).
    """
    if not path:
        return None
    candidate = Path(path).expanduser()
    return candidate if candidate.is_absolute() else config_file(candidate)


__all__ = ["NODE_NAME", "SIM_DEFAULTS", "SimSettings", "config_directory", "resolve_config_path",
           "sim_parameter_defaults", "sim_settings_from"]
