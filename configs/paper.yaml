# The paper's three scenarios (Section V): (a) no obstacle, (b) two static obstacles that appear
# suddenly, (c) another robot coming head-on. Scenario j of a split comes from generator j mod 3, so
# split counts are multiples of 3; the layouts are fixed and the seeds vary the sensor noise.
# Every field and its default is documented in tuning/config.py; unknown keys are errors.
name: paper
scenarios:
  generators:
    - {type: paper_a}
    - {type: paper_b}
    - {type: paper_c}
  train: {count: 12, seed: 20, resample: true}
  validation: {count: 30, seed: 1000020}
  test: {count: 60, seed: 2000020}
controller:
  start: paper
cost: {path_ratio: 1.0, collision: 10.0, timeout: 5.0}
search:
  sampler: {type: cmaes, sigma0: 0.1}
  generations: 15
  population: 12
  seed: 0
n_jobs: 2
