"""The parameter schema of ``brm_localizer``: the EKF localizer's own parameters."""
from __future__ import annotations

from brm_ros.localization.beacon_health import DEFAULT_BEACON_TIMEOUT
from brm_ros.localization.ekf_localizer import DEFAULT_GATE
from brm_ros.localization.fusion import DEFAULT_MAX_PENDING
from brm_ros.localization.nlos import NlosModel
from brm_ros.parameters.model import MODEL_SECTIONS, START_POSE, START_VARIANCES
from brm_ros.parameters.spec import (BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, STRING, Parameter, Schema, Section,
                                      frame_parameter, topic_parameter)

#: Reliability of the localizer's odometry and range subscriptions.
SENSOR_RELIABILITIES = ("reliable", "best_effort")

LOCALIZER_NODE = Section(
    "brm_localizer", "Localizer node (`brm_localizer`)",
    "Node-only parameters of the EKF localizer (`config/brm_localizer.yaml`).",
    (
        frame_parameter("frame_id", "map", "frame of the belief, /beacons and /initialpose"),
        topic_parameter("odom_topic", "/odom", "nav_msgs/Odometry input; only pose increments are used"),
        topic_parameter("range_topic", "/uwb/range", "sensor_msgs/Range input, frame_id = prefix + beacon index"),
        topic_parameter("beacons_topic", "/beacons", "geometry_msgs/PoseArray input, pose i = beacon i (transient local)"),
        topic_parameter("initialpose_topic", "/initialpose", "geometry_msgs/PoseWithCovarianceStamped input: resets "
               "the belief"),
        topic_parameter("belief_topic", "belief", "geometry_msgs/PoseWithCovarianceStamped output, after each update"),
        Parameter("range_frame_prefix", STRING, "uwb_", "range frame_id = prefix + beacon index"),
        Parameter("sensor_reliability", STRING, "reliable", "QoS reliability of the /odom and range "
                  "subscriptions", choices=SENSOR_RELIABILITIES, read_only=True),
        Parameter("initial_pose", DOUBLE_ARRAY, list(START_POSE), "initial belief mean (later: /initialpose)",
                  "m, m, rad", lengths=(3,), read_only=True),
        Parameter("initial_covariance", DOUBLE_ARRAY, list(START_VARIANCES),
                  "initial belief covariance: 3 variances or 9 row-major entries", "m², m², rad²",
                  lengths=(3, 9), covariance=True, read_only=True),
        Parameter("gate", DOUBLE, DEFAULT_GATE, "reject a reading whose ν²/S exceeds this (χ² 1 dof; 9 = 3σ)",
                  low=0.0, low_open=True),
        Parameter("skip_stationary", BOOL, True, "no prediction for a zero odometry increment"),
        Parameter("max_pending", INTEGER, DEFAULT_MAX_PENDING, "readings waiting for odometry beyond this are "
                  "dropped", low=1),
        Parameter("nlos_aware", BOOL, False, "a reading whose line from the belief mean to its beacon crosses "
                  "walls of map_topic expects the NLOS bias and variance below"),
        Parameter("nlos_bias_per_wall", DOUBLE, NlosModel().bias_per_wall, "NLOS-aware: expected extra range "
                  "per wall crossed", "m", low=0.0),
        Parameter("nlos_std_per_wall", DOUBLE, NlosModel().std_per_wall, "NLOS-aware: extra std per √wall "
                  "(the variance adds bias² + std² per wall)", "m", low=0.0),
        topic_parameter("map_topic", "/map", "nav_msgs/OccupancyGrid input (transient local), for nlos_aware and "
               "the beacon diagnostics"),
        Parameter("beacon_timeout", DOUBLE, DEFAULT_BEACON_TIMEOUT, "a beacon in range (and, with a map, in "
                  "sight) of the belief but not heard this long is reported silent on diagnostics_topic", "s",
                  low=0.0, low_open=True),
        topic_parameter("diagnostics_topic", "/diagnostics", "diagnostic_msgs/DiagnosticArray output: beacon health, "
               "once per second of odometry time"),
    ))

#: Every ``brm_localizer`` parameter.
LOCALIZER = Schema("brm_localizer", (*MODEL_SECTIONS, LOCALIZER_NODE), "brm_localizer.yaml")
