"""A run: the search state (``AskTell``) composed with an evaluator (env, policy, engine, backend,
observation statistics), one generation at a time (ask → evaluate → tell); ``fit``'s loop around
it is ``evoes.run.fit_loop``."""

import copy
import dataclasses
import inspect
import os
import warnings
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

from evoes import checkpoint
from evoes.run import fit_loop, initialization, resources, run_config, run_folder
from evoes.outputs import mean_policy
from evoes.rollouts import result_checks
from evoes.util import validation
from evoes.backends import Backend, make_backend
from evoes.behaviors import get_behavior, width as declared_width
from evoes.run.budget import Budget
from evoes.engines import execution_plan, rebuilt
from evoes.envs.resolve import resolve_env
from evoes.outputs.metrics import with_totals
from evoes.checkpoint import fields
from evoes.util.errors import InsufficientMemoryError
from evoes.search.noise_table import NoiseTable, table_size
from evoes.search import gradient_step, seeds
from evoes.search.ask_tell import AskTell
from evoes.search.observation_stats import ObservationStatistics
from evoes.policies import make_policy
from evoes.run.run_config import Execution, RunConfig
from evoes.util.threads import driver_threads
from evoes.rollouts.messages import EvaluationRequest, WorkerSpec
from evoes.strategies import Strategy, as_strategy
from evoes.rollouts.trajectory import check_declarations


