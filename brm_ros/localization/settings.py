"""Parameters of the ``brm_localizer`` node (``config/brm_localizer.yaml``), validated.

The ``motion.*`` and ``range.*`` parameters must equal the planner's
(``config/brm_planner.yaml``), so the belief the localizer reports is the one
the planner predicts.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from brm_ros.config import control_noise_from, range_model_from
from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.core.validation import covariance_array

from . import parameter_values as pv
from .ekf_localizer import DEFAULT_GATE
from .fusion import DEFAULT_MAX_PENDING

NODE_NAME = "brm_localizer"
#: Reliability of the odometry and range subscriptions.
SENSOR_RELIABILITIES = ("reliable", "best_effort")

#: Defaults of every ``brm_localizer`` parameter (the shipped YAML repeats them).
LOCALIZER_DEFAULTS: dict[str, Any] = {
    "frame_id": "map",
    "odom_topic": "/odom",
    "range_topic": "/uwb/range",
    "beacons_topic": "/beacons",
    "initialpose_topic": "/initialpose",
    "belief_topic": "belief",
    "range_frame_prefix": "uwb_",
    "initial_pose": [3.0, 12.0, 0.0],
    "initial_covariance": [0.01, 0.01, 0.0025],
    "gate": DEFAULT_GATE,
    "skip_stationary": True,
    "max_pending": DEFAULT_MAX_PENDING,
    "sensor_reliability": "reliable",
}


def localizer_parameter_defaults() -> dict[str, Any]:
    """All ``brm_localizer`` parameter names with their defaults (model ones included)."""
    return {**LOCALIZER_DEFAULTS, **pv.model_defaults()}


@dataclass(frozen=True)
class LocalizerSettings:
    """Validated ``brm_localizer`` parameters (see ``config/brm_localizer.yaml``)."""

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


def covariance_from_list(values, key: str) -> np.ndarray:
    """A (3, 3) covariance from 3 variances (diagonal) or 9 row-major entries.

    Raises
    ------
    ValueError
        Not symmetric positive semi-definite, naming ``key``.
    """
    values = np.asarray(values, dtype=float)
    matrix = np.diag(values) if values.shape == (3,) else values.reshape(3, 3)
    try:
        return covariance_array(key, matrix)
    except ValueError as error:
        raise ValueError(str(error)) from None


def localizer_settings_from(params: Mapping[str, Any]) -> LocalizerSettings:
    """Validate ``brm_localizer`` parameters; missing ones take :data:`LOCALIZER_DEFAULTS`.

    Raises
    ------
    ValueError
        Unknown names or bad values, naming the parameter.
    """
    defaults = localizer_parameter_defaults()
    pv.check_known(params, defaults, NODE_NAME)
    p = {**defaults, **params}
    return LocalizerSettings(
        frame_id=pv.text(p, "frame_id", allow_empty=False),
        odom_topic=pv.text(p, "odom_topic", allow_empty=False),
        range_topic=pv.text(p, "range_topic", allow_empty=False),
        beacons_topic=pv.text(p, "beacons_topic", allow_empty=False),
        initialpose_topic=pv.text(p, "initialpose_topic", allow_empty=False),
        belief_topic=pv.text(p, "belief_topic", allow_empty=False),
        range_frame_prefix=pv.text(p, "range_frame_prefix"),
        initial_pose=pv.vector(p, "initial_pose", (3,)),
        initial_covariance=covariance_from_list(pv.vector(p, "initial_covariance", (3, 9)), "initial_covariance"),
        gate=pv.positive_number(p, "gate"),
        skip_stationary=pv.boolean(p, "skip_stationary"),
        max_pending=pv.integer(p, "max_pending", minimum=1),
        sensor_reliability=pv.text(p, "sensor_reliability", choices=SENSOR_RELIABILITIES),
        control_noise=control_noise_from(p),
        range_model=range_model_from(p),
    )
