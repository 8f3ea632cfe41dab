# Figures S5, S6: a vanilla two-component mixture population on Ant, each component from its own
# random initialisation, trained with MaxEnt's loss. The 2-core scale of `python -m benchmarks run gmm`:
#   evoes train configs/gmm.yaml --set strategy.population_size=80 --set horizon=200 --set generations=25
strategy:
  name: gmm
  base: maxent
  components: 2
  population_size: 10000
  sigma: 0.02
  lr: 0.01
  l2: 0.05
  kernel_std: 1.0
env: evoes/Ant-v5
horizon: 1000
seed: 0
generations: 100
