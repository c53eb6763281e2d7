# configs/warehouse.yaml with its domain randomisation and more drawn per scenario: the lidar's
# beam count (360-720; tuning meets only the nominal 400, since a batch of mixed counts casts
# 2.3x slower), wheel slip and encoder miscounts (dead-reckoning drift). Every scenario drives a
# robot whose lidar and drive are drawn from the ranges below (from the scenario's own seed, so
# every controller meets the same robot on the same scenario). For measuring how a controller
# holds up on robots it was not tuned with:
#   fuzzynav evaluate results/warehouse/controller.json --config configs/warehouse-randomized.yaml
# Everything but the name and those three ranges is configs/warehouse.yaml's (a test holds the
# two files to that). Every field and its default is documented in tuning/config.py.
name: warehouse-randomized
scenarios:
  # Families, scenario j of a split from generator j mod their count. Ranges [min, max] are
  # drawn per scenario (fuzzynav/sim/scenarios/); each family's movers set its mix of mover
  # behaviours (weights; non-yielding ones in every mix: a robot must survive people who do
  # not see it); social and social_group are the reactive Social Force pedestrians.
  generators:
    - type: warehouse          # the fixed warehouse of the first results, unchanged
      n_people: 2
      n_forklifts: 1
      n_pallets: 2
    - type: aisles             # procedural warehouse: rack rows, aisles, cross aisles, pillars
      n_rows: [2, 6]
      rack_length_m: [2.0, 8.0]
      aisle_width_m: [1.0, 3.0]
      n_people: [0, 8]
      n_forklifts: [0, 2]
      n_boxes: [0, 6]
      movers: {straight: 1, patrol: 1, stop_and_go: 1, crossing: 1, group: 0.5, social: 1,
               social_group: 0.5}
    - type: hall               # open hall with pillars
      n_people: [0, 8]
      movers: {straight: 1, patrol: 0.5, stop_and_go: 0.5, crossing: 1.5, group: 0.5,
               social: 1.5, social_group: 1}
    - type: corridor           # doors and head-on traffic
      movers: {straight: 2, patrol: 1, stop_and_go: 0.5, crossing: 2, group: 0.5, social: 1,
               social_group: 0.5}
    - type: clutter            # boxes and cylinders (radius 0.05-0.8 m)
      cylinder_radius_m: [0.05, 0.8]
      movers: {straight: 1, patrol: 1, stop_and_go: 1, crossing: 1, group: 0, social: 1,
               social_group: 0}
    - type: library            # held out of tuning: seen in validation and test only
  held_out: [library]
  train: {count: 30, seed: 0, resample: true}    # fresh scenarios each generation, shared by all
                                                 #   (6 of each family but the held-out one)
  validation: {count: 1000, seed: 1000000}       # selects the exported controller
  test: {count: 1000, seed: 2000000}             # reported only
controller:
  start: paper                 # the paper's baseline, or a path to a controller JSON
cost:
  path_ratio: 1.0              # weight of the mean path length / route length
  collision: 40.0              # weight of the collision rate
  timeout: 10.0                # weight of the timeout rate
  near_miss: 1.0               # weight of the mean shortfall of the least clearance below
  near_miss_m: 0.1             #   this [m] (0 at or beyond it, 1 at contact)
  smoothness: 0.0              # weight of the mean |jerk|; 0 leaves it out
  wiggle: 0.0                  # weight of the mean turn reversals per metre; 0 leaves it out
search:
  sampler: {type: cmaes, sigma0: 0.15}
  generations: 50
  population: 20
  n_validate: 0                # best trials by training cost re-run on validation: none, the
  mean_windows: [1, 5, 15]     #   lucky ones; the recombined means of the last 1, 5 and 15
                               #   generations are (tuning/export.py)
  seed: 0
n_jobs: 2
simulation:
  randomize:                         # [low, high], drawn uniformly per scenario
    range_noise_std_m: [0.0, 0.03]   # lidar range noise std [m] (nominal 0.01)
    dropout_prob: [0.0, 0.05]        # lidar no-return probability per beam (nominal 0.01)
    mount_offset_deg: [-2.0, 2.0]    # lidar yaw on the robot [deg]
    wheel_slip_std: [0.0, 0.05]      # relative ground-travel std per wheel and period
    encoder_jitter_ticks: [0.0, 1.0] # std of each wheel's miscount per period [pulses]
    wheel_accel_factor: [0.5, 1.0]   # times robot.max_wheel_accel_mps2
    command_latency_s: [0.0, 0.1]    # scan to command acting [s]
    n_beams: [360, 720]              # lidar beams per revolution (nominal 400)
