# The closed-loop run recorded in this bag (tools/record_replay_bag.py).
# planner / localizer: the parameter overrides of the recording; the replay uses the
# same. map_yaml is relative to this directory (the others as the nodes resolve them).
goal:
- 11.0
- 12.0
seed: 3
max_sim_time_s: 60.0
planner:
  map_yaml: office_map.yaml
  beacons_yaml: maps/office_beacons.yaml
  roadmap.samples: 250
  search.method: brm
localizer:
  use_sim_time: true
