"""Aliases, under the module path ``evoes.rollout``, of what backends and engines exchange and the
cut into blocks (defined in ``evoes.evaluation``) and of ``RolloutWorker`` (defined in
``evoes.backends.rollout_worker``). Nothing in evoes imports this module; import from those."""

from evoes.backends.rollout_worker import RolloutWorker
from evoes.evaluation import Block, EvaluationRequest, EvaluationResult, WorkerSpec, blocks, default_block_size

__all__ = ["Block", "EvaluationRequest", "EvaluationResult", "RolloutWorker", "WorkerSpec", "blocks", "default_block_size"]
