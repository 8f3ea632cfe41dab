"""The old home of the names split into ``evoes.evaluation`` (what backends and engines exchange,
the cut into blocks) and ``evoes.backends.rollout_worker`` (``RolloutWorker``): kept so that old
imports go on working. Nothing in evoes imports it; import from the new homes."""

from evoes.backends.rollout_worker import RolloutWorker
from evoes.evaluation import Block, EvaluationRequest, EvaluationResult, WorkerSpec, blocks, default_block_size

__all__ = ["Block", "EvaluationRequest", "EvaluationResult", "RolloutWorker", "WorkerSpec", "blocks", "default_block_size"]
