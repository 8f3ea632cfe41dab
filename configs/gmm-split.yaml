# Figures S5, S6: splitting the single MaxEnt Ant population of runs/ant into two components
# (seeded with samples of it) and evolving them for 20 more generations.
#   evoes train configs/ant.yaml --out runs/ant
#   evoes train configs/gmm-split.yaml --out runs/gmm-split
strategy:
  name: gmm-split
  base: maxent
  components: 2
  population_size: 10000
  sigma: 0.02
  lr: 0.01
  l2: 0.05
  kernel_std: 1.0
env: evoes/Ant-v5
init_from: runs/ant
horizon: 1000
seed: 0
generations: 20
