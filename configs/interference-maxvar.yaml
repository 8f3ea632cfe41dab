# Supplement S1, Table S1: MaxVar on the interference pattern converges to x = 5π/2 ≈ 7.854,
# where perturbations change the BC the most. Seconds on one core.
#   evoes train configs/interference-maxvar.yaml
strategy:
  name: maxvar
  population_size: 500
  sigma: 0.5
  lr: 0.05
env: evoes/InterferencePattern-v0
init_params: [1.0]
workers: 0
block_size: 500
seed: 0
generations: 1000
checkpoint_every: 100
