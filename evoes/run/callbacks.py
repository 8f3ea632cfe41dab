"""Callbacks for ``Trainer.fit``, as stable-baselines3 users know them.

``fit(callback=...)`` takes a ``Callback``, a list of them, or a plain function
``callback(trainer, record)``, which becomes a ``FunctionCallback`` (stable-baselines3's
``ConvertCallback``). Every ``on_generation_end`` runs at one point: right after the generation,
before its record is logged and the checkpoint saved, so what a callback adds to the record
(``eval/...`` keys) is in the history, the logs and the checkpoint, and a ``Callback`` can stop
the run by returning ``False``. Built-ins: ``EvalCallback``, ``CheckpointCallback`` and
``StopOnThreshold``.
"""

import dataclasses
import hashlib
import json
import math
import os
from typing import Any
import re

import numpy as np

from evoes.util.validation import quoted
from evoes.util import user_code
from evoes import checkpoint
from evoes.util import validation
from evoes.search.seeds import evaluation_rng
from evoes.backends.rollout_worker import RolloutWorker
from evoes.behaviors import get_behavior
from evoes.engines import planned
from evoes.envs.resolve import resolve_env
from evoes.rollouts.messages import EvaluationRequest, blocks
from evoes.outputs.metrics import BC_KEYS, RECORD_KEYS
from evoes.policies import make_policy
from evoes.populations import Samples


class Callback:
    """Hooks into ``fit``: ``on_run_start(trainer)`` before the first generation,
    ``on_generation_end(trainer, record)`` after each (return ``False`` to stop the run: its last
    record's ``stopped_by`` is then ``"callback"``; ``True`` or ``None`` to go on) and
    ``on_run_end(trainer)`` once it stops (not when a generation raised). An exception a hook
    raises is a ``UserCodeError`` naming the callback and the hook.

    ``keys_read()`` names the record keys a callback reads and ``keys_added()`` those it adds
    (``eval/...``): each key read is checked before the first generation against the record's
    keys and the keys added, so that a misspelt key fails at once rather than never firing."""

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

    def keys_read(self) -> tuple[str, ...]:
        return ()

    def keys_added(self) -> tuple[str, ...]:
        return ()


class CallbackList(Callback):
    """Several callbacks, called in order; the run stops if any of them says so (all are called)."""

    def __init__(self, callbacks):
        self.callbacks = list(callbacks)

    def check_keys(self, trainer) -> None:
        """Refuse, before the first generation, a key a callback reads that no record will have."""
        added = {key for callback in self.callbacks for key in callback.keys_added()}
        for callback in self.callbacks:
            for key in callback.keys_read():
                check_key(trainer, key, added, type(callback).__name__)

    def on_run_start(self, trainer) -> None:
        for callback in self.callbacks:
            _hook(callback, "on_run_start", trainer)

    def on_generation_end(self, trainer, record: dict) -> bool:
        go_on = True
        when = f" after generation {record['generation']}"
        for callback in self.callbacks:
            answer = _hook(callback, "on_generation_end", trainer, record, when=when)
            go_on = _answer(callback, answer, when) and go_on
        return go_on

    def on_run_end(self, trainer) -> None:
        for callback in self.callbacks:
            _hook(callback, "on_run_end", trainer)


def _hook(callback: Callback, hook: str, trainer, *args, when: str = ""):
    """``callback.hook(trainer, *args)``; an exception from a callback of the user's (a subclass
    defined outside evoes) comes back as a ``UserCodeError`` naming it and the hook."""
    method = getattr(callback, hook)
    if type(callback).__module__.split(".")[0] == "evoes":
        return method(trainer, *args)
    return user_code.call("callback", method, trainer, *args, when=when, name=f"'{type(callback).__qualname__}.{hook}'")


