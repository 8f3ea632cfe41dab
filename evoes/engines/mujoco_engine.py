"""MuJoCo locomotion envs stepped below gymnasium's Python layer, a block at a time."""

from evoes.engines.base import Engine
from evoes.engines.mujoco_batch_env import MujocoBatchEnv
from evoes.rollouts.messages import Block, WorkerSpec


class MujocoEngine(Engine):
    """Runs a block as the rows of one ``MujocoBatchEnv``: per step one batched policy forward,
    one C call that steps every live simulation ``frame_skip`` substeps, and numpy for the
    block's observations, rewards and terminations, each equal to what the block's gymnasium
    envs would give. ``Episode.env`` is a ``SimulationView`` of the episode's simulation.
    """

    name = "mujoco"

    def __init__(self, spec: WorkerSpec, nthread: int = 1):
        super().__init__(spec)
        self.nthread = nthread
        self.simulations = self._simulations(spec.block_size)
        if self.simulations.task.obs_dim != spec.policy.obs_dim:
            raise ValueError(
                f"the policy takes {spec.policy.obs_dim} inputs but {spec.env_name} observes {self.simulations.task.obs_dim}"
            )

    def _simulations(self, n: int) -> MujocoBatchEnv:
        env = self.spec.env_factory()
        try:
            return MujocoBatchEnv(env, n, self.nthread)
        finally:
            env.close()

    def envs_for(self, block: Block) -> MujocoBatchEnv:
        """The engine's simulations, rebuilt larger for a block larger than any before."""
        if self.simulations.nsim < len(block):
            self.simulations = self._simulations(len(block))
        return self.simulations
