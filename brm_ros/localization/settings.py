"""Parameters of the ``brm_localizer`` node, validated.

The parameters are declared in :data:`brm_ros.localization.schema.LOCALIZER`; the
``motion.*`` and ``range.*`` model is the one of ``config/brm_model.yaml``,
shared with the planner and the simulator, so the belief the localizer
reports is the one the planner predicts.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Optional

import numpy as np

from brm_ros.parameters.model import control_noise_from, range_model_from
from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.localization.beacon_health import DEFAULT_BEACON_TIMEOUT
from brm_ros.localization.nlos import NlosModel
from brm_ros.localization import schema as localizer_schema
from brm_ros.localization.schema import LOCALIZER_NODE
from brm_ros.parameters import covariance_from_list
from brm_ros.localization.schema import SENSOR_RELIABILITIES

NODE_NAME = "brm_localizer"

#: Defaults of the node-only ``brm_localizer`` parameters (from the schema).
LOCALIZER_DEFAULTS: dict[str, Any] = {p.name: p.default for p in LOCALIZER_NODE.parameters}


def localizer_parameter_defaults() -> dict[str, Any]:
    """All ``brm_localizer`` parameter names with their defaults (model ones included)."""
    return localizer_schema.LOCALIZER.defaults()


@dataclass(frozen=True)
class LocalizerSettings:
    """Validated ``brm_localizer`` parameters (units in ``doc/parameters.md``)."""

    frame_id: str
    odom_topic: str
    range_topic: str
    beacons_topic: str
    initialpose_topic: str
    belief_topic: str
    range_frame_prefix: str
    initial_pose: np.ndarray
    initial_covariance: np.ndarray
    gate: float
    skip_stationary: bool
    max_pending: int
    sensor_reliability: str
    control_noise: ControlNoise
    range_model: RangeModel
    nlos_aware: bool = False
    nlos_bias_per_wall: float = NlosModel().bias_per_wall
    nlos_std_per_wall: float = NlosModel().std_per_wall
    map_topic: str = "/map"
    beacon_timeout: float = DEFAULT_BEACON_TIMEOUT
    diagnostics_topic: str = "/diagnostics"

    @property
    def nlos(self) -> Optional[NlosModel]:
        """The NLOS model the filter applies, or None when ``nlos_aware`` is off."""
        return NlosModel(self.nlos_bias_per_wall, self.nlos_std_per_wall) if self.nlos_aware else None


def localizer_settings_from(params: Mapping[str, Any]) -> LocalizerSettings:
    """Validate ``brm_localizer`` parameters; missing ones take their defaults.

    Raises
    ------
    ValueError
        Unknown names or bad values, naming the parameter.
    """
    p = localizer_schema.LOCALIZER.complete(params)
    return LocalizerSettings(
        **{name: p[name] for name in ("frame_id", "odom_topic", "range_topic", "beacons_topic",
                                      "initialpose_topic", "belief_topic", "range_frame_prefix", "gate",
                                      "skip_stationary", "max_pending", "sensor_reliability", "nlos_aware",
                                      "nlos_bias_per_wall", "nlos_std_per_wall", "map_topic", "beacon_timeout",
                                      "diagnostics_topic")},
        initial_pose=np.asarray(p["initial_pose"], dtype=float),
        initial_covariance=covariance_from_list(p["initial_covariance"], "initial_covariance"),
        control_noise=control_noise_from(p),
        range_model=range_model_from(p),
    )


__all__ = ["LOCALIZER_DEFAULTS", "LocalizerSettings", "NODE_NAME", "SENSOR_RELIABILITIES", "covariance_from_list",
           "localizer_parameter_defaults", "localizer_settings_from"]