def _answer(callback: Callback, answer, when: str) -> bool:
    """Whether ``on_generation_end``'s answer says to go on: ``None`` or a bool (numpy's too)."""
    if answer is None:
        return True
    if isinstance(answer, (bool, np.bool_)):
        return bool(answer)
    raise TypeError(
        f"callback '{type(callback).__qualname__}.on_generation_end' must return True, False or None, got "
        f"{quoted(answer)} ({type(answer).__name__}){when}"
    )


def function_answer(function, answer, when: str) -> None:
    """Refuse what a plain function callback returns unless it is ``None`` (or ``True``): it
    cannot stop the run, and a ``False`` is not lost silently."""
    name = user_code.describe_callable(function)
    if answer is None or (isinstance(answer, (bool, np.bool_)) and answer):
        return
    if isinstance(answer, (bool, np.bool_)):
        raise ValueError(
            f"callback {name} returned False{when}, but a plain function cannot stop the run: return None, "
            f"or subclass evoes.run.callbacks.Callback and return False from its on_generation_end"
        )
    raise TypeError(f"callback {name} must return None, got {quoted(answer)} ({type(answer).__name__}){when}")


class FunctionCallback(Callback):
    """A plain function ``callback(trainer, record)`` as a ``Callback``: called from
    ``on_generation_end`` with the record, where it may read and add keys; it returns ``None`` (or
    ``True``), anything else being refused by ``function_answer``. An exception it raises is a
    ``UserCodeError`` naming the function."""

    def __init__(self, function):
        self.function = function

    def on_generation_end(self, trainer, record: dict) -> None:
        when = f" after generation {record['generation']}"
        function_answer(self.function, user_code.call("callback", self.function, trainer, record, when=when), when)


def as_callbacks(callback) -> CallbackList:
    """``fit``'s ``callback`` argument as a ``CallbackList`` (a plain function wrapped in a ``FunctionCallback``)."""
    if callback is None:
        return CallbackList([])
    if isinstance(callback, Callback):
        return CallbackList([callback])
    if isinstance(callback, (list, tuple)):
        for i, item in enumerate(callback):
            if not isinstance(item, Callback):
                raise TypeError(
                    f"callback[{i}] must be an evoes.run.callbacks.Callback, got {item!r} ({type(item).__name__}); "
                    "pass a plain function as callback= on its own, or subclass Callback"
                )
        return CallbackList(callback)
    if callable(callback):
        return CallbackList([FunctionCallback(callback)])
    raise TypeError(
        f"callback must be a callable of (trainer, record), an evoes.run.callbacks.Callback or a list of them, "
        f"got {callback!r} ({type(callback).__name__})"
    )


def check_key(trainer, key: str, added: set, who: str) -> None:
    """Refuse ``key`` unless the records of ``trainer``'s run will have it: a key of every record
    (``metrics.RECORD_KEYS``), one of a list such as ``"bc_max/0"`` (its index checked against the
    behaviour's width where known, else at the first record), or one a callback adds."""
    lists = set(BC_KEYS) | {k for k in added if k.startswith("eval/") and k.rsplit("/", 1)[-1].startswith("bc_")}
    known = [*RECORD_KEYS, *(["components"] if trainer.population.components > 1 else []), *sorted(added)]
    if key in lists:
        raise TypeError(
            f"{who}: record key {key!r} holds a list of values, not a number; name one of its values, such as '{key}/0'"
        )
    if key in known:
        return
    name, _, index = key.rpartition("/")
    if name in lists and index.isdigit():
        n = (
            trainer.behavior_width() if name.rsplit("/", 1)[-1] in BC_KEYS else None
        )  # eval/bc_mean too: the run's behaviour
        if n is not None and int(index) >= n:
            raise ValueError(
                f"{who}: record key {key!r} names entry {index} of {name}, but the run's behaviour returns {n} "
                f"value{'s' if n != 1 else ''} ({name}/0 to {name}/{n - 1})"
            )
        return
    raise ValueError(
        f"{who}: the records of this run have no key {key!r}{validation.suggestion(key, known)} "
        f"(keys: {', '.join(known)}; a list's values are 'bc_max/0' and so on)"
    )


