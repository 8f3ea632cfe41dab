"""The search state: a strategy, its population and optimizer, the RNG, the generation and the
history, with ``ask`` (draw a generation's samples) and ``tell`` (update from their results).

It is the one place a run's state lives: ``Trainer`` composes it with an evaluator (engine,
backend, observation statistics) and runs ask → evaluate → tell; on its own it serves evaluation
evoes does not run (a JAX/MJX or Brax batch on an accelerator, a real robot, a cluster job), as
evosax's ``ask`` / ``tell`` and EvoTorch's searchers do.
"""

import copy
import os
import time
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import ArrayLike

from evoes import checkpoint
from evoes.run import resources
from evoes.util import validation
from evoes.checkpoint import fields
from evoes.util.errors import InsufficientMemoryError
from evoes.rollouts.messages import EvaluationResult
from evoes.outputs.metrics import generation_record, total_env_steps
from evoes.search.noise_table import NoiseTable, table_size
from evoes.populations import Samples
from evoes.search import gradient_step, seeds
from evoes.checkpoint.by_name import build_strategy, strategy_spec
from evoes.strategies import Outcome, Strategy, get_strategy
from evoes.util.threads import on_driver_threads

VERSION = 1
#: The longest episode ``tell`` takes (lengths are exact in float64 below it) and the most steps
#: a generation may sum to, so that the run's int64 total cannot wrap.
MAX_LENGTH = 2**53
MAX_GENERATION_STEPS = 2**60


@dataclass
class Draw:
    """A generation's samples (their env seeds with them: mirrored pairs share one) and which of
    their rollouts feed the observation statistics."""

    samples: Samples
    observed: np.ndarray

    @property
    def env_seeds(self) -> np.ndarray:
        return self.samples.env_seed


