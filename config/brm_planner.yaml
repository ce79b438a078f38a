# Parameters of the brm_planner node, also read by the offline tools
# (brm-plan --params, benchmarks). ROS 2 parameter-file layout:
#   ros2 run brm_ros brm_planner --ros-args --params-file config/brm_planner.yaml
# Units are in brackets. Nested keys become dotted ROS parameter names
# (motion.down_floor, range.max_range, ...).
brm_planner:
  ros__parameters:
    frame_id: map                 # frame of maps, beacons, poses and plans

    # Control-noise law W(u) = diag(σ_D², σ_C², σ_T²), per EKF step, with
    # ρ = distance travelled in the step [m] and |T| the turn [rad]:
    #   σ_D = down_floor  + down_per_meter  ρ
    #   σ_C = cross_floor + cross_per_meter ρ
    #   σ_T = turn_floor  + turn_per_meter  ρ + turn_per_radian |T|
    motion:
      down_floor: 0.002           # [m]
      down_per_meter: 0.05        # [m/m]   5 % of distance (1σ)
      cross_floor: 0.002          # [m]
      cross_per_meter: 0.02       # [m/m]
      turn_floor: 0.001           # [rad]
      turn_per_meter: 0.02        # [rad/m] heading drift while driving
      turn_per_radian: 0.01       # [rad/rad] 1 % of each turn

    # UWB ranges: r = d + (bias_slope d + bias_offset) + N(0, (std_slope d + std_offset)²)
    # Linear fits as in the paper's line-of-sight data (1-14 m).
    range:
      bias_slope: 0.01            # [m/m]
      bias_offset: 0.05           # [m]
      std_slope: 0.01             # [m/m]
      std_offset: 0.05            # [m]  (> 0)
      max_range: 12.0             # [m]  no reading beyond
      line_of_sight: true         # occupied cells block a beacon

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
      step_length: 0.2            # [m] EKF step along an edge
      turn_charge: 3.141592653589793  # [rad] turn charged at every node (worst case, keeps transfers per edge)

    # Belief search (paper Alg. 2 / 3)
    search:
      method: brm                 # brm | brm-ekf | minmax | shortest
      measure: trace              # trace | determinant | max_eigenvalue
      measure_block: full         # full (x, y, θ) | position (x, y)

    # Start covariance when no belief is known: variances [m², m², rad²]
    default_start_covariance: [0.01, 0.01, 0.0025]
