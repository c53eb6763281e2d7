# Tune the navigator for the warehouse: aisles between racks, people, a forklift, pallets.
#   fuzzynav tune configs/warehouse.yaml            # resumes if results/warehouse/ has a study
#   fuzzynav tune configs/warehouse.yaml --storage postgresql://user@host/db --seed 2  # a worker
# Every field and its default is documented in tuning/config.py; unknown keys are errors.
name: warehouse
scenarios:
  generators:
    - type: warehouse          # fuzzynav.sim.scenarios registry; the rest is WarehouseParams
      n_people: 2
      n_forklifts: 1
      n_pallets: 2
  train: {count: 32, seed: 0, resample: true}    # fresh scenarios each generation, shared by all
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
search:
  sampler: {type: cmaes, sigma0: 0.15}
  generations: 75
  population: 20
  n_validate: 0                # best trials by training cost re-run on validation: none, the
  mean_windows: [1, 5, 15]     #   lucky ones; the recombined means of the last 1, 5 and 15
                               #   generations are (tuning/export.py)
  seed: 0
n_jobs: 2
