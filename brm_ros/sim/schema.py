"""The parameter schema of ``brm_sim``: the simulator's own parameters, follower and faults from their dataclasses."""
from __future__ import annotations

from dataclasses import MISSING, fields

from brm_ros.parameters.model import MODEL_SECTIONS, START_POSE, START_VARIANCES
from brm_ros.parameters.spec import (BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, STRING, Parameter, Schema, Section, block,
                                      frame_parameter, topic_parameter)
from brm_ros.sim.controller import FollowerParameters
from brm_ros.sim.faults import FaultParameters

#: How the simulated follower steers (:data:`brm_ros.sim.simulation.STEER_SOURCES`; a test checks).
STEER_SOURCES = ("ground_truth", "odometry", "belief")


def _follower_parameters() -> tuple[Parameter, ...]:
    about = {
        "speed": ("m/s", "forward speed"),
        "max_turn_rate": ("rad/s", "largest turn rate"),
        "waypoint_tolerance": ("m", "a waypoint this close is reached"),
        "heading_tolerance": ("rad", "turn in place while the heading error exceeds this"),
    }
    parameters = []
    for f in fields(FollowerParameters):
        if f.default is MISSING or f.name not in about:
            raise RuntimeError(f"FollowerParameters.{f.name}: no default or no schema entry")
        unit, description = about[f.name]
        parameters.append(Parameter(f.name, DOUBLE, f.default, description, unit, low=0.0, low_open=True))
    return block("controller", *parameters)


#: The ``faults.*`` parameters of ``brm_sim``: (type, unit, bounds, description) by
#: :class:`~brm_ros.sim.faults.FaultParameters` field (whose defaults, all "off", they take).
_FAULTS = {
    "nlos_bias_per_wall": (DOUBLE, "m", {"low": 0.0}, "NLOS: a beacon behind walls answers, long by an "
                           "exponential bias of this mean per wall crossed (0 = off: walls block)"),
    "nlos_std_per_wall": (DOUBLE, "m", {"low": 0.0}, "NLOS: extra Gaussian std per √wall"),
    "nlos_max_walls": (INTEGER, "", {"low": 1}, "NLOS: through more walls than this no reading arrives"),
    "outlier_probability": (DOUBLE, "", {"low": 0.0, "high": 1.0}, "chance that a reading gets a gross error"),
    "outlier_std": (DOUBLE, "m", {"low": 0.0, "low_open": True}, "std of the gross error N(0, σ²)"),
    "dropout_beacon": (INTEGER, "", {"low": -1}, "index of a beacon that stops answering (-1 = none) ..."),
    "dropout_time": (DOUBLE, "s", {"low": 0.0}, "... from this simulated time on"),
    "dropout_rate": (DOUBLE, "1/s", {"low": 0.0}, "every beacon dies at an exponential time of this rate "
                     "(0 = never)"),
    "moved_beacon": (INTEGER, "", {"low": -1}, "index of a beacon moved while /beacons keeps its old "
                     "position (-1 = none) ..."),
    "moved_offset": (DOUBLE_ARRAY, "m", {"lengths": (2,)}, "... by (dx, dy) ..."),
    "moved_time": (DOUBLE, "s", {"low": 0.0}, "... at this simulated time"),
    "odometry_scale_error": (DOUBLE, "", {"low": -1.0, "low_open": True}, "odometry reports (1 + this) × the "
                             "down-range increment"),
    "slip_probability": (DOUBLE, "", {"low": 0.0, "high": 1.0}, "chance per driving period that the wheels "
                         "slip ..."),
    "slip_fraction": (DOUBLE, "", {"low": 0.0, "high": 1.0}, "... losing this share of the step (odometry "
                      "reports all of it)"),
    "wall_contact": (BOOL, "", {}, "the true robot stops at obstacles; the run ends collided"),
    "footprint_radius": (DOUBLE, "m", {"low": 0.0}, "wall contact: the cell under the robot within this of an "
                         "obstacle cell's centre"),
}


