# Supplement S1, Table S2: MaxEnt (Gaussian kernel, std 1) on the interference pattern converges
# to x = 5π/2 ≈ 7.854.
#   evoes train configs/interference-maxent.yaml
strategy:
  name: maxent
  population_size: 500
  sigma: 0.5
  lr: 0.01
  kernel_std: 1.0
env: evoes/InterferencePattern-v0
init_params: [1.0]
workers: 0
block_size: 500
seed: 0
generations: 3000
checkpoint_every: 100
