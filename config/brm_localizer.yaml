# Parameters of the brm_localizer node: EKF over (x, y, θ) from /odom
# increments and UWB ranges. ROS 2 parameter-file layout:
#   ros2 run brm_ros brm_localizer --ros-args --params-file config/brm_localizer.yaml
brm_localizer:
  ros__parameters:
    frame_id: map                 # frame of the belief, /beacons and /initialpose

    # Topics
    odom_topic: /odom             # nav_msgs/Odometry; only pose increments are used
    range_topic: /uwb/range       # sensor_msgs/Range, header.frame_id = <range_frame_prefix><beacon index>
    beacons_topic: /beacons       # geometry_msgs/PoseArray, pose i = beacon i (transient local)
    initialpose_topic: /initialpose  # geometry_msgs/PoseWithCovarianceStamped resets the belief
    belief_topic: belief          # geometry_msgs/PoseWithCovarianceStamped, after each update
    range_frame_prefix: uwb_
    sensor_reliability: reliable  # reliable | best_effort for the /odom and range subscriptions

    # Initial belief
    initial_pose: [3.0, 12.0, 0.0]           # [m, m, rad]
    initial_covariance: [0.01, 0.01, 0.0025] # 3 variances [m², m², rad²] or 9 row-major entries

    gate: 9.0                     # reject a reading whose ν²/S exceeds this (χ² 1 dof; 9 = 3σ)
    skip_stationary: true         # no prediction for a zero odometry increment (robot standing still)
    max_pending: 1000             # readings waiting for odometry beyond this are dropped

    # Model parameters: MUST equal config/brm_planner.yaml (checked by the tests).
    motion:
      down_floor: 0.0001          # [m]      per step (only keeps R positive definite)
      down_per_sqrt_meter: 0.02   # [m/√m]   down-range std after 1 m (6.3 cm after 10 m)
      cross_floor: 0.0001         # [m]
      cross_per_sqrt_meter: 0.01  # [m/√m]
      turn_floor: 0.0001          # [rad]
      turn_per_sqrt_meter: 0.01   # [rad/√m] heading drift while driving (1.8° after 10 m)
      turn_per_sqrt_radian: 0.02  # [rad/√rad] 1.4° per 90° turn
    range:
      bias_slope: 0.01            # [m/m]
      bias_offset: 0.05           # [m]
      std_slope: 0.01             # [m/m]
      std_offset: 0.05            # [m]
      max_range: 12.0             # [m]
      line_of_sight: true         # unused by the localizer; kept identical to the planner's
