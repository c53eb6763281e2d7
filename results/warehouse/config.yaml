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
  - type: aisles
    n_people:
    - 0
    - 8
    person_radius_m:
    - 0.25
    - 0.35
    person_speed_mps:
    - 0.1
    - 0.3
    movers:
      straight: 1.0
      patrol: 1.0
      stop_and_go: 1.0
      crossing: 1.0
      group: 0.5
      social: 1.0
      social_group: 0.5
      go_s:
      - 2.0
      - 6.0
      pause_s:
      - 1.0
      - 4.0
    n_forklifts:
    - 0
    - 2
    forklift_width_m: 1.0
    forklift_speed_mps:
    - 0.2
    - 0.3
    n_boxes:
    - 0
    - 6
    box_radius_m:
    - 0.2
    - 0.5
    box_appear_max_s: 30.0
    robot_speed_mps:
    - 0.3
    - 0.45
    keep_clear_m: 1.0
    robot_radius_m: 0.2
    n_rows:
    - 2
    - 6
    n_segments:
    - 1
    - 3
    rack_length_m:
    - 2.0
    - 8.0
    rack_depth_m:
    - 0.8
    - 1.2
    aisle_width_m:
    - 1.0
    - 3.0
    cross_aisle_width_m:
    - 1.8
    - 3.0
    n_pillars:
    - 0
    - 4
    pillar_size_m:
    - 0.3
    - 0.5
    max_aisle_hops: 3
  - type: hall
    n_people:
    - 0
    - 8
    person_radius_m:
    - 0.25
    - 0.35
    person_speed_mps:
    - 0.1
    - 0.3
    movers:
      straight: 1.0
      patrol: 0.5
      stop_and_go: 0.5
      crossing: 1.5
      group: 0.5
      social: 1.5
      social_group: 1.0
      go_s:
      - 2.0
      - 6.0
      pause_s:
      - 1.0
      - 4.0
    n_forklifts:
    - 0
    - 2
    forklift_width_m: 1.0
    forklift_speed_mps:
    - 0.2
    - 0.3
    n_boxes:
    - 0
    - 6
    box_radius_m:
    - 0.2
    - 0.5
    box_appear_max_s: 30.0
    robot_speed_mps:
    - 0.3
    - 0.45
    keep_clear_m: 1.0
    robot_radius_m: 0.2
    room_length_m:
    - 10.0
    - 20.0
    room_width_m:
    - 6.0
    - 14.0
    n_pillars:
    - 0
    - 6
    pillar_size_m:
    - 0.3
    - 0.8
    route_clear_m: 0.3
    n_lanes: 6
  - type: corridor
    n_people:
    - 1
    - 6
    person_radius_m:
    - 0.25
    - 0.35
    person_speed_mps:
    - 0.1
    - 0.3
    movers:
      straight: 2.0
      patrol: 1.0
      stop_and_go: 0.5
      crossing: 2.0
      group: 0.5
      social: 1.0
      social_group: 0.5
      go_s:
      - 2.0
      - 6.0
      pause_s:
      - 1.0
      - 4.0
    n_forklifts:
    - 0
    - 1
    forklift_width_m: 1.0
    forklift_speed_mps:
    - 0.2
    - 0.3
    n_boxes:
    - 0
    - 6
    box_radius_m:
    - 0.2
    - 0.5
    box_appear_max_s: 30.0
    robot_speed_mps:
    - 0.3
    - 0.45
    keep_clear_m: 1.0
    robot_radius_m: 0.2
    corridor_length_m:
    - 12.0
    - 25.0
    corridor_width_m:
    - 1.4
    - 3.0
    n_doors:
    - 0
    - 4
    door_width_m:
    - 0.9
    - 1.4
    niche_depth_m: 1.5
  - type: clutter
    n_people:
    - 0
    - 8
    person_radius_m:
    - 0.25
    - 0.35
    person_speed_mps:
    - 0.1
    - 0.3
    movers:
      straight: 1.0
      patrol: 1.0
      stop_and_go: 1.0
      crossing: 1.0
      group: 0.0
      social: 1.0
      social_group: 0.0
      go_s:
      - 2.0
      - 6.0
      pause_s:
      - 1.0
      - 4.0
    n_forklifts:
    - 0
    - 2
    forklift_width_m: 1.0
    forklift_speed_mps:
    - 0.2
    - 0.3
    n_boxes:
    - 0
    - 6
    box_radius_m:
    - 0.2
    - 0.5
    box_appear_max_s: 30.0
    robot_speed_mps:
    - 0.3
    - 0.45
    keep_clear_m: 1.0
    robot_radius_m: 0.2
    room_length_m:
    - 10.0
    - 20.0
    room_width_m:
    - 6.0
    - 14.0
    n_pillars:
    - 0
    - 0
    pillar_size_m:
    - 0.3
    - 0.8
    route_clear_m: 0.3
    n_lanes: 6
    n_clutter_boxes:
    - 2
    - 10
    clutter_box_m:
    - 0.3
    - 1.2
    n_cylinders:
    - 3
    - 12
    cylinder_radius_m:
    - 0.05
    - 0.8
  - type: library
    n_rows: 4
    aisle_width_m: 2.2
    shelf_length_m: 5.0
    shelf_depth_m: 0.6
    gap_width_m: 2.0
    n_people: 3
    person_radius_m: 0.3
    person_speed_min_mps: 0.1
    person_speed_max_mps: 0.25
    n_carts: 1
    cart_radius_m: 0.4
    cart_speed_mps: 0.2
    n_chairs: 2
    chair_radius_m: 0.3
    chair_appear_max_s: 25.0
    obstacle_speed_max_mps: 0.3
    keep_clear_m: 0.8
    robot_radius_m: 0.2
  train:
    count: 30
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
  held_out:
  - library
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
  start: paper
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
    sigma0: 0.15
    separable: null
    separable_above_dim: 100
  generations: 50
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
  randomize:
    range_noise_std_m:
    - 0.0
    - 0.03
    dropout_prob:
    - 0.0
    - 0.05
    mount_offset_deg:
    - -2.0
    - 2.0
    wheel_slip_std: null
    encoder_jitter_ticks: null
    wheel_accel_factor:
    - 0.5
    - 1.0
    command_latency_s:
    - 0.0
    - 0.1
    n_beams: null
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