class AskTell:
    """``es = AskTell(MaxEnt(population_size=8, sigma=0.02), init_params=theta0, seed=0)``, then
    each generation ``params = es.ask()`` (an (N, P) float32 array), your evaluation, and
    ``record = es.tell(bcs=...)`` (``fitness=...`` for Standard ES; both where the strategy reads
    both): the strategy's update and the record ``fit`` logs.

    ``init_params`` is the initial mean, (P,); for ``GMM`` one mean per component, (K, P).
    ``ask(dense=False)`` returns the samples' noise descriptors instead (``Samples``: memory stays
    flat however large the population), and ``parameters_of(i)`` rebuilds any of them;
    ``env_seeds`` are the seeds ``Trainer`` would reset each sample's env with.

    ``Trainer`` runs on this class: when the BCs and fitnesses told are the ones a ``Trainer``
    run got, the means are that run's, bit for bit. There is no observation normalisation: you
    evaluate, so inputs are yours to normalise (the trainer's draws for its observation
    statistics are still taken, and dropped, to keep the stream).

    Args:
        strategy: a ``Strategy`` or a registered strategy's name.
        init_params: the initial mean, (P,), or a ``GMM``'s (K, P), finite float32 values.
        seed: the run's seed (samples, env seeds, noise table).
        noise_table_size: the shared noise table's length (default: ``evoes.search.noise_table.table_size``).

    Raises:
        TypeError, ValueError: a bad argument, named.
        InsufficientMemoryError: the noise table and a generation's update do not fit in memory.
    """

    @validation.keyword_hints
    def __init__(
        self, strategy: Strategy | str, init_params: ArrayLike, *, seed: int = 0, noise_table_size: int | None = None
    ):
        strategy = get_strategy(strategy) if isinstance(strategy, str) else strategy
        if not isinstance(strategy, Strategy):
            raise TypeError(f"strategy must be a Strategy instance or a registered name, got {strategy!r}")
        seed = validation.non_negative_int("seed", seed)
        noise_table_size = validation.optional(validation.positive_int, "noise_table_size", noise_table_size)
        means = initial_means(strategy, init_params)
        noise_size = table_size(noise_table_size, means.shape[1])
        resources.check_fits(
            resources.ask_tell_estimate(
                population_size=strategy.population_size,
                num_params=means.shape[1],
                components=strategy.components,
                noise_size=noise_size,
                update_bytes=strategy.loss_memory(strategy.population_size, 1),
            )
        )
        self._start(strategy, seed, noise_size, means[0], initializer=lambda k: means[k])

    @classmethod
    def starting_at(
        cls,
        strategy: Strategy,
        seed: int,
        noise_size: int,
        init_mean: torch.Tensor,
        initializer,
        source_sigma: float | None = None,
    ) -> "AskTell":
        """A search from checked parts (what ``Trainer`` builds): its strategy, seed, noise table
        size and initial mean; for mixtures, ``initializer(k)`` (component ``k``'s fresh start)
        and the σ of the population it starts from."""
        search = cls.__new__(cls)
        search._start(strategy, seed, noise_size, init_mean, initializer, source_sigma)
        return search

    def _start(self, strategy, seed, noise_size, init_mean, initializer, source_sigma=None) -> None:
        self.strategy = strategy
        self.seed = seed
        streams = seeds.streams(seed)
        self.rng = streams.rng
        self.noise = NoiseTable(noise_size, streams.noise_seed)
        self.population = strategy.make_population(
            init_mean, self.noise, initializer=initializer, rng=streams.mixture_rng, source_sigma=source_sigma
        )
        self.optimizer = strategy.make_optimizer(self.population.parameters())
        self.generation = 0
        self.history: list[dict] = []
        #: The BCs' width, as told so far (``None`` before the first BCs).
        self.bc_dim: int | None = None
        self._pending: Draw | None = None
        self._asked_at = None

    # -- ask ---------------------------------------------------------------------------------------
    @validation.keyword_hints
    def ask(self, dense: bool = True):
        """This generation's samples: their parameters, (N, P) float32, or with ``dense=False``
        their ``Samples`` (noise descriptors; ``parameters_of`` rebuilds them).

        Raises:
            RuntimeError: samples were asked for and not told yet.
            InsufficientMemoryError: the dense parameters do not fit (ask for ``dense=False``).
        """
        dense = validation.boolean("dense", dense)
        if self._pending is not None:
            raise RuntimeError(
                f"ask() was called twice without tell(): tell the results of generation "
                f"{self.generation}'s samples first (es.samples and es.parameters_of() still give them)"
            )
        if dense:
            size = 3 * 4 * self.strategy.population_size * self.population.dim
            resources.check_fits(
                resources.MemoryEstimate(
                    {"dense parameters": size}, {"population_size, or ask(dense=False) (flat in memory)": size}
                )
            )
        draw = self.draw(0.0)
        return self.parameters_of() if dense else draw.samples

    @on_driver_threads
    def draw(self, observe_probability: float) -> Draw:
        """The generation's samples, and for each whether its rollout feeds the observation
        statistics (with ``observe_probability``; the draws are taken even at 0, so the stream is
        the same whoever evaluates). They stay asked for until ``tell``."""
        n = self.strategy.population_size
        self._pending = Draw(self.population.sample(n, self.rng), self.rng.random(n) < observe_probability)
        self._asked_at = time.perf_counter()
        return self._pending

    def _asked(self) -> Draw:
        if self._pending is None:
            raise RuntimeError(
                "no samples asked for: call ask() first, evaluate its samples, then tell() their results"
            )
        return self._pending

    @property
    def samples(self) -> Samples:
        """The noise descriptors of the samples last asked for."""
        return self._asked().samples

    @property
    def env_seeds(self) -> np.ndarray:
        """The env seed of each sample last asked for (mirrored pairs share one), as ``Trainer`` uses them."""
        return self._asked().env_seeds

    def parameters_of(self, index=None) -> np.ndarray:
        """The parameters of sample ``index`` (an int: (P,)), of several (an array: (k, P)) or of
        all samples last asked for (``None``: (N, P)), float32."""
        samples = self._asked().samples
        if index is None:
            return self.population.parameters_of(samples)
        rows = np.asarray(index)
        if rows.dtype.kind not in "iu" or rows.ndim > 1:
            raise TypeError(f"index must be an integer or a 1-D array of integers, got {validation.quoted(index)}")
        if rows.size and (rows.min() < -len(samples) or rows.max() >= len(samples)):
            raise ValueError(f"index must be within the {len(samples)} samples, got {validation.quoted(index)}")
        size = 3 * 4 * rows.size * self.population.dim
        resources.check_fits(resources.MemoryEstimate({"dense parameters": size}, {"the number of indices": size}))
        params = self.population.parameters_of(samples.subset(np.atleast_1d(rows)))
        return params[0] if rows.ndim == 0 else params

    # -- tell --------------------------------------------------------------------------------------
    @validation.keyword_hints
    def tell(
        self,
        *,
        bcs: ArrayLike | None = None,
        fitness: ArrayLike | None = None,
        lengths: ArrayLike | None = None,
        maximize: bool = True,
    ) -> dict:
        """Update from the results of the samples asked for; returns the generation's record, as
        ``fit`` logs it.

        Args:
            bcs: (N, D) behaviour characteristics, for strategies that read them (MaxVar, MaxEnt,
                novelty, quality-with-evolvability, NSR-ES; ``strategy.reads``).
            fitness: (N,) fitnesses, **maximised**, for strategies that read them (Standard ES,
                NSR-ES, quality-with-evolvability).
            lengths: (N,) the episodes' steps, for the record's ``env_steps`` (0 without).
            maximize: ``False`` to minimise ``fitness`` instead (the strategy is given its
                negation; the record keeps the values as told).

        Returns:
            The generation's history record (BC statistics only where BCs were told, fitness
            statistics only where fitnesses were).

        Raises:
            TypeError: a result the strategy reads is missing.
            ValueError: a result of the wrong shape or not finite; nothing changes.
            EvaluationError: the update is not finite; the state is as it was, the samples
                still asked for.
        """
        asked = self._asked()
        maximize = validation.boolean("maximize", maximize)
        n = self.strategy.population_size
        missing = [
            name
            for name, value in (("bcs", bcs), ("fitness", fitness))
            if value is None and name in self.strategy.reads
        ]
        if missing:
            reads = " and ".join(f"{r}=" for r in self.strategy.reads)
            raise TypeError(
                f"tell() is missing {' and '.join(f'{m}=' for m in missing)}: {type(self.strategy).__name__} "
                f"reads {reads}"
            )
        if bcs is not None:
            bcs = self._told_bcs(bcs, n)
        if fitness is not None:
            fitness = validation.real_batch("fitness", fitness, (n,), "one value per sample")
        lengths = np.zeros(n, dtype=np.int64) if lengths is None else self._lengths(lengths, n)
        result = EvaluationResult(
            np.zeros((n, 0)) if bcs is None else bcs, np.full(n, np.nan) if fitness is None else fitness, lengths
        )
        snapshot = self.snapshot()
        try:
            return self.update(
                asked,
                result,
                None if fitness is None or maximize else -fitness,
                told=(bcs is not None, fitness is not None),
            )
        except BaseException:
            self.restore(snapshot)
            raise

    def _told_bcs(self, bcs, n: int) -> np.ndarray:
        shape = getattr(bcs, "shape", None)
        if shape is not None and len(shape) == 2:
            self._check_bc_width(int(shape[1]))
        elif isinstance(bcs, (list, tuple)) and bcs and hasattr(bcs[0], "__len__"):
            self._check_bc_width(len(bcs[0]))
        bcs = validation.real_batch("bcs", bcs, (n, None), "one row of behaviour values per sample")
        if self.bc_dim is not None and bcs.shape[1] != self.bc_dim:
            raise ValueError(
                f"bcs must have {self.bc_dim} values per sample, as in earlier generations, got {bcs.shape[1]}"
            )
        self._check_bc_width(bcs.shape[1])
        return bcs

    def update(
        self,
        asked: Draw,
        result: EvaluationResult,
        fitness: np.ndarray | None = None,
        told: tuple[bool, bool] = (True, True),
    ) -> dict:
        """The strategy's update from the asked samples' ``result`` (its fitness, or ``fitness``
        where given); the generation's record. ``told`` says whether BCs and fitnesses were given,
        for the record. The caller undoes a failed update with ``snapshot``/``restore``."""
        fitness = result.fitness if fitness is None else fitness
        outcome = Outcome(torch.from_numpy(result.bc), torch.from_numpy(fitness))
        loss, objective = gradient_step.step(
            self.strategy, self.population, self.optimizer, outcome, asked.samples, self.generation
        )
        record = generation_record(
            self.generation,
            result,
            asked.samples,
            self.population.components,
            loss,
            objective,
            time.perf_counter() - self._asked_at,
        )
        if not told[0]:
            for key in ("bc_mean", "bc_std", "bc_min", "bc_max"):
                record.pop(key)
        else:
            self.bc_dim = result.bc.shape[1]
        if not told[1]:
            for key in ("fitness_max", "fitness_mean"):
                record.pop(key)
            for part in record.get("components", ()):
                part.pop("fitness_max")
        record["total_env_steps"] = total_env_steps(self.history) + record["env_steps"]
        self.history.append(record)
        self.generation += 1
        self._pending = None
        return record

    def _check_bc_width(self, width: int) -> None:
        """Refuse BCs whose update would not fit in memory, before converting them."""
        n = self.strategy.population_size
        parts = {"BCs": 3 * 8 * n * width, "update": self.strategy.loss_memory(n, width)}
        resources.check_fits(resources.MemoryEstimate(parts, {"the BCs' width": sum(parts.values())}))

    @staticmethod
    def _lengths(lengths, n: int) -> np.ndarray:
        """Episode lengths as int64, each and their sum bounded so no count wraps (a generation's
        steps, and the run's total over 2**62 / 2**63 steps, are not lengths an env gives)."""
        values = validation.real_batch("lengths", lengths, (n,), "one episode length per sample")
        bad = (values < 0) | (values != np.round(values)) | (values > MAX_LENGTH)
        if bad.any():
            raise ValueError(
                f"lengths must be non-negative whole numbers of steps, at most {MAX_LENGTH} (2**53), got {values[bad][0]:.6g}"
            )
        if values.sum() > MAX_GENERATION_STEPS:
            raise ValueError(
                f"lengths sum to {values.sum():.6g} steps, more than the {MAX_GENERATION_STEPS} a generation's "
                "record can count"
            )
        return values.astype(np.int64)

    @property
    def mean(self) -> torch.Tensor:
        """The population's mean, detached."""
        return self.population.mean.detach().clone()

    # -- state -------------------------------------------------------------------------------------
    def snapshot(self) -> dict:
        """A copy of everything a generation changes, for ``restore`` to undo a failed one."""
        return copy.deepcopy(
            {
                **self.run_state(),
                "bc_dim": self.bc_dim,
                "generation": self.generation,
                "history": len(self.history),
                "pending": self._pending,
                "asked_at": self._asked_at,
            }
        )

    def restore(self, snapshot: dict) -> None:
        self.load_run_state(snapshot)
        self.bc_dim, self.generation = snapshot["bc_dim"], snapshot["generation"]
        del self.history[snapshot["history"] :]
        self._pending, self._asked_at = snapshot["pending"], snapshot["asked_at"]

    def run_state(self, optimizer_settings: bool = False) -> dict:
        """The population, the optimizer's state (with its settings, ``optimizer_settings``, as a
        trainer's checkpoint keeps them), the RNG and the strategy's state."""
        optimizer = self.optimizer.state_dict()
        return {
            "population": self.population.state_dict(),
            "optimizer": optimizer if optimizer_settings else optimizer["state"],
            "rng": self.rng.bit_generator.state,
            "strategy_state": self.strategy.state_dict(),
        }

    def load_run_state(self, state: dict) -> None:
        """The inverse of ``run_state()``: ``state["optimizer"]`` is the per-parameter state only
        (the optimizer's settings are the strategy's)."""
        self.population.load_state_dict(state["population"])
        self.optimizer.load_state_dict(
            {"state": state["optimizer"], "param_groups": self.optimizer.state_dict()["param_groups"]}
        )
        self.rng.bit_generator.state = state["rng"]
        self.strategy.load_state_dict(state["strategy_state"] or {})

    def use_noise(self, size: int, seed: int) -> bool:
        """Rebuild the noise table as (``size``, ``seed``) if it is another; whether it was."""
        if (size, seed) == (self.noise.size, self.noise.seed):
            return False
        self.noise = NoiseTable(size, seed)
        self.population.noise = self.noise
        return True

    def state_dict(self) -> dict:
        """Everything an ask/tell run needs to go on: the population, the optimizer's
        per-parameter state (its settings are the strategy's), the RNG, the strategy's state, the
        history and the samples asked for and not yet told, if any."""
        pending = self._pending
        return {
            **self.run_state(),
            "seed": self.seed,
            "noise": {"size": self.noise.size, "seed": self.noise.seed},
            "generation": self.generation,
            "history": list(self.history),
            "bc_dim": self.bc_dim,
            "pending": None
            if pending is None
            else {
                "noise_index": pending.samples.noise_index,
                "sign": pending.samples.sign,
                "component": pending.samples.component,
                "env_seeds": pending.env_seeds,
            },
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore what ``state_dict`` returned, every field checked first (``evoes.checkpoint.fields``,
        the trainer's checks): a ``TypeError`` or ``ValueError`` naming the field, nothing changed."""
        fields.check_ask_tell(state)
        current = self.population.state_dict()
        given = state["population"]
        if set(given) != set(current) or any(given[k].shape != v.shape for k, v in current.items()):
            shapes = {k: tuple(v.shape) for k, v in current.items()}
            raise ValueError(
                f"the field 'state.population' must hold tensors of shapes {shapes}, "
                f"got { ({k: tuple(v.shape) for k, v in given.items()}) }"
            )
        if state["noise"] != {"size": self.noise.size, "seed": self.noise.seed}:
            raise ValueError(
                f"the field 'state.noise' {state['noise']} is not this one's (seed {self.seed}: {self.noise.seed})"
            )
        fields.check_optimizer_state(
            state["optimizer"], self.strategy, self.population.parameters(), state["generation"], "state.optimizer"
        )
        pending = state["pending"]
        if pending is not None:
            fields.check_pending(pending, self.population, self.strategy.population_size)
        self.load_run_state(state)
        self.generation = int(state["generation"])
        self.history = list(state["history"])
        self.bc_dim = state["bc_dim"]
        self._pending = (
            None
            if pending is None
            else Draw(
                Samples(
                    *(
                        np.asarray(pending[k]).astype(np.float32 if k == "sign" else np.int64)
                        for k in ("noise_index", "sign", "component", "env_seeds")
                    )
                ),
                np.zeros(len(pending["env_seeds"]), dtype=bool),
            )
        )
        self._asked_at = time.perf_counter()

    def save(self, path: str | os.PathLike) -> None:
        """Save atomically in evoes' checkpoint container (data only, never pickles; the strategy by
        its registered name and hyperparameters); ``AskTell.load`` goes on bit for bit on the same machine."""
        path = validation.path("path", path)
        if not all(torch.isfinite(p).all() for p in self.population.parameters()):
            raise ValueError(f"refusing to save to {os.fspath(path)}: the population mean is not finite")
        description = {
            "format": checkpoint.ASK_TELL_FORMAT,
            "version": VERSION,
            "strategy": strategy_spec(self.strategy),
        }
        checkpoint.save_data(path, description, self.state_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "AskTell":
        """The ``AskTell`` saved at ``path``; nothing in the file is run (the strategy is rebuilt
        from the registry). Every field is checked as ``Trainer.load`` checks a trainer's, before
        anything is allocated from it.

        Raises:
            CheckpointError: a file that does not fit, naming the file and the field.
            InsufficientMemoryError: a file describing more than this machine's memory, naming both.
        """
        path = validation.path("path", path)
        description, state = checkpoint.load_data(path, checkpoint.ASK_TELL_FORMAT, VERSION)
        try:
            fields.check_ask_tell(state)
            spec = description.get("strategy")
            if not isinstance(spec, dict) or "pickled" in spec:
                raise TypeError(
                    f"the field 'strategy' must be a registered strategy's name and hyperparameters, got {spec!r:.200}"
                )
            strategy = checkpoint.rebuilt(spec, build_strategy, "strategy")
        except (TypeError, ValueError) as error:
            raise checkpoint.CheckpointError(path, str(error)) from None
        means = next(iter(state["population"].values()))
        try:
            es = cls(
                strategy,
                means[0] if strategy.requires_source else means,
                seed=state["seed"],
                noise_table_size=state["noise"]["size"],
            )
        except InsufficientMemoryError as error:
            raise InsufficientMemoryError(
                f"{os.fspath(path)}: the run it describes (the field 'state.noise.size' {state['noise']['size']}, "
                f"'strategy' population_size {strategy.population_size}, 'state.population' {tuple(means.shape)}) "
                f"does not fit: {error}"
            ) from None
        except (TypeError, ValueError) as error:
            raise checkpoint.CheckpointError(
                path, f"the fields 'strategy' and 'state.population' do not build an AskTell: {error}"
            ) from None
        try:
            es.load_state_dict(state)
        except (TypeError, ValueError) as error:
            raise checkpoint.CheckpointError(path, str(error)) from None
        return es


def initial_means(strategy: Strategy, init_params) -> torch.Tensor:
    """``init_params`` as (K, P) float32 rows: one for a Gaussian (or a GMMSplit, which seeds its
    components from it), one per component for a GMM."""
    shape = np.shape(init_params.detach() if hasattr(init_params, "detach") else init_params)
    values = validation.float32_values("init_params", init_params)
    components = 1 if strategy.requires_source else strategy.components
    rows = shape[0] if len(shape) == 2 else 1
    if len(shape) not in (1, 2) or rows != components or values.size == 0:
        wanted = "(P,)" if components == 1 else f"({components}, P), one mean per component"
        raise ValueError(f"init_params must have shape {wanted} for {type(strategy).__name__}, got shape {shape}")
    return torch.from_numpy(values.astype(np.float32).reshape(rows, -1))
