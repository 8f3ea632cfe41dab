"""One generation's blocks as a backend deals them out: what is left, what is done, what was lost.

Blocks are the fixed unit of work (``evoes.rollouts.messages.blocks``) and each block's result depends only
on the request, so a block lost with its worker can be run again anywhere with the same result,
and joining the results in block order gives the same outcomes as an undisturbed run.
"""

import collections
import logging

from evoes.rollouts import result_checks
from evoes.util.errors import EvaluationError
from evoes.rollouts.messages import EvaluationResult

logger = logging.getLogger("evoes")

MAX_LOSSES = 3
MAX_FAILED_STARTS = 3  # worker starts that may fail (die, hang) per generation before the run stops


class StartLosses:
    """The worker starts that failed in one generation (or while the backend started its
    workers): each is a lost worker, replaced; past ``MAX_FAILED_STARTS`` the start itself is what
    kills the workers, and the run stops with an ``EvaluationError`` naming each failure."""

    def __init__(self):
        self.failed: list[str] = []

    def add(self, worker: str, cause: str, generation: int | None) -> None:
        self.failed.append(f"{worker} {cause}")
        if len(self.failed) > MAX_FAILED_STARTS:
            when = "while the workers started" if generation is None else f"at generation {generation}"
            raise EvaluationError(
                f"{len(self.failed)} worker starts failed {when}, more than the limit of {MAX_FAILED_STARTS} "
                f"per generation (MAX_FAILED_STARTS): {'; '.join(self.failed)}. Something in a worker's start "
                f"(imports, unpickling the spec) kills it; its output, if any, is above",
                generation=generation,
            )
        if generation is None:
            logger.warning("evoes: %s was lost (%s); another is started in its place", worker, cause)


class BlockLedger:
    """Deals positions of ``blocks`` out in shrinking chunks, collects their results in order, and
    puts back the unfinished blocks of a lost worker (one at a time, to single out a block that
    kills every worker that runs it: after ``MAX_LOSSES`` losses it raises ``EvaluationError``)."""

    def __init__(self, request, blocks: list, env_name: str, behavior_name: str = "behaviour"):
        self.request, self.blocks, self.env_name, self.behavior_name = request, blocks, env_name, behavior_name
        self.pending = collections.deque(range(len(blocks)))
        self.retry = collections.deque()
        self.results: list[EvaluationResult | None] = [None] * len(blocks)
        self.losses = [0] * len(blocks)
        self.workers_lost = 0

    @property
    def finished(self) -> bool:
        return all(result is not None for result in self.results)

    def deal(self, workers: int) -> list[tuple[int, object]]:
        """The next chunk for an idle worker, as (position, block) pairs: a re-run block alone, else
        a share of what is left that shrinks as the generation ends, so workers finish together."""
        if self.retry:
            position = self.retry.popleft()
            return [(position, self.blocks[position])]
        size = max(1, len(self.pending) // (2 * max(workers, 1)))
        return [(p, self.blocks[p]) for p in (self.pending.popleft() for _ in range(min(size, len(self.pending))))]

    def done(self, position: int, result: EvaluationResult) -> None:
        self.results[position] = result

    def lost(self, positions, worker: str, cause: str) -> None:
        """``worker`` died (``cause``) holding ``positions``: run its unfinished blocks again."""
        self.workers_lost += 1
        unfinished = [p for p in positions if self.results[p] is None]
        generation = self.request.generation
        for position in unfinished:
            self.losses[position] += 1
            if self.losses[position] >= MAX_LOSSES:
                samples = self.blocks[position]
                raise EvaluationError(
                    f"env {self.env_name}: block {position} (samples {int(samples[0])}-{int(samples[-1])}) lost its worker "
                    f"{self.losses[position]} times at generation {generation}; the last, {worker}, {cause}. Something in "
                    f"these samples' episodes kills or hangs the process that runs them",
                    generation=generation,
                    sample=int(samples[0]),
                )
        self.retry.extend(unfinished)
        logger.warning(
            "evoes: %s was lost at generation %d (%s); %d block(s) re-run", worker, generation, cause, len(unfinished)
        )

    def result(self) -> EvaluationResult:
        """The blocks' results joined in block order, refused if the behaviour's length differs between them."""
        result_checks.same_length(
            [r.bc.shape[1] for r in self.results],
            self.blocks,
            self.behavior_name,
            self.env_name,
            self.request.generation,
        )
        return EvaluationResult.concat(self.results)