class Trainer:
    """Train a population with a strategy on a Gymnasium env: ``Trainer(strategy, env).fit()``.

    ``strategy`` is a ``Strategy`` or a registered name; ``env`` a Gymnasium id (evoes presets
    included), an env instance (evaluated in this process) or a factory. The keyword settings are
    declared in ``evoes.run.run_config``: ``RunConfig``'s fix what the run computes (policy, behaviour,
    seed, starting point, horizon, observation statistics, noise table, blocks) and are saved with
    it; ``Execution``'s say how it runs (backend, workers, Ray, timeouts, engine) and never change
    a result: the same ``seed`` gives the same run whatever the backend, engine and workers.
    """

    def __init__(self, strategy: Strategy | str, env, **settings):
        strategy = as_strategy(strategy)
        config, execution = run_config.split(settings)
        if config.init_from is not None and config.init_params is not None:
            raise ValueError("pass init_params or init_from, not both")
        if config.init_from is None and strategy.requires_source:
            raise ValueError(f"{type(strategy).__name__} starts from a trained population: pass init_from=")
        source = initialization.source(config.init_from) if config.init_from is not None else None
        policy = config.policy if config.policy is not None or source is None else source["policy"]
        self._set_up(strategy, env, config, execution, policy)
        preset_params = self.preset.init_params if self.preset is not None and policy is None else None
        init = initialization.start(
            self.policy, source, config.init_params, preset_params, seeds.streams(self.seed).init_rng
        )
        self.search = AskTell.starting_at(
            strategy,
            self.seed,
            self.config.noise_table_size,
            init,
            initializer=lambda k: initialization.component_params(self.policy, self.seed, k),
            source_sigma=source["sigma"] if source else None,
        )
        if source is not None:
            self.obs_stats.load_state_dict(source["obs_stats"])

    def _set_up(self, strategy: Strategy, env, config: RunConfig, execution: Execution, policy) -> None:
        """What a new run and a restored one share: the env, policy, behaviour, execution plan and
        backend, observation statistics and settings; everything but the search state."""
        self._strategy = strategy
        self.search: AskTell | None = None
        if config.env_kwargs and not isinstance(env, str):
            raise ValueError(f"env_kwargs are passed to gymnasium.make and need an env id, got env={env!r}")
        self.seed = config.seed
        resolved = rebuilt(resolve_env(env, dict(config.env_kwargs or {})), execution.engine)
        self.env_kwargs = resolved.env_kwargs
        self._env_instance, self._env_factory, self.env_id = resolved.instance, resolved.factory, resolved.env_id
        self.preset = preset = resolved.preset
        probe = resolved.probe()
        try:
            self.env_name = resolved.name(probe)
            self.policy = make_policy(
                policy or (preset.policy if preset else "mlp"), probe.observation_space, probe.action_space
            )
            plan = execution_plan(resolved, probe, execution.engine, config.block_size, strategy.population_size)
            episode_limit = getattr(probe.spec, "max_episode_steps", None)
        finally:
            if self._env_instance is None:
                probe.close()
        self.behavior = config.behavior or (preset.behavior if preset else "final_obs")
        self._behavior_fn = get_behavior(self.behavior)
        self.fitness = strategy.fitness or "episode_return"
        self._fitness_fn = get_behavior(self.fitness)
        check_declarations(
            {
                ("behaviour", _name(self.behavior, "behavior")): self._behavior_fn,
                ("fitness", _name(self.fitness, "fitness")): self._fitness_fn,
            },
            self.policy.obs_dim,
            self.env_name,
        )
        self.horizon = config.horizon if config.horizon is not None else (preset.horizon if preset else None)
        workers = execution.workers
        if workers is None and execution.backend is None and preset is not None and preset.workers is not None:
            workers = preset.workers
        limit = min(filter(None, (self.horizon, episode_limit)), default=None)
        self._backend_choice = make_backend(
            execution.backend,
            workers,
            plan=plan,
            ray_address=execution.ray_address,
            worker_timeout=execution.worker_timeout,
            ray_connect_timeout=execution.ray_connect_timeout,
            ray_dashboard=execution.ray_dashboard,
            generation_steps=None if limit is None else limit * strategy.population_size,
        )
        self.workers = self._backend_choice.workers
        self.engine, self.block_size, self.engine_reason = plan.engine, plan.block_size, plan.reason
        if plan.faster_elsewhere and execution.engine == "auto":
            warnings.warn(f"{self.env_name} runs on the gymnasium engine: {plan.reason}", stacklevel=3)
        self.engine_threads = execution.engine_threads
        self.execution = execution
        self.config = dataclasses.replace(
            config,
            policy=self.policy,
            behavior=self.behavior,
            horizon=self.horizon,
            env_kwargs=dict(self.env_kwargs),
            block_size=self.block_size,
            init_params=None,
            init_from=None,
            noise_table_size=table_size(config.noise_table_size, self.policy.num_params),
        )
        resources.check_fits(self.memory_estimate())
        self.obs_stats = ObservationStatistics((self.policy.obs_dim,), config.obs_probability, config.obs_clip)
        self.last_result = None
        self.budget: Budget | None = None
        self._backend = None
        self._announced = False

    @property
    def env_source(self):
        """The env instance or factory the trainer was given (``None`` for an env id: ``env_id``)."""
        return None if self.env_id is not None else self._env_instance or self._env_factory

    # -- the search state (``AskTell``), which the trainer composes -------------------------------
    @property
    def strategy(self) -> Strategy:
        return self._strategy

    @property
    def population(self):
        return self.search.population

    @property
    def optimizer(self):
        return self.search.optimizer

    @property
    def rng(self) -> np.random.Generator:
        return self.search.rng

    @property
    def noise(self) -> NoiseTable:
        return self.search.noise

    @property
    def generation(self) -> int:
        return self.search.generation

    @generation.setter
    def generation(self, value: int) -> None:
        self.search.generation = value

    @property
    def history(self) -> list[dict]:
        return self.search.history

    @history.setter
    def history(self, value: list[dict]) -> None:
        self.search.history = value

    # -- construction helpers ---------------------------------------------------------------
    def memory_estimate(self) -> resources.MemoryEstimate:
        """What the first generation allocates (see ``evoes.run.resources.estimate``): checked before
        anything is allocated, so that a run that cannot fit is refused at once."""
        n = self.strategy.population_size
        bc_dim = self.behavior_width() or 1
        return resources.estimate(
            population_size=n,
            bc_dim=bc_dim,
            num_params=self.policy.num_params,
            components=self.strategy.components,
            noise_size=self.config.noise_table_size,
            workers=self.workers,
            block_size=self.block_size,
            update_bytes=self.strategy.loss_memory(n, bc_dim),
        )

    def behavior_width(self) -> int | None:
        """How many values the run's behaviour returns, where that is known before a generation:
        from a generation run or restored, else from the behaviour itself (``evoes.behaviors.width``)."""
        if self.search is not None and self.search.bc_dim is not None:
            return self.search.bc_dim
        if self.search is not None and self.history and isinstance(self.history[-1].get("bc_mean"), list):
            return len(self.history[-1]["bc_mean"])
        return declared_width(self._behavior_fn, self.policy.obs_dim)

    def worker_spec(self) -> WorkerSpec:
        """What a worker needs to roll out this run's blocks (picklable, sent once)."""
        return WorkerSpec(
            env_factory=self._env_factory,
            env_name=self.env_name,
            policy=self.policy,
            behavior=self._behavior_fn,
            behavior_name=_name(self.behavior, "behavior"),
            fitness=self._fitness_fn,
            fitness_name=_name(self.fitness, "fitness"),
            noise_size=self.noise.size,
            noise_seed=self.noise.seed,
            horizon=self.horizon,
            block_size=self.block_size,
            engine=self.engine,
            engine_threads=self.engine_threads,
        )

    @property
    def backend_name(self) -> str:
        """The backend's name (``"serial"``, ``"process"``, ``"ray"``), without starting it."""
        return self._backend_choice.name

    @property
    def backend(self) -> Backend:
        """The backend, started on first use; its workers live until ``close``."""
        if self._backend is None:
            self._backend_choice.start(self.worker_spec())
            self._backend = self._backend_choice
        return self._backend

    # -- training ----------------------------------------------------------------------------
    def default_generations(self) -> int:
        """``fit()``'s budget when none is given: the preset's (the paper's), else 100 generations."""
        return self.preset.default_generations(self.strategy.name) if self.preset is not None else 100

    @validation.keyword_hints
    def fit(
        self,
        generations: int | None = None,
        *,
        env_steps: int | None = None,
        seconds: float | None = None,
        stop: Callable[[dict], bool] | None = None,
        progress: bool = True,
        log_dir: str | os.PathLike | None = None,
        checkpoint_path: str | os.PathLike | None = None,
        checkpoint_every: int = 1,
        callback: Any = None,
        allow_pickle: bool = False,
        logger: Any = None,
        verbose: int = 0,
    ) -> list[dict]:
        """Train until a budget runs out and return the whole history.

        Budgets, counted from this call and checked after each generation (the first one reached
        stops the run, and the last record's ``stopped_by`` names it): ``generations`` more
        generations, ``env_steps`` policy-steps (as the records count them), ``seconds`` of wall
        time, and ``stop(record) -> bool``, a criterion of your own. With no generations, env
        steps or seconds, ``fit`` finishes the budget of an interrupted ``fit`` (one restored from
        its checkpoint included), else trains ``default_generations()``.

        With ``log_dir``, records go to ``log_dir/history.jsonl``, ``progress.csv`` and
        TensorBoard (by generation, and by env steps in the ``by_env_steps`` run). With
        ``checkpoint_path``, the trainer is saved at each generation of the run that is a multiple
        of ``checkpoint_every`` (so a resumed run saves where an uninterrupted one does) and at the
        end of the call (``allow_pickle`` as in ``save``); a path that cannot be written, or a
        trainer that cannot be saved, fails before the first generation. ``callback`` is an
        ``evoes.run.callbacks.Callback``, a list of them, or a function ``callback(trainer,
        record)`` (run as a ``FunctionCallback``: where a ``Callback``'s ``on_generation_end``
        runs, right after the generation and before its record is logged and saved).

        Ctrl-C undoes the generation it cuts short, saves to ``checkpoint_path`` (if given), prints
        one line saying how to go on and returns; the budget is left unfinished, so ``fit()`` with
        no budget goes on with the rest of it.
        ``logger`` is an ``evoes.outputs.metrics.Logger`` or a list of them (``evoes.outputs.loggers``: Weights &
        Biases, MLflow), given each record after the callbacks; ``verbose=1`` prints each
        generation's record as a table, as stable-baselines3 does.

        Args:
            generations: more generations to train.
            env_steps: more policy steps to train.
            seconds: more wall-clock seconds to train.
            stop: ``stop(record) -> bool``, True to stop after that generation.
            progress: show the progress bar and the one line that says what runs where.
            log_dir: the run folder for history, progress.csv, TensorBoard and config.yaml.
            checkpoint_path: where to save the trainer during and at the end of the call.
            checkpoint_every: save at the run's generations that are multiples of this.
            callback: a ``Callback``, a list of them, or a function of (trainer, record).
            allow_pickle: let the checkpoint pickle objects that are not registered.
            logger: an ``evoes.outputs.metrics.Logger`` or a list of them.
            verbose: 1 to print each generation's record as a table.

        Returns:
            The whole history, one record per generation.

        Raises:
            TypeError, ValueError: a bad argument, before the first generation.
            EvaluationError: an env, policy or behaviour that fails or returns what is not finite,
                naming env, generation and sample; the trainer is as it was before that generation.
        """
        args = fit_loop.checked(
            self,
            generations,
            env_steps,
            seconds,
            stop,
            progress,
            log_dir,
            checkpoint_path,
            checkpoint_every,
            callback,
            allow_pickle,
            logger,
            verbose,
        )
        return fit_loop.run(self, args)

    def check_fit(self, **arguments) -> None:
        """Raise now what ``fit(**arguments)`` would refuse before its first generation, and train
        nothing (the CLI checks a config so before it writes a run directory)."""
        fit_loop.prepare(self, **arguments)

    def announce(self) -> None:
        """Say once, before the first generation this trainer runs, what runs where and why."""
        if self._announced:
            return
        tqdm.write(
            f"evoes: {type(self.strategy).__name__} on {self.env_name}, {self.policy.describe()}, "
            f"population {self.strategy.population_size}, {self.backend.name} backend, workers {self.backend.workers}, "
            f"engine {self.engine} ({self.engine_reason})"
        )
        self._announced = True

    def step(self) -> dict:
        """One generation: ask, evaluate, tell; returns its history record. A generation that
        fails leaves the trainer as it was at its start, so ``fit`` can be called again."""
        search, g = self.search, self.generation
        snapshot, observations = search.snapshot(), copy.deepcopy(self.obs_stats.state_dict())
        try:
            with driver_threads():
                gradient_step.check_start(self.population, self.obs_stats, self.optimizer, self.env_name, g)
                asked = search.draw(self.obs_stats.probability)
                result = self._evaluate(g, asked.samples, asked.env_seeds, asked.observed)
                self._check(result, g)
                record = search.update(asked, result)
                self.obs_stats.merge(result.moments[i] for i in sorted(result.moments))
        except BaseException:
            search.restore(snapshot)
            self.obs_stats.load_state_dict(observations)
            raise
        self.last_samples, self.last_result = asked.samples, result
        record["workers_lost"] = self.backend.workers_lost
        return record

    def _evaluate(self, g: int, samples, env_seeds, observed):
        if self.config.deterministic_resets:
            env_seeds = np.full_like(env_seeds, self.seed)
        request = EvaluationRequest(
            g,
            self.population.centers(),
            self.population.sigma,
            samples,
            env_seeds,
            observed,
            self.obs_stats.normalization(),
        )
        return self.backend.evaluate(request)

    @validation.keyword_hints
    def sample_behaviors(
        self, n: int, *, seed: int | None = None, components: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """The BCs of ``n`` fresh samples of the current population, an ``(n, bc_dim)`` array.

        What the paper's heat-maps show: the behaviours of the population itself, not of the
        training samples. The samples are rolled out on the trainer's backend and engine with the
        current observation statistics, but from their own RNG (``seed``, by default derived from
        the trainer's seed and generation), so training's RNG stream, optimizer and observation
        statistics are untouched: a ``fit`` after this call is the ``fit`` it would have been.

        Args:
            n: how many samples.
            seed: their RNG's seed; by default derived from the trainer's seed and generation.
            components: also return each sample's mixture component (all 0 for a Gaussian).

        Returns:
            The ``(n, bc_dim)`` BCs, or ``(bcs, component)`` with ``components=True``.

        Raises:
            InsufficientMemoryError: ``n`` samples do not fit in memory.
            EvaluationError: a behaviour that is not finite, naming the env and generation.
        """
        n = validation.positive_int("n", n)
        seed = validation.optional(validation.non_negative_int, "seed", seed)
        components = validation.boolean("components", components)
        bc_dim = self.behavior_width() or 1
        size = n * (resources.DRIVER_PER_SAMPLE + 3 * 8 * bc_dim)
        resources.check_fits(resources.MemoryEstimate({f"{n:,} samples": size}, {"n": size}))
        rng = seeds.sample_behaviors_rng(self.seed, self.generation) if seed is None else np.random.default_rng(seed)
        samples = self.population.sample_exactly(n, rng)
        result = self._evaluate(self.generation, samples, samples.env_seed, np.zeros(n, dtype=bool))
        result_checks.finite(result.bc, "behaviour", _name(self.behavior, "behavior"), self.env_name, self.generation)
        return (result.bc, samples.component.copy()) if components else result.bc

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
        *,
        component: int | None = None,
    ) -> tuple[np.ndarray, None]:
        """stable-baselines3's ``predict`` for the population's mean policy: acting as the rollouts
        do, with the current observation statistics (see ``evoes.outputs.mean_policy``).

        Args:
            observation: one observation or a batch.
            state: SB3's recurrent state, ignored (the policies are feed-forward).
            episode_start: SB3's episode starts, ignored.
            deterministic: SB3's flag; the mean policy is deterministic either way.
            component: a mixture's component (default 0).

        Returns:
            ``(actions, None)``, as SB3's ``predict``.
        """
        return mean_policy.of_trainer(self, component).predict(observation, state, episode_start, deterministic)

    def _check(self, result, g: int) -> None:
        behaviour = _name(self.behavior, "behavior")
        result_checks.finite(result.bc, "behaviour", behaviour, self.env_name, g)
        result_checks.finite(result.fitness.reshape(-1, 1), "fitness", _name(self.fitness, "fitness"), self.env_name, g)
        result_checks.same_width(result.bc, self.search.bc_dim, behaviour, self.env_name, g)

    # -- persistence -------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The whole driver state: the strategy, policy and behaviour objects, settings, and the
        search state (population, optimizer, RNG, strategy state, history), the observation
        statistics and the budget."""
        search = self.search.run_state(optimizer_settings=True)
        return {
            "strategy": self.strategy,
            "fitness": self.fitness,
            "env_id": self.env_id,
            "population_sigma": self.population.sigma,
            **self.config.state(),
            "noise": {"size": self.noise.size, "seed": self.noise.seed},
            "population": search["population"],
            "optimizer": search["optimizer"],
            "rng": search["rng"],
            "obs_stats": self.obs_stats.state_dict(),
            "strategy_state": search["strategy_state"],
            "bc_dim": self.search.bc_dim,
            "history": list(self.history),
            "generation": self.generation,
            "budget": self.budget.state_dict() if self.budget is not None else None,
        }

    @validation.keyword_hints
    def save(self, path: str | os.PathLike, *, allow_pickle: bool = False) -> None:
        """Save the whole driver state atomically; ``Trainer.load`` goes on bit for bit on the same
        machine (across processors, within a float tolerance: see the README's Reproducibility).

        The file is data (see ``evoes.checkpoint``): strategies, policies and behaviours go by
        their registered names. One that is not registered is refused with how to register it,
        unless ``allow_pickle=True``; such a file then opens only with ``allow_pickle=True``.

        Raises:
            ValueError: the population mean is not finite (nothing is written).
            PickleRefused: an unregistered object without ``allow_pickle``.
        """
        allow_pickle = validation.boolean("allow_pickle", allow_pickle)
        bad = [p for p in self.population.parameters() if not torch.isfinite(p).all()]
        if bad:
            raise ValueError(f"refusing to save to {os.fspath(path)}: the population mean is not finite")
        checkpoint.save(self.state_dict(), path, allow_pickle=allow_pickle)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        env: str | gym.Env | Callable[[], gym.Env] | None = None,
        *,
        allow_pickle: bool = False,
        **overrides: Any,
    ) -> "Trainer":
        """Restore a saved trainer without running code from the file (unless ``allow_pickle``,
        for a checkpoint saved with it).

        Args:
            path: a checkpoint, or a run folder (``evoes train``'s, ``fit(log_dir=...)``'s) whose
                checkpoint it loads.
            env: the env (an id, instance or factory); the saved env id by default.
            allow_pickle: open a checkpoint saved with ``allow_pickle=True``.
            **overrides: settings passed to the constructor instead of the file's (such as ``workers``).

        Returns:
            The trainer, built as its constructor would from the saved settings and ``overrides``,
            its state the file's (no starting population is drawn).

        Raises:
            CheckpointError: a file that does not fit the trainer it describes, naming the field;
                every field is checked first, the optimizer state against the rebuilt trainer.
            InsufficientMemoryError: the run it describes does not fit in memory.
        """
        if os.path.isdir(path):
            folder, path = path, run_folder.checkpoint_path(path)
            if not os.path.exists(path):
                raise checkpoint.CheckpointError(
                    folder, f"a directory with no {os.path.basename(path)}: not a run folder"
                )
        allow_pickle = validation.boolean("allow_pickle", allow_pickle)
        state = checkpoint.load(path, allow_pickle=allow_pickle)
        env = env if env is not None else state["env_id"]
        if env is None:
            raise ValueError(f"{os.fspath(path)} was trained on an env without an id: pass env= to Trainer.load")
        if "env_kwargs" not in overrides:
            try:
                fields.check_env_paths(env if isinstance(env, str) else None, state["env_kwargs"])
            except ValueError as error:
                raise checkpoint.CheckpointError(
                    path,
                    f"{error}; if you trust the file, pass the kwargs yourself (Trainer.load(..., env_kwargs={{...}}))",
                ) from None
        settings = {**run_config.restored(state), **overrides}
        config, execution = run_config.split(
            settings, "Trainer.load"
        )  # the file's values are checked: an error is the overrides'
        trainer = cls.__new__(cls)
        given = f" with {_given(overrides)}" if overrides else ""
        try:
            trainer._set_up(state["strategy"], env, config, execution, config.policy)
            trainer.search = trainer._restored_search(state)
        except checkpoint.CheckpointError:
            raise
        except InsufficientMemoryError as error:  # the machine's limit, named by the fields that size the run
            raise InsufficientMemoryError(
                f"{os.fspath(path)}: the run it describes does not fit in memory (its fields 'noise.size' {state['noise']['size']:,}, "
                f"'block_size' {state['block_size']:,}, 'strategy' population_size {state['strategy'].population_size:,}"
                f"{given.replace(' with ', ', with ', 1)}): {error}"
            ) from None
        except (
            TypeError,
            ValueError,
            OSError,
        ) as error:  # env kwargs reach the env unchecked: a bad type is the file's too
            raise checkpoint.CheckpointError(
                path,
                f"cannot build the trainer it describes (env {state['env_id']!r}, its field "
                f"'env.kwargs' {validation.quoted(state['env_kwargs'])}){given}: {error}",
            ) from None
        checkpoint.check_optimizer(path, state, trainer)
        try:
            trainer.load_state_dict(state)
        except (ValueError, KeyError, TypeError, RuntimeError) as error:
            raise checkpoint.CheckpointError(path, f"does not fit the trainer it describes ({error})") from None
        return trainer

    def _restored_search(self, state: dict) -> AskTell:
        """A search of this run's shape, its noise table the file's; its state comes from
        ``load_state_dict`` (the starting means are placeholders, nothing is drawn for them)."""
        zeros = torch.zeros(self.policy.num_params)
        search = AskTell.starting_at(
            self.strategy, self.seed, self.config.noise_table_size, zeros, initializer=lambda k: zeros
        )
        search.use_noise(state["noise"]["size"], state["noise"]["seed"])
        return search

    def load_state_dict(self, state: dict) -> None:
        """Restore what ``state_dict`` returned (the objects themselves are not replaced).

        Raises:
            ValueError: a population or observation statistics that do not fit this trainer.
        """
        self._check_state(state)
        if self.search.use_noise(state["noise"]["size"], state["noise"]["seed"]):
            self.close()
        self.search.load_run_state({**state, "optimizer": state["optimizer"]["state"]})
        self.obs_stats.load_state_dict(state["obs_stats"])
        self.search.bc_dim = state["bc_dim"]
        self.history = with_totals(list(state["history"]))
        self.generation = state["generation"]
        self.budget = Budget.from_state(state["budget"]) if state.get("budget") else None

    def _check_state(self, state: dict) -> None:
        """Refuse a ``state_dict`` whose population or observation statistics do not fit this trainer."""
        current = self.population.state_dict()
        if set(state["population"]) != set(current):
            raise ValueError(f"population state has {sorted(state['population'])}, this population {sorted(current)}")
        for key, value in state["population"].items():
            if not isinstance(value, torch.Tensor) or value.shape != current[key].shape:
                shape = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
                raise ValueError(
                    f"population {key} has shape {shape}, the policy's {self.policy.num_params} parameters "
                    f"need {tuple(current[key].shape)}"
                )
            if not torch.isfinite(value).all():
                raise ValueError(f"population {key} is not finite")
        obs = state["obs_stats"]
        if np.shape(obs["mean"]) != self.obs_stats.shape or np.shape(obs["var"]) != self.obs_stats.shape:
            raise ValueError(
                f"observation statistics have shape {np.shape(obs['mean'])}, observations {self.obs_stats.shape}"
            )

    # -- resources ---------------------------------------------------------------------------
    def close(self) -> None:
        """Stop worker processes (they restart on the next ``fit``)."""
        if self._backend is not None:
            self._backend.close()
            self._backend = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def _given(overrides: dict) -> str:
    return ", ".join(f"{k}={validation.quoted(v)}" for k, v in overrides.items())


def _name(fn, default: str) -> str:
    """A behaviour's or fitness's name in messages: its registered name, else the function's."""
    return fn if isinstance(fn, str) else getattr(fn, "__name__", default)


Trainer.__init__.__signature__ = inspect.Signature(
    [
        inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD),
        inspect.Parameter("strategy", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=Strategy | str),
        inspect.Parameter("env", inspect.Parameter.POSITIONAL_OR_KEYWORD),
        *run_config.parameters().values(),
    ]
)


Trainer.__doc__ = f"{Trainer.__doc__.rstrip()}\n\n{run_config.settings_doc()}"
