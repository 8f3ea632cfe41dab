"""Callbacks for ``Trainer.fit``, as stable-baselines3 users know them.

``fit(callback=...)`` takes a ``Callback``, a list of them, or a plain function
``callback(trainer, record)`` (called after the record is logged and the checkpoint saved, as
before). A ``Callback``'s ``on_generation_end`` runs earlier, right after the generation, so what
it adds to the record (``eval/...`` keys) is in the history, the logs and the checkpoint, and it
can stop the run by returning ``False``. Built-ins: ``EvalCallback``, ``CheckpointCallback`` and
``StopOnThreshold``.
"""

import dataclasses
import math
import os
import re

import numpy as np

from evoes import checkpoint, generation, validation
from evoes.backends.rollout_worker import RolloutWorker
from evoes.behaviors import get_behavior
from evoes.engines import execution_plan
from evoes.envs.resolve import resolve_env
from evoes.evaluation import EvaluationRequest, blocks
from evoes.policies import make_policy
from evoes.populations import Samples


class Callback:
    """Hooks into ``fit``: ``on_run_start(trainer)`` before the first generation,
    ``on_generation_end(trainer, record)`` after each (return ``False`` to stop the run: its last
    record's ``stopped_by`` is then ``"callback"``) and ``on_run_end(trainer)`` once it stops
    (not when a generation raised)."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "__init__" in vars(cls):
            cls.__init__ = validation.keyword_hints(cls.__init__)

    def on_run_start(self, trainer) -> None:
        pass

    def on_generation_end(self, trainer, record: dict) -> bool | None:
        return None

    def on_run_end(self, trainer) -> None:
        pass


class CallbackList(Callback):
    """Several callbacks, called in order; the run stops if any of them says so (all are called)."""

    def __init__(self, callbacks):
        self.callbacks = list(callbacks)

    def on_run_start(self, trainer) -> None:
        for callback in self.callbacks:
            callback.on_run_start(trainer)

    def on_generation_end(self, trainer, record: dict) -> bool:
        answers = [callback.on_generation_end(trainer, record) for callback in self.callbacks]
        return not any(answer is False for answer in answers)

    def on_run_end(self, trainer) -> None:
        for callback in self.callbacks:
            callback.on_run_end(trainer)


def as_callbacks(callback):
    """``fit``'s ``callback`` argument as (a ``CallbackList``, a plain function or ``None``)."""
    if callback is None:
        return CallbackList([]), None
    if isinstance(callback, Callback):
        return CallbackList([callback]), None
    if isinstance(callback, (list, tuple)):
        for i, item in enumerate(callback):
            if not isinstance(item, Callback):
                raise TypeError(f"callback[{i}] must be an evoes.callbacks.Callback, got {item!r} ({type(item).__name__}); "
                                "pass a plain function as callback= on its own, or subclass Callback")
        return CallbackList(callback), None
    if callable(callback):
        return CallbackList([]), callback
    raise TypeError(f"callback must be a callable of (trainer, record), an evoes.callbacks.Callback or a list of them, "
                    f"got {callback!r} ({type(callback).__name__})")


def record_value(record: dict, key: str) -> float | None:
    """The number under ``key`` in a record (``"bc_max/0"`` indexes a list), or ``None`` if the
    record lacks it. A plain key (no ``/``) that no record has is refused with the known keys."""
    value = record.get(key)
    if value is None:
        name, _, index = key.rpartition("/")
        if name in record and isinstance(record[name], list) and index.isdigit() and int(index) < len(record[name]):
            value = record[name][int(index)]
        elif "/" not in key:
            raise ValueError(f"the record has no key {key!r}{validation.suggestion(key, record)} (keys: {', '.join(record)})")
        else:
            return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"record key {key!r} holds {value!r}, not a number; name one of its values, such as '{key}/0'")
    return float(value)


def _key(name: str, value) -> str:
    if not isinstance(value, str) or not value:
        raise TypeError(f"{name} must be a record key (a non-empty str), got {value!r} ({type(value).__name__})")
    return value


