name: warehouse
scenarios:
  generators:
  - type: warehouse
    n_aisles: 3
    aisle_width_m: 3.0
    rack_length_m: 12.0
    rack_depth_m: 1.0
    cross_aisle_width_m: 3.0
    n_people: 2
    person_radius_m: 0.3
    person_speed_min_mps: 0.15
    person_speed_max_mps: 0.3
    n_forklifts: 1
    forklift_radius_m: 0.6
    forklift_speed_mps: 0.3
    forklift_wall_gap_m: 0.15
    n_pallets: 2
    pallet_radius_m: 0.4
    pallet_appear_max_s: 30.0
    obstacle_speed_max_mps: 0.3
    keep_clear_m: 1.0
    robot_radius_m: 0.2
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
robot:
  radius_m: 0.2
  wheel_diameter_m: 0.15
  track_width_m: 0.36
  ticks_per_rev: 1600
  max_wheel_speed_mps: 0.6
  max_wheel_accel_mps2: 1.0
  control_period_s: 0.1
lidar:
  n_beams: 400
  range_min_m: 0.15
  range_max_m: 12.0
  scan_rate_hz: 10.0
  range_noise_std_m: 0.01
  dropout_prob: 0.01
controller:
  start: paper
  imitate: null
  imitate_scenarios: 8
cost:
  path_ratio: 1.0
  collision: 40.0
  timeout: 10.0
  smoothness: 0.0
  near_miss: 1.0
  near_miss_m: 0.1
search:
  sampler:
    type: cmaes
    sigma0: 0.15
    separable: null
    separable_above_dim: 100
  generations: 75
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
simulation:
  max_time_s: 90.0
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
    structure_extent_m: 1.5
    gate_m: 0.5
    centre_noise_std_m: 0.03
    accel_noise_mps2: 0.15
    initial_speed_std_mps: 0.3
    max_speed_mps: 2.0
n_jobs: 2
results_dir: results
