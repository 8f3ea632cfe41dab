"""Any Gymnasium env, stepped through its own ``env.step``: one env per sample of a block."""

from evoes.util import user_code
from evoes.engines.base import Engine
from evoes.engines.batch import GymnasiumBatchEnv
from evoes.rollouts.messages import Block, WorkerSpec


class GymnasiumEngine(Engine):
    """Owns up to ``block_size`` envs (built on demand, or the instances given) and runs a block
    on the first ``len(block)`` of them as a ``GymnasiumBatchEnv``: one batched policy forward per
    step, then each live env's ``step`` in turn."""

    name = "gymnasium"

    def __init__(self, spec: WorkerSpec, envs: list | None = None):
        super().__init__(spec)
        self.envs = list(envs or [])

    def _env(self, k: int):
        while len(self.envs) <= k:
            self.envs.append(user_code.env_from_factory(self.spec.env_factory))
        return self.envs[k]

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []

    def envs_for(self, block: Block) -> GymnasiumBatchEnv:
        envs = [self._env(k) for k in range(len(block))]
        shape = self.spec.policy.observation_space.shape
        return GymnasiumBatchEnv(envs, shape, self.spec.env_name, block.generation, block.index)
