name: floor
scenarios:
  generators:
  - type: map
    map: configs/maps/floor.yaml
    unknown_is_obstacle: true
    speck_max_cells: 2
    close_gaps_m: 0.0
    stations:
      dock_1:
      - -8.9
      - -7.12
      dock_2:
      - 0.1
      - -7.0
      dock_3:
      - 9.1
      - -6.87
      aisle_1_west:
      - -6.96
      - -2.8
      aisle_1_east:
      - 7.04
      - -2.6
      aisle_2_west:
      - -7.01
      - 0.8
      aisle_2_east:
      - 6.99
      - 1.0
      cross_north:
      - -0.11
      - 7.8
    routes:
    - - dock_1
      - aisle_1_east
    - - dock_2
      - aisle_2_west
    - - dock_3
      - aisle_1_west
    - - aisle_2_east
      - dock_1
    - - aisle_1_west
      - cross_north
    - - cross_north
      - dock_3
    - - dock_2
      - aisle_2_east
      - cross_north
    min_route_m: 8.0
    route_margin_m: 0.25
    n_people: 2
    person_radius_m: 0.3
    person_speed_min_mps: 0.15
    person_speed_max_mps: 0.3
    person_walk_min_m: 4.0
    n_forklifts: 1
    forklift_radius_m: 0.6
    forklift_speed_mps: 0.3
    forklift_aisle_clearance_m: 1.2
    forklift_lane_gap_m: 0.15
    n_pallets: 2
    pallet_radius_m: 0.4
    pallet_appear_max_s: 30.0
    pallet_offset_m:
    - 0.5
    - 1.0
    obstacle_speed_max_mps: 0.3
    keep_clear_m: 1.0
    robot_radius_m: 0.2
    walk_pool: 16
  train:
    count: 32
    seed: 0
    resample: true
  validation:
    count: 1000
    seed: 1000000
    resample: false
  test:
    count: 1000
    seed: 2000000
    resample: false
  held_out: []
robot:
  radius_m: 0.2
  wheel_diameter_m: 0.15
  track_width_m: 0.36
  ticks_per_rev: 1600
  max_wheel_speed_mps: 0.6
  max_wheel_accel_mps2: 1.0
  control_period_s: 0.1
  encoder_bits: 32
lidar:
  n_beams: 400
  range_min_m: 0.15
  range_max_m: 12.0
  scan_rate_hz: 10.0
  range_noise_std_m: 0.01
  dropout_prob: 0.01
  min_valid_fraction: 0.5
controller:
  start: configs/../results/warehouse/controller.json
  imitate: null
  imitate_scenarios: 8
  ranges:
    gamma_m:
    - 0.05
    - 0.2
    horizon_s:
    - 0.5
    - 4.0
    pass_bias_m:
    - 0.0
    - 0.3
    pass_bearing_rad:
    - 0.0
    - 1.2
    obstacle_radius_m:
    - 0.1
    - 1.0
    swept_fraction:
    - 0.0
    - 1.0
    brake_time_s:
    - 0.0
    - 3.0
    brake_margin_m:
    - 0.0
    - 0.2
    evade_time_s:
    - 0.0
    - 3.0
    evade_speed_mps:
    - 0.0
    - 0.6
    evade_turn:
    - 0.0
    - 1.0
    evade_spread:
    - 0.0
    - 1.0
cost:
  path_ratio: 1.0
  collision: 40.0
  timeout: 10.0
  smoothness: 0.0
  wiggle: 0.0
  near_miss: 1.0
  near_miss_m: 0.1
search:
  sampler:
    type: cmaes
    sigma0: 0.05
    separable: null
    separable_above_dim: 100
  generations: 35
  population: 20
  seed: 0
  objectives:
  - cost
  n_validate: 0
  mean_windows:
  - 1
  - 5
  - 15
storage:
  url: null
  study: null
  heartbeat_s: 30
  grace_s: null
simulation:
  max_time_s: 120.0
  reach_m: 0.3
  goal_tolerance_m: 0.15
  sensor_noise: true
  wheel_slip_std: 0.0
  perception:
    n_slots: 10
    range_min_m: 0.15
    range_max_m: 12.0
    max_gap_beams: 2
    break_distance_m: 0.15
    break_angle_factor: 3.0
    min_radius_m: 0.05
    max_radius_m: 0.5
    max_object_radius_m: 1.0
    structure_extent_m: 2.3
    gate_m: 0.5
    centre_noise_std_m: 0.03
    accel_noise_mps2: 0.15
    initial_speed_std_mps: 0.3
    max_speed_mps: 2.0
  recovery:
    stall_time_s: 6.0
    stall_progress_m: 0.3
    escape_distance_m: 1.0
    escape_time_s: 8.0
    mover_range_m: 1.5
  randomize: null
  social:
    relaxation_time_s: 0.5
    goal_threshold_m: 0.2
    social_factor: 5.1
    lambda_importance: 2.0
    gamma: 0.35
    n: 2.0
    n_prime: 3.0
    obstacle_factor: 10.0
    obstacle_sigma_m: 0.2
    obstacle_threshold_m: 3.0
    wall_resolution_per_m: 10.0
    group_repulsive_threshold_m: 0.55
    arrive_m: 0.5
    goal_switch_m: 0.6
n_jobs: 2
results_dir: runs
