# Figure 2 and S2b: MaxEnt on Ant (BC: final (x, y); position in the inputs, no contact forces),
# at the paper's scale. The 2-core scale of `python -m benchmarks run ant`:
#   evoes train configs/ant.yaml --set strategy.population_size=80 --set horizon=200 --set generations=25 --out runs/ant
strategy:
  name: maxent
  population_size: 10000
  sigma: 0.02
  lr: 0.01
  l2: 0.05
  kernel_std: 1.0
env: evoes/Ant-v5
horizon: 1000
seed: 0
generations: 100
