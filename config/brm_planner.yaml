# Parameters of the brm_planner node, also read by the offline tools
# (brm-plan --params, benchmarks). ROS 2 parameter-file layout; the motion.* and
# range.* model is in config/brm_model.yaml, shared by all nodes:
#   ros2 run brm_ros brm_planner --ros-args --params-file config/brm_model.yaml --params-file config/brm_planner.yaml
# Units are in brackets; doc/parameters.md has the full tables (generated from
# brm_ros/parameters, which test/test_parameters.py checks this file against).
# Nested keys become dotted ROS parameter names (roadmap.samples, ...).
brm_planner:
  ros__parameters:
    frame_id: map                 # frame of maps, beacons, poses and plans

    # Roadmap construction (paper Alg. 1)
    roadmap:
      samples: 400                # mean poses sampled in free space
      sampler: medial_axis        # medial_axis (the paper's) | uniform | beacon_biased
      k: 10                       # connect the k nearest neighbours ...
      connection_radius: 0.0      # [m] ... or all within this radius (0 = k nearest only)
      seed: 1                     # same seed, same roadmap
      robot_radius: 0.2           # [m] obstacles are inflated by this
      unknown_is_occupied: true   # unknown cells (-1) count as obstacles
      occupied_min: 65            # [%] a cell at or above this is an obstacle
      step_length: 0.2            # [m] driven between two UWB sweeps (speed / range rate; EKF step along an edge)
      turn_step: 0.4              # [rad] turned in place between two UWB sweeps (turn rate / range rate)
      steering_per_meter: 0.085   # [rad/m] heading corrections (total |turn|) the follower makes per metre driven:
                                  # the prediction charges them turn noise (0 = straight edges exactly)
      nlos_max_walls: 0           # range model: 0 = walls block a beacon (the shipped simulator's); k > 0 = a beacon
                                  # behind <= k walls answers, with (bias² + std²) more variance per wall
      nlos_bias_per_wall: 0.3     # [m]  (as the localizer's nlos_bias_per_wall)
      nlos_std_per_wall: 0.1      # [m]  (as the localizer's nlos_std_per_wall)
      tile_size: 5.0              # [m] sampling tiles (own seed each), so map changes resample locally
      join_components: true       # bridge nodes join roadmap pieces that share free space: every reachable goal
                                  # gets a path

    # Belief search (paper Alg. 2 / 3)
    search:
      method: brm                 # brm | brm-ekf | minmax | shortest | exact | bounded
      measure: trace              # trace | determinant | max_eigenvalue
      measure_block: full         # full (x, y, θ) | position (x, y)
      max_collision_probability: 1.0  # δ in (0, 1]: at every EKF step the k-σ disc, k = sqrt(-2 ln δ), must
                                  # stay clear of inflated obstacles (1 = off)
      length_weight: 0.0          # exact: cost = uncertainty at goal + weight × length [1/m]
      max_uncertainty: 0.0        # exact: bound on the uncertainty at every node (0 = none)
      dominance_tolerance: 1.0e-5 # exact: ε of the PSD dominance test [m², rad²]
      label_budget: 20000         # exact: labels before the best plan so far is returned; bounded: labels
                                  # of the exact search, then a plan that keeps the bound (incomplete) or
                                  # TIMEOUT
      max_edges: 0                # exact: only walks of at most this many edges (0 = no limit)
      max_position_sigma: 0.0     # bounded: the shortest path whose σ = √tr Σxy stays ≤ this at every EKF
                                  # step [m] (0 = unset; bounded requires it)

    # Start covariance when no belief is known: variances [m², m², rad²]
    default_start_covariance: [0.01, 0.01, 0.0025]

    # ---- brm_planner node only (brm-plan reads max_planning_time, ignores the rest) ----
    max_planning_time: 5.0        # [s] attach + search longer than this fails with TIMEOUT (0 = no limit)
    start_tolerance: 0.5          # [m] a ~/plan start this close to the latest belief uses its covariance
    nominal_speed: 0.5            # [m/s] expected arrival stamps of the ~/plan poses
    nominal_turn_rate: 1.0        # [rad/s] turning time in those stamps (0 = turns take no time)
    replan_on_belief: false       # replan the active goal on every new belief ...
    replan_min_interval: 1.0      # [s] ... at most once per this interval (all belief-driven replans)
    replan_gate: 0.0              # replan when the belief mean's squared Mahalanobis distance from the
                                  # plan (χ²(2) under the prediction) exceeds this, e.g. 13.8 (99.9 %); 0 = off
    replan_covariance_ratio: 0.0  # replan when the belief is this many times more uncertain than planned; 0 = off
    replan_period: 0.0            # [s] replan the active goal at least this often; 0 = off
    publish_markers: true         # ~/plan_markers: 1σ and 3σ ellipses
    # World sources loaded at start-up (relative names: relative to this config/ folder).
    # Later /map and /beacons messages replace them (the latest wins).
    map_yaml: ""                  # Nav2 map_server YAML ("" = wait for /map)
    beacons_yaml: ""              # beacons YAML ("" = /beacons, or the beacons parameter)
    # beacons: [8.0, 12.5, 15.0, 12.5]  # fallback [x0, y0, x1, y1, ...] [m]; not set here (a ROS
    #                                   # params file cannot hold an empty list)
    # Input topics (read-only; outputs are ~/plan, ~/plan_covariance, ~/goal_belief, ~/plan_markers)
    map_topic: /map
    beacons_topic: /beacons
    initialpose_topic: /initialpose
    belief_topic: belief
    goal_topic: /goal_pose
    diagnostics_topic: /diagnostics
    # Lifecycle and Nav2 (read-only)
    autostart: true               # configure + activate at start-up (false: a lifecycle manager drives it)
    compute_path_to_pose_action: compute_path_to_pose              # nav2_msgs actions, served when nav2_msgs
    compute_path_through_poses_action: compute_path_through_poses  # is importable; relative to the namespace
