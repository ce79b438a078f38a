# config/maps/office.yaml with the resolution a nav_msgs/OccupancyGrid carries (float32),
# so that the planner's map equals the simulator's /map exactly (written by
# tools/record_replay_bag.py; see there).
image: ../../../config/maps/office.pgm
mode: trinary
resolution: 0.05000000074505806
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.25
