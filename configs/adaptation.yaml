# Figure 3, S3, S4: fast adaptation. Standard ES towards +x (fitness: final x) from the population
# that configs/ant.yaml trained into runs/ant (its mean, policy and observation statistics).
#   evoes train configs/ant.yaml --out runs/ant
#   evoes train configs/adaptation.yaml --out runs/adaptation
strategy:
  name: standard
  fitness: final_x
  population_size: 10000
  sigma: 0.02
  lr: 0.01
  l2: 0.05
env: evoes/Ant-v5
init_from: runs/ant
horizon: 1000
seed: 100
generations: 20