def record_value(record: dict, key: str) -> float | None:
    """The number under ``key`` in a record (``"bc_max/0"`` indexes a list), or ``None`` if the
    record lacks it (a key only some records carry). A plain key (no ``/``) that the record lacks,
    or an index past a list's end, is refused with what the record has."""
    value = record.get(key)
    if value is None:
        name, _, index = key.rpartition("/")
        if name in record and isinstance(record[name], list) and index.isdigit():
            if int(index) >= len(record[name]):
                raise ValueError(
                    f"record key {key!r} names entry {index} of {name}, which has {len(record[name])} "
                    f"(entries {name}/0 to {name}/{len(record[name]) - 1})"
                )
            value = record[name][int(index)]
        elif "/" not in key:
            raise ValueError(
                f"the record has no key {key!r}{validation.suggestion(key, record)} (keys: {', '.join(record)})"
            )
        else:
            return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(
            f"record key {key!r} holds {quoted(value)}, not a number; name one of its values, such as '{key}/0'"
        )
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

    Args:
        eval_env: the env to evaluate on: an id, an instance or a factory.
        every: evaluate at the generations that are multiples of this.
        episodes: episodes per policy evaluated.
        samples: fresh samples of the population evaluated beside its mean (0: the mean only).
        seed: the episodes' and samples' seed.
        horizon: the episodes' length (the trainer's by default).
        env_kwargs: passed to ``gymnasium.make`` with an env id.

    Raises:
        TypeError, ValueError: a bad argument, when built; an env the policy does not fit,
            before the first generation.
    """

    def __init__(
        self,
        eval_env: Any,
        *,
        every: int = 1,
        episodes: int = 5,
        samples: int = 0,
        seed: int = 0,
        horizon: int | None = None,
        env_kwargs: dict | None = None,
    ):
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
        evaluated = planned(
            self.resolved,
            "auto",
            trainer.block_size,
            check=lambda probe, name: make_policy(trainer.policy, probe.observation_space, probe.action_space),
        )
        plan = evaluated.plan
        spec = dataclasses.replace(
            trainer.worker_spec(),
            env_factory=evaluated.factory,
            env_name=f"{evaluated.name} (evaluation)",
            fitness=get_behavior("episode_return"),
            fitness_name="episode_return",
            horizon=self.horizon or trainer.horizon,
            block_size=plan.block_size,
            engine=plan.engine,
        )
        self.worker = RolloutWorker(spec, plan.envs, noise=trainer.noise)

    def keys_added(self) -> tuple[str, ...]:
        names = ("return_mean", "return_std", "length_mean", "bc_mean", "bc_std", "env_steps")
        prefixes = ("eval", "eval/samples") if self.samples else ("eval",)
        return tuple(f"{prefix}/{name}" for prefix in prefixes for name in names)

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
        rng = evaluation_rng(self.seed, at)
        seeds = rng.integers(0, 2**31 - 1, self.episodes)
        centers = population.centers()
        means = Samples(
            np.zeros(len(centers), dtype=np.int64), np.zeros(len(centers), dtype=np.float32), np.arange(len(centers))
        )
        values = self._run(trainer, at, centers, 0.0, means, seeds, "eval")
        if self.samples:
            samples = population.sample_exactly(self.samples, rng)
            values.update(self._run(trainer, at, centers, population.sigma, samples, seeds, "eval/samples"))
        return values

    def _run(self, trainer, at, centers, sigma, samples, seeds, prefix) -> dict:
        """Each of ``samples`` for every seed in ``seeds``; their mean and spread under ``prefix/``."""
        repeated = samples.subset(np.repeat(np.arange(len(samples)), len(seeds)))
        env_seeds = np.tile(seeds, len(samples))
        request = EvaluationRequest(
            at,
            centers,
            sigma,
            repeated,
            env_seeds,
            np.zeros(len(env_seeds), dtype=bool),
            trainer.obs_stats.normalization(),
        )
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


def run_id(trainer) -> str | None:
    """A name for the run ``trainer`` is part of, the same after a save and a resume: a digest of
    its first record's own values (they include that generation's wall time, so no two runs share
    it); ``None`` before the run's first generation."""
    if not trainer.history:
        return None
    first = {key: trainer.history[0].get(key) for key in RECORD_KEYS if key not in ("total_env_steps", "workers_lost")}
    return hashlib.sha256(json.dumps(first, sort_keys=True, default=repr).encode()).hexdigest()[:16]


