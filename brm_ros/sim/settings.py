"""Parameters of the ``brm_sim`` node (``config/brm_sim.yaml``), validated.

The same dotted names serve the ROS node (declared with these defaults and
overridden by ``--params-file``) and ROS-free use through
:func:`brm_ros.config.load_parameters` (``node_name="brm_sim"``). The
``motion.*`` and ``range.*`` parameters must equal the planner's
(``config/brm_planner.yaml``): the simulated robot *is* the planner's model.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from brm_ros.config import control_noise_from, range_model_from
from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.localization import parameter_values as pv
from brm_ros.resources import config_directory, config_file

from .controller import FollowerParameters
from .simulation import STEER_SOURCES

NODE_NAME = "brm_sim"

#: Defaults of every ``brm_sim`` parameter (the shipped YAML repeats them).
SIM_DEFAULTS: dict[str, Any] = {
    "seed": 1,
    "frame_id": "map",
    "odom_frame_id": "odom",
    "base_frame_id": "base_link",
    "plan_topic": "/brm_planner/plan",
    "odom_topic": "/odom",
    "ground_truth_topic": "/ground_truth",
    "range_topic": "/uwb/range",
    "beacons_topic": "/beacons",
    "map_topic": "/map",
    "belief_topic": "belief",
    "range_frame_prefix": "uwb_",
    "map_yaml": "maps/office.yaml",
    "beacons_yaml": "maps/office_beacons.yaml",
    "map_unknown_is_occupied": True,
    "map_occupied_min": 65,
    "initial_pose": [3.0, 12.0, 0.0],
    "initial_pose_variance": [0.01, 0.01, 0.0025],
    "control_rate": 10.0,
    "odometry_rate": 10.0,
    "range_rate": 2.5,
    "simulated_time": True,
    "step_mode": False,
    "real_time_factor": 1.0,
    "steer_on": "ground_truth",
    "controller.speed": 0.5,
    "controller.max_turn_rate": 1.0,
    "controller.waypoint_tolerance": 0.1,
    "controller.heading_tolerance": 0.05,
}


def sim_parameter_defaults() -> dict[str, Any]:
    """All ``brm_sim`` parameter names with their defaults (model ones included)."""
    return {**SIM_DEFAULTS, **pv.model_defaults()}


@dataclass(frozen=True)
class SimSettings:
    """Validated ``brm_sim`` parameters (see ``config/brm_sim.yaml`` for units)."""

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

    @property
    def control_period(self) -> float:
        """Seconds per control period."""
        return 1.0 / self.control_rate


def sim_settings_from(params: Mapping[str, Any]) -> SimSettings:
    """Validate ``brm_sim`` parameters; missing ones take :data:`SIM_DEFAULTS`.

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
    defaults = sim_parameter_defaults()
    pv.check_known(params, defaults, NODE_NAME)
    p = {**defaults, **params}
    control_rate = pv.positive_number(p, "control_rate")
    variance = pv.vector(p, "initial_pose_variance", (3,))
    if np.any(variance < 0):
        raise ValueError(f"initial_pose_variance: variances must be >= 0, got {variance.tolist()}")
    try:
        follower = FollowerParameters(**{name: pv.number(p, f"controller.{name}")
                                         for name in ("speed", "max_turn_rate", "waypoint_tolerance",
                                                      "heading_tolerance")})
    except ValueError as error:
        raise ValueError(f"controller.{error}") from None
    return SimSettings(
        seed=pv.integer(p, "seed", minimum=0),
        frame_id=pv.text(p, "frame_id", allow_empty=False),
        odom_frame_id=pv.text(p, "odom_frame_id", allow_empty=False),
        base_frame_id=pv.text(p, "base_frame_id", allow_empty=False),
        plan_topic=pv.text(p, "plan_topic", allow_empty=False),
        odom_topic=pv.text(p, "odom_topic", allow_empty=False),
        ground_truth_topic=pv.text(p, "ground_truth_topic", allow_empty=False),
        range_topic=pv.text(p, "range_topic", allow_empty=False),
        beacons_topic=pv.text(p, "beacons_topic", allow_empty=False),
        map_topic=pv.text(p, "map_topic", allow_empty=False),
        belief_topic=pv.text(p, "belief_topic", allow_empty=False),
        range_frame_prefix=pv.text(p, "range_frame_prefix"),
        map_yaml=pv.text(p, "map_yaml"),
        beacons_yaml=pv.text(p, "beacons_yaml"),
        map_unknown_is_occupied=pv.boolean(p, "map_unknown_is_occupied"),
        map_occupied_min=pv.integer(p, "map_occupied_min", minimum=0),
        initial_pose=pv.vector(p, "initial_pose", (3,)),
        initial_pose_variance=variance,
        control_rate=control_rate,
        odometry_every=pv.period_multiple(control_rate, pv.positive_number(p, "odometry_rate"), "odometry_rate"),
        range_every=pv.period_multiple(control_rate, pv.positive_number(p, "range_rate"), "range_rate"),
        simulated_time=pv.boolean(p, "simulated_time"),
        step_mode=pv.boolean(p, "step_mode"),
        real_time_factor=pv.positive_number(p, "real_time_factor"),
        steer_on=pv.text(p, "steer_on", choices=STEER_SOURCES),
        follower=follower,
        control_noise=control_noise_from(p),
        range_model=range_model_from(p),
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