class EvalCallback(Callback):
    """Every ``every`` generations, evaluates the population's mean (each component's mean for a
    mixture) for ``episodes`` episodes on ``eval_env`` (an id, instance or factory, like ``env``),
    and ``samples`` fresh samples of the population for as many episodes each. Adds
    ``eval/return_mean``, ``eval/return_std``, ``eval/length_mean``, ``eval/bc_mean`` and
    ``eval/bc_std`` (and the same under ``eval/samples/``) to the record, so they are in the
    history, ``progress.csv`` and TensorBoard.

    Deterministic and apart from training: episodes are seeded from ``seed`` and the generation
    (each policy sees the same ``episodes`` seeds), samples come from their own RNG, the
    observation statistics are read, never updated, and the rollouts run in this process with
    their own envs, so a run with this callback is the run without it, bit for bit.
    """

    def __init__(self, eval_env, *, every: int = 1, episodes: int = 5, samples: int = 0, seed: int = 0,
                 horizon: int | None = None, env_kwargs: dict | None = None):
        self.eval_env = eval_env
        self.every = validation.positive_int("every", every)
        self.episodes = validation.positive_int("episodes", episodes)
        self.samples = validation.non_negative_int("samples", samples)
        self.seed = validation.non_negative_int("seed", seed)
        self.horizon = validation.optional(validation.positive_int, "horizon", horizon)
        self.env_kwargs = validation.optional(validation.mapping, "env_kwargs", env_kwargs)
        self.resolved = resolve_env(eval_env, self.env_kwargs)
        self.worker = None
        self.last = None

    def on_run_start(self, trainer) -> None:
        resolved = self.resolved
        probe = resolved.probe()
        try:
            make_policy(trainer.policy, probe.observation_space, probe.action_space)
            name = resolved.name(probe)
            plan = execution_plan(resolved, probe, "auto", trainer.block_size)
        finally:
            if resolved.instance is None:
                probe.close()
        factory = resolved.factory
        if factory is None:
            instance = resolved.instance
            factory = lambda: instance  # noqa: E731 - the only env an instance gives
        spec = dataclasses.replace(
            trainer._spec(), env_factory=factory, env_name=f"{name} (evaluation)", fitness=get_behavior("episode_return"),
            fitness_name="episode_return", horizon=self.horizon or trainer.horizon,
            block_size=plan.block_size, engine=plan.engine,
        )
        self.worker = RolloutWorker(spec, plan.envs, noise=trainer.noise)

    def on_generation_end(self, trainer, record: dict) -> None:
        if (record["generation"] + 1) % self.every == 0:
            record.update(self.evaluate(trainer, record["generation"]))

    def evaluate(self, trainer, at: int) -> dict:
        """The ``eval/`` values of the current population, seeded by generation ``at``."""
        if self.worker is None:
            self.on_run_start(trainer)
        return self._evaluate(trainer, at)

    def on_run_end(self, trainer) -> None:
        if self.worker is not None and self.resolved.instance is None:
            self.worker.close()
        self.worker = None

    def _evaluate(self, trainer, at: int) -> dict:
        population = trainer.population
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(at,)))
        seeds = rng.integers(0, 2**31 - 1, self.episodes)
        centers = population.centers()
        means = Samples(np.zeros(len(centers), dtype=np.int64), np.zeros(len(centers), dtype=np.float32), np.arange(len(centers)))
        values = self._run(trainer, at, centers, 0.0, means, seeds, "eval")
        if self.samples:
            samples = generation.sample(population, self.samples, rng)
            values.update(self._run(trainer, at, centers, population.sigma, samples, seeds, "eval/samples"))
        return values

    def _run(self, trainer, at, centers, sigma, samples, seeds, prefix) -> dict:
        """Each of ``samples`` for every seed in ``seeds``; their mean and spread under ``prefix/``."""
        repeated = samples.subset(np.repeat(np.arange(len(samples)), len(seeds)))
        env_seeds = np.tile(seeds, len(samples))
        obs_mean, obs_std = trainer.obs_stats.snapshot()
        request = EvaluationRequest(at, centers, sigma, repeated, env_seeds, np.zeros(len(env_seeds), dtype=bool),
                                    obs_mean, obs_std, trainer.obs_stats.clip)
        result = self.worker.evaluate(request, blocks(len(env_seeds), self.worker.spec.block_size))
        self.last = result
        return {
            f"{prefix}/return_mean": float(result.fitness.mean()),
            f"{prefix}/return_std": float(result.fitness.std()),
            f"{prefix}/length_mean": float(result.length.mean()),
            f"{prefix}/bc_mean": result.bc.mean(axis=0).tolist(),
            f"{prefix}/bc_std": result.bc.std(axis=0).tolist(),
            f"{prefix}/env_steps": int(result.length.sum()),
        }


