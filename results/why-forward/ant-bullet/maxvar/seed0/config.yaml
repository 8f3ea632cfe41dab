# written by Trainer.fit (evoes 0.1.0): the run as a config; `evoes resume` goes on with it
# engine gymnasium: the mujoco engine cannot run it: it is a evoes.envs.bullet.BulletLocomotionEnv; the mujoco engine supports gymnasium's HalfCheetahEnv, AntEnv, HopperEnv, Walker2dEnv
strategy:
  name: maxvar
  population_size: 200
  sigma: 0.02
  lr: 0.01
  l2: 0.05
  mirrored: true
  optimizer: adam
  fitness: null
  bc_normalizer: whiten
env:
  id: evoes/AntBullet-v0
  kwargs:
    position_in_observation: true
policy: mlp
behavior: final_xy
seed: 0
horizon: 500
obs_probability: 0.01
obs_clip: 5.0
noise_table_size: 33554432
block_size: 12
deterministic_resets: false
workers: 0
backend: serial
ray_address: null
ray_connect_timeout: 30.0
ray_dashboard: false
worker_timeout: 600.0
engine: gymnasium
engine_threads: 1
init_params: null
init_from: null
generations: 60
env_steps: null
seconds: null
checkpoint_every: 1
allow_pickle: false
logger: null
verbose: 0
