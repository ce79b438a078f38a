"""The parameter schema of ``brm_planner``: ``roadmap.*`` (paper Alg. 1), ``search.*`` (Alg. 2 / 3) and its own.

The defaults here are the node's and ``brm-plan``'s; the planning dataclasses
(:class:`~brm_ros.planning.roadmap.belief_roadmap.RoadmapParams`,
:class:`~brm_ros.planning.planner.SearchParams`) must agree, and a test checks
that they do. The choices (samplers, methods, measures) are checked against
the planning modules' tuples the same way. The node-only parameters (frames,
topics, replanning) are declared here too: :meth:`BeliefPlanner.from_files
<brm_ros.planning.planner.BeliefPlanner.from_files>` reads and checks the
node's own file, so the whole ``brm_planner`` schema lives with the planner.
"""
from __future__ import annotations

from brm_ros.parameters.model import MODEL_SECTIONS, START_VARIANCES
from brm_ros.parameters.spec import (BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, STRING, Parameter, Schema, Section, block,
                                      frame_parameter, topic_parameter)

SAMPLERS = ("uniform", "medial_axis", "beacon_biased")
METHODS = ("brm", "brm-ekf", "minmax", "shortest", "exact", "bounded")
MEASURES = ("trace", "determinant", "max_eigenvalue")
MEASURE_BLOCKS = ("full", "position")

ROADMAP = Section(
    "roadmap", "Roadmap (`roadmap.*`, brm_planner)",
    "Roadmap construction (paper Alg. 1); a change rebuilds the roadmap in the background.",
    block(
        "roadmap",
        Parameter("samples", INTEGER, 400, "mean poses sampled in free space", low=1),
        Parameter("sampler", STRING, "medial_axis", "where the poses are sampled (medial_axis is the paper's)",
                  choices=SAMPLERS),
        Parameter("k", INTEGER, 10, "connect the k nearest neighbours ...", low=1),
        Parameter("connection_radius", DOUBLE, 0.0, "... or all within this radius (0 = k nearest only)", "m",
                  low=0.0),
        Parameter("seed", INTEGER, 1, "random seed: same seed, same roadmap", low=0),
        Parameter("robot_radius", DOUBLE, 0.2, "obstacles are inflated by this", "m", low=0.0),
        Parameter("unknown_is_occupied", BOOL, True, "unknown cells (-1) count as obstacles"),
        Parameter("occupied_min", INTEGER, 65, "a cell at or above this is an obstacle", "%", low=1, high=100),
        Parameter("step_length", DOUBLE, 0.2,
                  "driven between two UWB sweeps (speed / range rate): the EKF step along an edge", "m",
                  low=0.01),
        Parameter("turn_step", DOUBLE, 0.4, "turned in place between two UWB sweeps (turn rate / range rate)",
                  "rad", low=0.01),
        Parameter("tile_size", DOUBLE, 5.0, "side of the sampling tiles (own seed each): map changes resample "
                  "locally", "m", low=0.0, low_open=True),
        Parameter("join_components", BOOL, True, "join roadmap pieces that share a free-space region with bridge "
                  "nodes along grid paths, so every goal reachable in the map gets a path"),
    ))

SEARCH = Section(
    "search", "Belief search (`search.*`, brm_planner)",
    "Search method, uncertainty measure and constraints (paper Alg. 2 / 3); a change applies from the next "
    "request.",
    block(
        "search",
        Parameter("method", STRING, "brm", "search method", choices=METHODS),
        Parameter("measure", STRING, "trace", "uncertainty measure of a covariance", choices=MEASURES),
        Parameter("measure_block", STRING, "full", "measure on the full (x, y, θ) or the position (x, y) block",
                  choices=MEASURE_BLOCKS),
        Parameter("max_collision_probability", DOUBLE, 1.0,
                  "δ: at every EKF step the k-σ disc, k = √(-2 ln δ), must stay clear of inflated obstacles "
                  "(1 = off)", low=0.0, high=1.0, low_open=True),
        Parameter("length_weight", DOUBLE, 0.0, "exact: cost = uncertainty at goal + weight × length", "1/m",
                  low=0.0),
        Parameter("max_uncertainty", DOUBLE, 0.0, "exact: bound on the uncertainty at every node (0 = none)",
                  low=0.0),
        Parameter("dominance_tolerance", DOUBLE, 1e-5, "exact: ε of the PSD dominance test", "m², rad²",
                  low=0.0),
        Parameter("label_budget", INTEGER, 20000, "exact: labels before the best plan so far is returned; "
                  "bounded: labels before it gives up (TIMEOUT)", low=1),
        Parameter("max_edges", INTEGER, 0, "exact: only walks of at most this many edges (0 = no limit)", low=0),
        Parameter("max_position_sigma", DOUBLE, 0.0, "bounded: the shortest path whose position σ = √tr Σxy stays "
                  "≤ this after every EKF step (0 = unset; bounded requires it)", "m", low=0.0),
    ))

