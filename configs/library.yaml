# Tune the navigator for the library: rows of shelves split by a central gap, readers, book
# carts, and chairs pushed into the aisles.
# Every field and its default is documented in tuning/config.py; unknown keys are errors.
name: library
scenarios:
  generators:
    - type: library            # fuzzynav.sim.scenarios registry; the rest is LibraryParams
  train: {count: 16, seed: 10, resample: true}
  validation: {count: 64, seed: 1000010}
  test: {count: 200, seed: 2000010}
controller:
  start: paper
cost: {path_ratio: 1.0, collision: 10.0, timeout: 5.0}
search:
  sampler: {type: cmaes, sigma0: 0.15}
  generations: 25
  population: 16
  seed: 0
n_jobs: 2
