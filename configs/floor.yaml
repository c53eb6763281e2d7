# Tune the navigator for a floor of your own: a ROS map_server map, routes between named stations,
# people, a forklift and pallets placed in the map's free space (README: "Tune for your own floor").
#   fuzzynav tune configs/floor.yaml                    # results in results/floor/
#   fuzzynav evaluate results/warehouse/controller.json --config configs/floor.yaml
# The map is the project's own warehouse floor scanned like a SLAM map (scripts/make_floor_map.py).
# Every field and its default is documented in tuning/config.py and in
# fuzzynav/sim/scenarios/floor_map.py (MapParams); unknown keys are errors.
name: floor
scenarios:
  generators:
    - type: map
      map: maps/floor.yaml       # map_server YAML, relative to this file
      unknown_is_obstacle: true  # never drive into unmapped space
      speck_max_cells: 2         # drop single-cell specks of scan noise
      close_gaps_m: 0.0          # the dotted rack fronts stay dotted (the lidar sees through)
      stations:                  # [x, y] in the map's frame [m]
        dock_1: [-8.9, -7.12]
        dock_2: [0.1, -7.0]
        dock_3: [9.1, -6.87]
        aisle_1_west: [-6.96, -2.8]
        aisle_1_east: [7.04, -2.6]
        aisle_2_west: [-7.01, 0.8]
        aisle_2_east: [6.99, 1.0]
        cross_north: [-0.11, 7.8]
      routes:                    # each episode drives one of these, station to station
        - [dock_1, aisle_1_east]
        - [dock_2, aisle_2_west]
        - [dock_3, aisle_1_west]
        - [aisle_2_east, dock_1]
        - [aisle_1_west, cross_north]
        - [cross_north, dock_3]
        - [dock_2, aisle_2_east, cross_north]
      n_people: 2
      n_forklifts: 1
      n_pallets: 2
  train: {count: 32, seed: 0, resample: true}    # fresh scenarios each generation, shared by all
  validation: {count: 1000, seed: 1000000}       # selects the exported controller
  test: {count: 1000, seed: 2000000}             # reported only
controller:
  start: ../results/warehouse/controller.json     # start from the warehouse's tuned controller
cost:
  path_ratio: 1.0
  collision: 40.0
  timeout: 10.0
  near_miss: 1.0
  near_miss_m: 0.1
  smoothness: 0.0
search:
  sampler: {type: cmaes, sigma0: 0.05}  # a small step: the start is already a tuned controller
  generations: 35               # a map robot-step costs ~3-4x a warehouse one (fuzzynav bench)
  population: 20
  n_validate: 0
  mean_windows: [1, 5, 15]
  seed: 0
simulation:
  max_time_s: 120.0            # routes run 14-26 m here; 90 s timed the longest ones out
n_jobs: 2