class CheckpointCallback(Callback):
    """Every ``every`` generations, saves the trainer to ``directory/{prefix}_gen_{G}.ckpt`` (G:
    the generations trained), keeping the newest ``keep_last`` such files (``None``: all); and
    whenever ``record[best_key]`` beats every earlier value (``best_mode="max"`` or ``"min"``),
    to ``directory/{prefix}_best.ckpt``. A key that only some records carry (``eval/...``) is
    compared where present. Checks the directory and that the trainer can be saved before the
    first generation."""

    def __init__(self, directory, *, every: int = 1, keep_last: int | None = 3, best_key: str | None = "fitness_max",
                 best_mode: str = "max", prefix: str = "checkpoint", allow_pickle: bool = False):
        self.directory = validation.path("directory", directory)
        self.every = validation.positive_int("every", every)
        self.keep_last = validation.optional(validation.positive_int, "keep_last", keep_last)
        self.best_key = None if best_key is None else _key("best_key", best_key)
        self.best_mode = validation.one_of("best_mode", best_mode, ("max", "min"))
        self.prefix = _key("prefix", prefix)
        if os.sep in self.prefix or not re.fullmatch(r"[\w.-]+", self.prefix):
            raise ValueError(f"prefix must be a plain file-name part (letters, digits, '_', '-', '.'), got {prefix!r}")
        self.allow_pickle = validation.boolean("allow_pickle", allow_pickle)
        self.best = None

    @property
    def best_path(self) -> str:
        return os.path.join(self.directory, f"{self.prefix}_best.ckpt")

    def path(self, generations: int) -> str:
        return os.path.join(self.directory, f"{self.prefix}_gen_{generations:06d}.ckpt")

    def saved(self) -> list[str]:
        """The periodic checkpoints in the directory, oldest first."""
        if not os.path.isdir(self.directory):
            return []
        pattern = re.compile(rf"{re.escape(self.prefix)}_gen_(\d+)\.ckpt")
        found = [(int(m.group(1)), name) for name in os.listdir(self.directory) if (m := pattern.fullmatch(name))]
        return [os.path.join(self.directory, name) for _, name in sorted(found)]

    def on_run_start(self, trainer) -> None:
        checkpoint.check_path(self.best_path)
        checkpoint.encode(trainer.state_dict(), allow_pickle=self.allow_pickle)
        self.best = None
        if self.best_key is not None and os.path.exists(self.best_path):
            values = [v for r in trainer.history if (v := record_value(r, self.best_key)) is not None]
            self.best = (max if self.best_mode == "max" else min)(values) if values else None

    def on_generation_end(self, trainer, record: dict) -> None:
        if trainer.generation % self.every == 0:
            trainer.save(self.path(trainer.generation), allow_pickle=self.allow_pickle)
            if self.keep_last is not None:
                for old in self.saved()[: -self.keep_last]:
                    os.unlink(old)
        value = record_value(record, self.best_key) if self.best_key is not None else None
        if value is not None and (self.best is None or (value > self.best if self.best_mode == "max" else value < self.best)):
            trainer.save(self.best_path, allow_pickle=self.allow_pickle)
            self.best = value


class StopOnThreshold(Callback):
    """Stops the run once ``record[key]`` reaches ``threshold`` (``>=``; ``<=`` with
    ``below=True``): SB3's ``StopTrainingOnRewardThreshold`` for any record key, such as
    ``"fitness_max"``, ``"eval/return_mean"`` or ``"bc_max/0"``."""

    def __init__(self, key: str, threshold: float, *, below: bool = False):
        self.key = _key("key", key)
        self.threshold = validation.real("threshold", threshold)
        self.below = validation.boolean("below", below)

    def on_generation_end(self, trainer, record: dict) -> bool:
        value = record_value(record, self.key)
        if value is None or math.isnan(value):
            return True
        return not (value <= self.threshold if self.below else value >= self.threshold)