class CheckpointCallback(Callback):
    """Every ``every`` generations, saves the trainer to ``directory/{prefix}_gen_{G}.ckpt`` (G:
    the generations trained), keeping the newest ``keep_last`` such files (``None``: all); and
    whenever ``record[best_key]`` beats every earlier value (``best_mode="max"`` or ``"min"``),
    to ``directory/{prefix}_best.ckpt``. A key that only some records carry (``eval/...``) is
    compared where present. Checks the directory, the key and that the trainer can be saved
    before the first generation.

    The run each file belongs to (``run_id``) is kept in ``directory/{prefix}_runs.json``: the
    newest files kept are this run's own, and a file of another run (or of no known run) is
    never deleted nor overwritten: a directory that holds such files under the same prefix is
    refused before the first generation.

    Args:
        directory: where the files go.
        every: save at the generations that are multiples of this.
        keep_last: how many of the newest periodic files to keep (``None``: all).
        best_key: the record key whose best value is kept as ``{prefix}_best.ckpt`` (``None``: none).
        best_mode: ``"max"`` or ``"min"``: which value of ``best_key`` is best.
        prefix: the files' name prefix.
        allow_pickle: let the files pickle objects that are not registered.
    """

    def __init__(
        self,
        directory: str | os.PathLike,
        *,
        every: int = 1,
        keep_last: int | None = 3,
        best_key: str | None = "fitness_max",
        best_mode: str = "max",
        prefix: str = "checkpoint",
        allow_pickle: bool = False,
    ):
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

    @property
    def manifest_path(self) -> str:
        return os.path.join(self.directory, f"{self.prefix}_runs.json")

    def path(self, generations: int) -> str:
        return os.path.join(self.directory, f"{self.prefix}_gen_{generations:06d}.ckpt")

    def saved(self) -> list[str]:
        """The periodic checkpoints in the directory, oldest first (whichever run wrote them)."""
        if not os.path.isdir(self.directory):
            return []
        pattern = re.compile(rf"{re.escape(self.prefix)}_gen_(\d+)\.ckpt")
        found = [(int(m.group(1)), name) for name in os.listdir(self.directory) if (m := pattern.fullmatch(name))]
        return [os.path.join(self.directory, name) for _, name in sorted(found)]

    def keys_read(self) -> tuple[str, ...]:
        return () if self.best_key is None else (self.best_key,)

    def owners(self) -> dict[str, str]:
        """File name → the ``run_id`` of the run that wrote it, as the manifest says."""
        if not os.path.exists(self.manifest_path):
            return {}
        try:
            with open(self.manifest_path, encoding="utf-8") as handle:
                owners = json.loads(handle.read(1 << 20)).get("files")
        except (OSError, ValueError, AttributeError) as error:
            raise ValueError(
                f"{self.manifest_path}: not a manifest of CheckpointCallback ({error}); it names the run "
                f"of each checkpoint there: move the directory's checkpoints aside or pass another prefix"
            ) from None
        if not isinstance(owners, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in owners.items()
        ):
            raise ValueError(f"{self.manifest_path}: its 'files' must map file names to run ids")
        return owners

    def _write_owners(self, owners: dict) -> None:
        temporary = f"{self.manifest_path}.tmp"
        with open(temporary, "w", encoding="utf-8") as handle:
            json.dump({"files": owners}, handle, indent=1, sort_keys=True)
        os.replace(temporary, self.manifest_path)

    def _foreign(self, trainer, names) -> list[str]:
        """Those of ``names`` in the directory that this run did not write."""
        ours, owners = run_id(trainer), self.owners()
        present = [name for name in names if os.path.exists(os.path.join(self.directory, name))]
        return [name for name in present if ours is None or owners.get(name) != ours]

    def on_run_start(self, trainer) -> None:
        checkpoint.check_path(self.best_path)
        checkpoint.encode(trainer.state_dict(), allow_pickle=self.allow_pickle)
        foreign = self._foreign(
            trainer, [os.path.basename(p) for p in self.saved()] + [os.path.basename(self.best_path)]
        )
        if foreign:
            shown = ", ".join(foreign[:4]) + (f" and {len(foreign) - 4} more" if len(foreign) > 4 else "")
            raise ValueError(
                f"CheckpointCallback directory {self.directory} holds {shown}, which this run did not write "
                f"({os.path.basename(self.manifest_path)} names the run of each file): it never overwrites nor "
                f"deletes another run's checkpoints; pass a directory or a prefix of this run's own"
            )
        self.best = None
        if self.best_key is not None and os.path.exists(self.best_path):
            values = [v for r in trainer.history if (v := record_value(r, self.best_key)) is not None]
            self.best = (max if self.best_mode == "max" else min)(values) if values else None

    def _save(self, trainer, path: str) -> None:
        """Save to ``path`` as this run's, refusing a file another run wrote there since the start."""
        name = os.path.basename(path)
        if self._foreign(trainer, [name]):
            raise ValueError(
                f"CheckpointCallback: {path} was written by another run while this one ran; it is left as it "
                f"is: pass a directory or a prefix of this run's own"
            )
        trainer.save(path, allow_pickle=self.allow_pickle)
        owners = self.owners()
        owners[name] = run_id(trainer)
        self._write_owners(owners)

    def _prune(self, trainer) -> None:
        """Delete this run's periodic checkpoints but the newest ``keep_last``."""
        ours, owners = run_id(trainer), self.owners()
        mine = [p for p in self.saved() if owners.get(os.path.basename(p)) == ours]
        for old in mine[: -self.keep_last]:
            os.unlink(old)
            owners.pop(os.path.basename(old), None)
        self._write_owners(owners)

    def on_generation_end(self, trainer, record: dict) -> None:
        if trainer.generation % self.every == 0:
            self._save(trainer, self.path(trainer.generation))
            if self.keep_last is not None:
                self._prune(trainer)
        value = record_value(record, self.best_key) if self.best_key is not None else None
        if value is not None and (
            self.best is None or (value > self.best if self.best_mode == "max" else value < self.best)
        ):
            self._save(trainer, self.best_path)
            self.best = value


class StopOnThreshold(Callback):
    """Stops the run once ``record[key]`` reaches ``threshold`` (``>=``; ``<=`` with
    ``below=True``): SB3's ``StopTrainingOnRewardThreshold`` for any record key, such as
    ``"fitness_max"``, ``"eval/return_mean"`` or ``"bc_max/0"``.

    Args:
        key: the record key, checked against the record's keys before the first generation.
        threshold: the value that stops the run.
        below: stop once the value falls to ``threshold`` or below instead.
    """

    def __init__(self, key: str, threshold: float, *, below: bool = False):
        self.key = _key("key", key)
        self.threshold = validation.real("threshold", threshold)
        self.below = validation.boolean("below", below)

    def keys_read(self) -> tuple[str, ...]:
        return (self.key,)

    def on_generation_end(self, trainer, record: dict) -> bool:
        value = record_value(record, self.key)
        if value is None or math.isnan(value):
            return True
        return not (value <= self.threshold if self.below else value >= self.threshold)
