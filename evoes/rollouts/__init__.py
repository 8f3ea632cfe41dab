"""What a rollout is and exchanges: the messages between driver, backends and engines, episodes, trajectories and the checks of what envs and user code return."""