PLANNER_NODE = Section(
    "brm_planner", "Planner node (`brm_planner`)",
    "Node-only parameters of the planner (`config/brm_planner.yaml`); `brm-plan` reads "
    "`default_start_covariance` and `max_planning_time` too.",
    (
        frame_parameter("frame_id", "map", "frame of maps, beacons, poses and plans"),
        Parameter("default_start_covariance", DOUBLE_ARRAY, list(START_VARIANCES),
                  "start covariance when no belief is known: 3 variances or 9 row-major entries", "m², m², rad²",
                  lengths=(3, 9), covariance=True),
        Parameter("max_planning_time", DOUBLE, 5.0, "attach + search longer than this fails with TIMEOUT "
                  "(0 = no limit)", "s", low=0.0),
        Parameter("start_tolerance", DOUBLE, 0.5, "a ~/plan start this close to the latest belief uses its "
                  "covariance", "m", low=0.0),
        Parameter("nominal_speed", DOUBLE, 0.5, "speed of the expected arrival stamps of the ~/plan poses", "m/s",
                  low=0.0, low_open=True),
        Parameter("nominal_turn_rate", DOUBLE, 1.0, "turning time in those stamps (0 = turns take no time)",
                  "rad/s", low=0.0),
        Parameter("replan_on_belief", BOOL, False, "replan the active goal on every new belief ..."),
        Parameter("replan_min_interval", DOUBLE, 1.0, "... at most once per this interval (all belief-driven "
                  "replans)", "s", low=0.0),
        Parameter("replan_gate", DOUBLE, 0.0, "replan when the belief mean's squared Mahalanobis distance from "
                  "the plan (χ²(2)) exceeds this, e.g. 13.8 (99.9 %); 0 = off", low=0.0),
        Parameter("replan_covariance_ratio", DOUBLE, 0.0, "replan when the belief is this many times more "
                  "uncertain than planned; 0 = off", low=0.0),
        Parameter("replan_period", DOUBLE, 0.0, "replan the active goal at least this often; 0 = off", "s",
                  low=0.0),
        Parameter("publish_markers", BOOL, True, "publish ~/plan_markers (1σ and 3σ ellipses)"),
        Parameter("map_yaml", STRING, "", "Nav2 map_server YAML loaded now and on a change (\"\" = wait for "
                  "the map topic); relative to config/"),
        Parameter("beacons_yaml", STRING, "", "beacons YAML loaded now and on a change (\"\" = the beacons topic "
                  "or the beacons parameter); relative to config/"),
        Parameter("beacons", DOUBLE_ARRAY, [], "fallback beacons [x0, y0, x1, y1, ...] (not in the YAML: a "
                  "params file cannot hold an empty list)", "m", pairs=True, in_file=False),
        topic_parameter("map_topic", "/map", "nav_msgs/OccupancyGrid input"),
        topic_parameter("beacons_topic", "/beacons", "geometry_msgs/PoseArray input, pose i = beacon i"),
        topic_parameter("initialpose_topic", "/initialpose", "geometry_msgs/PoseWithCovarianceStamped start belief"),
        topic_parameter("belief_topic", "belief", "geometry_msgs/PoseWithCovarianceStamped start belief (the localizer's; "
               "with Nav2: amcl_pose). It is the start of a Nav2 goal with use_start false: there is no tf2 "
               "lookup of the robot pose"),
        topic_parameter("goal_topic", "/goal_pose", "geometry_msgs/PoseStamped goal, kept active"),
        topic_parameter("diagnostics_topic", "/diagnostics", "one diagnostic_msgs status per request"),
        Parameter("autostart", BOOL, True, "configure and activate the lifecycle node at start-up (false: "
                  "a lifecycle manager drives it through ~/change_state)", read_only=True),
        Parameter("compute_path_to_pose_action", STRING, "compute_path_to_pose", "nav2_msgs ComputePathToPose "
                  "action served when nav2_msgs is importable (relative: in the node's namespace, as Nav2's "
                  "planner_server)", nonempty=True, read_only=True),
        Parameter("compute_path_through_poses_action", STRING, "compute_path_through_poses", "nav2_msgs "
                  "ComputePathThroughPoses action (Kilted's definition), as above", nonempty=True, read_only=True),
    ))

#: Every ``brm_planner`` parameter.
PLANNER = Schema("brm_planner", (*MODEL_SECTIONS, ROADMAP, SEARCH, PLANNER_NODE), "brm_planner.yaml")
