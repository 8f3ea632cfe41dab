# Figure 1 and S2a: MaxEnt on HalfCheetah (BC: final x; the preset's 2x256 tanh MLP), at the
# paper's scale (a cluster; L2 0.05 as in the paper's tables). The 2-core scale of
# `python -m benchmarks run cheetah` (L2 0.005, the authors' code's default, which balanced the
# two directions a little better here):
#   evoes train configs/cheetah.yaml --set strategy.population_size=200 --set strategy.l2=0.005 --set generations=60
# MaxVar or Standard ES: --set strategy.name=maxvar, or --set strategy.name=standard --set strategy.fitness=final_x
strategy:
  name: maxent
  population_size: 10000
  sigma: 0.02
  lr: 0.01
  l2: 0.05
  kernel_std: 1.0
env: evoes/HalfCheetah-v5
horizon: 1000
seed: 0
generations: 100