def _fault_parameters() -> tuple[Parameter, ...]:
    defaults = FaultParameters()
    parameters = []
    for f in fields(FaultParameters):
        if f.name not in _FAULTS:
            raise RuntimeError(f"FaultParameters.{f.name}: no schema entry")
        kind, unit, bounds, description = _FAULTS[f.name]
        default = getattr(defaults, f.name)
        default = list(default) if kind == DOUBLE_ARRAY else default
        parameters.append(Parameter(f.name, kind, default, description, unit, read_only=True, **bounds))
    if set(_FAULTS) != {f.name for f in fields(FaultParameters)}:
        raise RuntimeError("the faults schema names a field FaultParameters lacks")
    return block("faults", *parameters)


SIM_NODE = Section(
    "brm_sim", "Simulator node (`brm_sim`)",
    "Node-only parameters of the simulator (`config/brm_sim.yaml`). The model sections are the simulated "
    "robot's physics: the same values as the planner's and the localizer's.",
    (
        Parameter("seed", INTEGER, 1, "same seed, same run (initial pose, motion and range noise)", low=0,
                  read_only=True),
        frame_parameter("frame_id", "map", "frame of the map, beacons, plan and ground truth"),
        frame_parameter("odom_frame_id", "odom", "frame of /odom; coincides with map at the start"),
        frame_parameter("base_frame_id", "base_link", "child frame of /odom and /ground_truth"),
        topic_parameter("plan_topic", "/brm_planner/plan", "nav_msgs/Path to follow (reliable, transient local)"),
        topic_parameter("odom_topic", "/odom", "nav_msgs/Odometry output"),
        topic_parameter("ground_truth_topic", "/ground_truth", "nav_msgs/Odometry true pose output"),
        topic_parameter("range_topic", "/uwb/range", "sensor_msgs/Range output, one message per reading"),
        topic_parameter("beacons_topic", "/beacons", "geometry_msgs/PoseArray output (transient local)"),
        topic_parameter("map_topic", "/map", "nav_msgs/OccupancyGrid output (transient local)"),
        topic_parameter("belief_topic", "belief", "belief input, read when steer_on = belief"),
        Parameter("range_frame_prefix", STRING, "uwb_", "range frame_id = prefix + beacon index"),
        Parameter("map_yaml", STRING, "maps/office.yaml", "map (\"\" = open space, no walls, no /map); relative "
                  "to config/", read_only=True),
        Parameter("beacons_yaml", STRING, "maps/office_beacons.yaml", "beacons (\"\" = none); relative to "
                  "config/", read_only=True),
        Parameter("map_unknown_is_occupied", BOOL, True, "unknown cells (-1) block the radio", read_only=True),
        Parameter("map_occupied_min", INTEGER, 65, "a cell at or above this blocks the radio", "%", low=0,
                  read_only=True),
        Parameter("initial_pose", DOUBLE_ARRAY, list(START_POSE), "mean of the true start", "m, m, rad",
                  lengths=(3,), read_only=True),
        Parameter("initial_pose_variance", DOUBLE_ARRAY, list(START_VARIANCES),
                  "variances of the true start (the planner's default start covariance)", "m², m², rad²",
                  lengths=(3,), covariance=True, read_only=True),
        Parameter("control_rate", DOUBLE, 10.0, "control periods per second", "Hz", low=0.0, low_open=True,
                  read_only=True),
        Parameter("odometry_rate", DOUBLE, 10.0, "must divide control_rate (keep it equal for a consistent "
                  "localizer)", "Hz", low=0.0, low_open=True, read_only=True),
        Parameter("range_rate", DOUBLE, 2.5, "UWB sweeps per second, must divide control_rate: speed / "
                  "range_rate = roadmap.step_length", "Hz", low=0.0, low_open=True, read_only=True),
        Parameter("simulated_time", BOOL, True, "stamp with simulated time and publish /clock", read_only=True),
        Parameter("step_mode", BOOL, False, "no timer: the simulation advances only through SimNode.step()",
                  read_only=True),
        Parameter("real_time_factor", DOUBLE, 1.0, "timer mode: simulated seconds per wall second", low=0.0,
                  low_open=True),
        Parameter("steer_on", STRING, "ground_truth", "pose the follower steers on (belief: the latest "
                  "belief_topic, else odometry)", choices=STEER_SOURCES),
        *_follower_parameters(),
        *_fault_parameters(),
    ))

#: Every ``brm_sim`` parameter.
SIM = Schema("brm_sim", (*MODEL_SECTIONS, SIM_NODE), "brm_sim.yaml")
