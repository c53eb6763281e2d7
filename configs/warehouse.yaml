# Tune the navigator for warehouses and their neighbours: fixed and procedural rack layouts,
# halls, corridors and clutter, with people, forklifts and boxes; one family held out; each
# scenario's robot drawn around the nominal one (simulation.randomize).
#   fuzzynav tune configs/warehouse.yaml            # writes runs/warehouse/; resumes its study
#   fuzzynav tune configs/warehouse.yaml --storage postgresql://user:pw@host/db --seed 2  # a worker
# Every field and its default is documented in tuning/config.py; unknown keys are errors.
name: warehouse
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
  generations: 50               # the budget: <= 10 min on 2 cores in a fresh clone (README)
  population: 20
  n_validate: 0                # best trials by training cost re-run on validation: none, the
  mean_windows: [1, 5, 15]     #   lucky ones; the recombined means of the last 1, 5 and 15
                               #   generations are (tuning/export.py)
  seed: 0
simulation:
  randomize:                         # [low, high], drawn uniformly per scenario, so the tuned
    range_noise_std_m: [0.0, 0.03]   #   controller holds up on robots that are not the nominal
    dropout_prob: [0.0, 0.05]        #   one; lidar range noise std [m] (nominal 0.01); lidar
    mount_offset_deg: [-2.0, 2.0]    #   no-return probability per beam (0.01); lidar yaw [deg]
    wheel_accel_factor: [0.5, 1.0]   # times robot.max_wheel_accel_mps2
    command_latency_s: [0.0, 0.1]    # scan to command acting [s]
  # Not here, but in configs/warehouse-randomized.yaml: the beam count, and the wheel slip and
  # encoder miscounts that make dead-reckoning drift. A drifting pose moves every waypoint off
  # the floor's true aisles, which no controller can steer against; tuned with it, the search
  # traded avoidance for those timeouts (README, Results).
n_jobs: 2
