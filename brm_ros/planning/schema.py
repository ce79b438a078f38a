"""The parameter schema of ``brm_planner``: ``roadmap.*`` (paper Alg. 1), ``search.*`` (Alg. 2 / 3) and its own.

The defaults of ``roadmap.*`` and ``search.*`` are the fields of the planning
dataclasses (:class:`~brm_ros.planning.roadmap.belief_roadmap.RoadmapParams`,
the obstacle fields of :class:`~brm_ros.planning.world.planning_world.PlanningWorld`,
:class:`~brm_ros.planning.search.search_params.SearchParams`), as the model's
are those of the core dataclasses; the choices are the planning modules'
tuples. This module adds unit, bounds and description. The node-only parameters (frames,
topics, replanning) are declared here too: :meth:`BeliefPlanner.from_files
<brm_ros.planning.planner.BeliefPlanner.from_files>` reads and checks the
node's own file, so the whole ``brm_planner`` schema lives with the planner.
"""
from __future__ import annotations

from dataclasses import fields

from brm_ros.parameters.model import MODEL_SECTIONS, START_VARIANCES
from brm_ros.parameters.spec import (BOOL, DOUBLE, DOUBLE_ARRAY, STRING, Parameter, Schema, Section, block,
                                      dataclass_parameters, frame_parameter, topic_parameter)
from brm_ros.planning.roadmap.belief_roadmap import MIN_STEP_LENGTH, MIN_TURN_STEP, RoadmapParams
from brm_ros.planning.roadmap.sampling import SAMPLERS
from brm_ros.planning.search.dispatch import METHODS
from brm_ros.planning.search.measures import BLOCKS, MEASURES
from brm_ros.planning.search.search_params import SearchParams
from brm_ros.planning.world.planning_world import WORLD_PARAMETERS, PlanningWorld

#: Heading corrections of the shipped waypoint follower per metre driven (rad/m): measured on the office
#: plans (brm 0.087, shortest 0.081, minmax 0.089 over 10 runs each; benchmarks/bench_steering.py).
STEERING_PER_METER = 0.085

_ROADMAP = {
    "samples": ("", {"low": 1}, "mean poses sampled in free space"),
    "sampler": ("", {"choices": SAMPLERS}, "where the poses are sampled (medial_axis is the paper's)"),
    "k": ("", {"low": 1}, "connect the k nearest neighbours ..."),
    "connection_radius": ("m", {"low": 0.0}, "... or all within this radius (0 = k nearest only)"),
    "seed": ("", {"low": 0}, "random seed: same seed, same roadmap"),
    "step_length": ("m", {"low": MIN_STEP_LENGTH},
                    "driven between two UWB sweeps (speed / range rate): the EKF step along an edge"),
    "turn_step": ("rad", {"low": MIN_TURN_STEP}, "turned in place between two UWB sweeps (turn rate / range rate)"),
    "tile_size": ("m", {"low": 0.0, "low_open": True},
                  "side of the sampling tiles (own seed each): map changes resample locally"),
    "join_components": ("", {}, "join roadmap pieces that share a free-space region with bridge nodes along grid "
                                "paths, so every goal reachable in the map gets a path"),
}
_OBSTACLES = {
    "robot_radius": ("m", {"low": 0.0}, "obstacles are inflated by this"),
    "unknown_is_occupied": ("", {}, "unknown cells (-1) count as obstacles"),
    "occupied_min": ("%", {"low": 1, "high": 100}, "a cell at or above this is an obstacle"),
    "nlos_max_walls": ("", {"low": 0}, "the planner's range model: 0 = walls block a beacon; k > 0 = a beacon "
                                        "behind 1 … k walls answers with nlos_bias_per_wall² + nlos_std_per_wall² "
                                        "more variance per wall (as the NLOS-aware localizer expects)"),
}
#: Planner parameters that are not dataclass fields: the follower's expected steering (folded into the
#: planner's control noise, planner.planning_noise) and the NLOS law of the through-wall readings (NlosModel).
_PREDICTION = (
    Parameter("steering_per_meter", DOUBLE, STEERING_PER_METER,
              "heading corrections (total |turn|) the path follower is expected to make per metre driven: the "
              "prediction charges them turn noise, turn_per_sqrt_radian² × this per metre (0 = none)", "rad/m",
              low=0.0),
    Parameter("nlos_bias_per_wall", DOUBLE, 0.3, "with nlos_max_walls > 0: mean extra range per wall", "m", low=0.0),
    Parameter("nlos_std_per_wall", DOUBLE, 0.1, "with nlos_max_walls > 0: extra range std per √wall", "m", low=0.0),
)
_SEARCH = {
    "method": ("", {"choices": METHODS}, "search method"),
    "measure": ("", {"choices": MEASURES}, "uncertainty measure of a covariance"),
    "measure_block": ("", {"choices": BLOCKS}, "measure on the full (x, y, θ) or the position (x, y) block"),
    "max_collision_probability": ("", {"low": 0.0, "high": 1.0, "low_open": True},
                                  "δ: at every EKF step the k-σ disc, k = √(-2 ln δ), must stay clear of inflated "
                                  "obstacles (1 = off)"),
    "length_weight": ("1/m", {"low": 0.0}, "exact: cost = uncertainty at goal + weight × length"),
    "max_uncertainty": ("", {"low": 0.0}, "exact: bound on the uncertainty at every node (0 = none)"),
    "dominance_tolerance": ("m², rad²", {"low": 0.0}, "exact: ε of the PSD dominance test"),
    "label_budget": ("", {"low": 1}, "exact: labels before the best plan so far is returned; bounded: labels "
                                     "of the exact search, then a plan that keeps the bound (incomplete) or "
                                     "TIMEOUT"),
    "max_edges": ("", {"low": 0}, "exact: only walks of at most this many edges (0 = no limit)"),
    "max_position_sigma": ("m", {"low": 0.0}, "bounded: the shortest path whose position σ = √tr Σxy stays ≤ this "
                                              "after every EKF step (0 = unset; bounded requires it)"),
}

ROADMAP = Section(
    "roadmap", "Roadmap (`roadmap.*`, brm_planner)",
    "Roadmap construction (paper Alg. 1); a change rebuilds the roadmap in the background.",
    block("roadmap", *dataclass_parameters(RoadmapParams, _ROADMAP),
          *dataclass_parameters(PlanningWorld, _OBSTACLES,
                                exclude=set(field.name for field in fields(PlanningWorld)) - set(WORLD_PARAMETERS)),
          *_PREDICTION))

SEARCH = Section(
    "search", "Belief search (`search.*`, brm_planner)",
    "Search method, uncertainty measure and constraints (paper Alg. 2 / 3); a change applies from the next "
    "request.",
    block("search", *dataclass_parameters(SearchParams, _SEARCH, exclude=("max_planning_time",))))

PLANNER_NODE = Section(
    "brm_planner", "Planner node (`brm_planner`)",
    "Node-only parameters of the planner (`config/brm_planner.yaml`); `brm-plan` reads "
    "`default_start_covariance` and `max_planning_time` too.",
    (
        frame_parameter("frame_id", "map", "frame of maps, beacons, poses and plans"),
        Parameter("default_start_covariance", DOUBLE_ARRAY, list(START_VARIANCES),
                  "start covariance when no belief is known: 3 variances or 9 row-major entries", "m², m², rad²",
                  lengths=(3, 9), covariance=True),
        Parameter("max_planning_time", DOUBLE, SearchParams.max_planning_time, "attach + search longer than this fails with TIMEOUT "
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
