# A smoke run in seconds: MaxEnt on HalfCheetah with a tiny population and 10-step episodes.
#   evoes train configs/quickstart.yaml --out runs/quickstart
strategy:
  name: maxent
  population_size: 8
  sigma: 0.02
  lr: 0.01
env: evoes/HalfCheetah-v5
horizon: 10
workers: 0
seed: 0
generations: 2
