# written by Trainer.fit (evoes 0.1.0): the run as a config; `evoes resume` goes on with it
# engine mujoco: the mujoco engine reproduces evoes/HalfCheetah-v5 exactly
strategy:
  name: standard
  population_size: 200
  sigma: 0.02
  lr: 0.01
  l2: 0.005
  mirrored: true
  optimizer: adam
  fitness: final_x
env:
  id: evoes/HalfCheetah-v5
  kwargs:
    exclude_current_positions_from_observation: true
policy: mlp
behavior: final_x
seed: 0
horizon: 330
obs_probability: 0.01
obs_clip: 5.0
noise_table_size: 33554432
block_size: 12
deterministic_resets: true
workers: 2
backend: process
ray_address: null
ray_connect_timeout: 30.0
ray_dashboard: false
worker_timeout: 600.0
engine: mujoco
engine_threads: 1
generations: 30
env_steps: null
seconds: null
checkpoint_every: 1
