"""A run: its state and one generation at a time (sample → evaluate → loss → optimizer step);
``fit``'s loop around it is ``evoes.fit_loop``."""

import copy
import dataclasses
import inspect
import os
import time
import warnings
from typing import Callable

import numpy as np
import torch

from evoes import checkpoint, fit_loop, generation, initialization, mean_policy, resources, result_checks, run_config, run_folder
from evoes import trainer_state, validation
from evoes.backends import Backend, make_backend
from evoes.behaviors import get_behavior, width as behaviour_width
from evoes.budget import Budget
from evoes.engines import execution_plan, rebuilt
from evoes.envs.resolve import resolve_env
from evoes.metrics import generation_record, total_env_steps, with_totals
from evoes.noise_table import NoiseTable
from evoes.observation_stats import ObservationStatistics
from evoes.policies import make_policy
from evoes.run_config import Execution, RunConfig
from evoes.threads import driver_threads
from evoes.evaluation import EvaluationRequest, WorkerSpec
from evoes.strategies import Outcome, Strategy, as_strategy
from evoes.trajectory import check_declarations


class Trainer:
    """Train a population with a strategy on a Gymnasium env: ``Trainer(strategy, env).fit()``.

    ``strategy`` is a ``Strategy`` or a registered name; ``env`` a Gymnasium id (evoes presets
    included), an env instance (evaluated in this process) or a factory. The keyword settings are
    declared in ``evoes.run_config``: ``RunConfig``'s fix what the run computes (policy, behaviour,
    seed, starting point, horizon, observation statistics, noise table, blocks) and are saved with
    it; ``Execution``'s say how it runs (backend, workers, Ray, timeouts, engine) and never change
    a result: the same ``seed`` gives the same run whatever the backend, engine and workers.
    """

    def __init__(self, strategy: Strategy | str, env, **settings):
        strategy = as_strategy(strategy)
        config, execution = run_config.split(settings)
        self._build(strategy, env, config, execution, restoring=False)

    def _build(self, strategy: Strategy, env, config: RunConfig, execution: Execution, restoring: bool) -> None:
        """Everything ``__init__`` sets up; ``Trainer.load`` calls it with ``restoring=True``, for a
        run whose population, optimizer and statistics come from the file instead of a source."""
        self.strategy = strategy
        if config.env_kwargs and not isinstance(env, str):
            raise ValueError(f"env_kwargs are passed to gymnasium.make and need an env id, got env={env!r}")
        self.seed = config.seed
        self.env_kwargs = dict(config.env_kwargs or {})
        source, policy, init_params = None, config.policy, config.init_params
        if not restoring:
            if config.init_from is not None and init_params is not None:
                raise ValueError("pass init_params or init_from, not both")
            if config.init_from is None and self.strategy.requires_source:
                raise ValueError(f"{type(self.strategy).__name__} starts from a trained population: pass init_from=")
            source = initialization.source(config.init_from) if config.init_from is not None else None
            if source is not None and policy is None:
                policy = source["policy"]
        resolved = rebuilt(resolve_env(env, self.env_kwargs), execution.engine)
        self.env_kwargs = resolved.env_kwargs
        self._env_instance, self._env_factory, self.env_id = resolved.instance, resolved.factory, resolved.env_id
        self.preset = preset = resolved.preset
        probe = resolved.probe()
        try:
            self.env_name = resolved.name(probe)
            policy_is_preset = policy is None
            self.policy = make_policy(policy or (preset.policy if preset else "mlp"), probe.observation_space, probe.action_space)
            plan = execution_plan(resolved, probe, execution.engine, config.block_size, self.strategy.population_size)
            episode_limit = getattr(probe.spec, "max_episode_steps", None)
        finally:
            if self._env_instance is None:
                probe.close()
        self.behavior = config.behavior or (preset.behavior if preset else "final_obs")
        self._behavior_fn = get_behavior(self.behavior)
        self.fitness = self.strategy.fitness or "episode_return"
        self._fitness_fn = get_behavior(self.fitness)
        check_declarations({("behaviour", _name(self.behavior, "behavior")): self._behavior_fn,
                            ("fitness", _name(self.fitness, "fitness")): self._fitness_fn}, self.policy.obs_dim, self.env_name)
        self.horizon = config.horizon if config.horizon is not None else (preset.horizon if preset else None)
        workers = execution.workers
        if workers is None and execution.backend is None and preset is not None and preset.workers is not None:
            workers = preset.workers
        limit = min(filter(None, (self.horizon, episode_limit)), default=None)
        self._backend_choice = make_backend(execution.backend, workers, plan=plan, ray_address=execution.ray_address,
                                            worker_timeout=execution.worker_timeout, ray_connect_timeout=execution.ray_connect_timeout,
                                            ray_dashboard=execution.ray_dashboard,
                                            generation_steps=None if limit is None else limit * self.strategy.population_size)
        self.workers = self._backend_choice.workers
        self.engine, self.block_size, self.engine_reason = plan.engine, plan.block_size, plan.reason
        if plan.faster_elsewhere and execution.engine == "auto":
            warnings.warn(f"{self.env_name} runs on the gymnasium engine: {plan.reason}", stacklevel=3)
        self.engine_threads = execution.engine_threads
        self.execution = execution

        seeds = generation.streams(self.seed)
        self.rng = seeds.rng
        self._noise_size = generation.noise_table_size(config.noise_table_size, self.policy.num_params)
        resources.check_fits(self.memory_estimate())
        self.noise = NoiseTable(self._noise_size, seeds.noise_seed)
        preset_params = preset.init_params if preset is not None and policy_is_preset else None
        init = initialization.start(self.policy, source, init_params, preset_params, seeds.init_rng)
        self.population = self.strategy.make_population(
            init, self.noise, initializer=lambda k: initialization.component_params(self.policy, self.seed, k),
            rng=seeds.mixture_rng, source_sigma=source["sigma"] if source else None,
        )
        self.optimizer = self.strategy.make_optimizer(self.population.parameters())
        self.obs_stats = ObservationStatistics((self.policy.obs_dim,), config.obs_probability, config.obs_clip)
        if source is not None:
            self.obs_stats.load_state_dict(source["obs_stats"])
        self.config = dataclasses.replace(config, policy=self.policy, behavior=self.behavior, horizon=self.horizon,
                                          env_kwargs=dict(self.env_kwargs), noise_table_size=self.noise.size,
                                          block_size=self.block_size, init_params=None, init_from=None)
        self.history: list[dict] = []
        self.generation = 0
        self.last_result = None
        self.budget: Budget | None = None
        self._bc_dim = None
        self._backend = None
        self._announced = False

    # -- construction helpers ---------------------------------------------------------------
    def memory_estimate(self) -> resources.MemoryEstimate:
        """What the first generation allocates (see ``evoes.resources.estimate``): checked before
        anything is allocated, so that a run that cannot fit is refused at once."""
        n = self.strategy.population_size
        known = getattr(self, "_bc_dim", None) or behaviour_width(self._behavior_fn, self.policy.obs_dim)
        bc_dim = known or 1
        return resources.estimate(
            population_size=n, bc_dim=bc_dim, num_params=self.policy.num_params,
            components=self.strategy.components, noise_size=self._noise_size, workers=self.workers,
            block_size=self.block_size, update_bytes=self.strategy.loss_memory(n, bc_dim),
        )

    def behaviour_width(self) -> int | None:
        """How many values the run's behaviour returns, where that is known before a generation:
        from a generation run or restored, else from the behaviour itself (``behaviors.width``)."""
        if self._bc_dim is not None:
            return self._bc_dim
        if self.history and isinstance(self.history[-1].get("bc_mean"), list):
            return len(self.history[-1]["bc_mean"])
        return behaviour_width(self._behavior_fn, self.policy.obs_dim)

    def _spec(self) -> WorkerSpec:
        """What a worker needs to roll out this run's blocks (picklable, sent once)."""
        return WorkerSpec(env_factory=self._env_factory, env_name=self.env_name, policy=self.policy, behavior=self._behavior_fn,
                          behavior_name=_name(self.behavior, "behavior"), fitness=self._fitness_fn,
                          fitness_name=_name(self.fitness, "fitness"), noise_size=self.noise.size, noise_seed=self.noise.seed,
                          horizon=self.horizon, block_size=self.block_size, engine=self.engine, engine_threads=self.engine_threads)

    @property
    def backend_name(self) -> str:
        """The backend's name (``"serial"``, ``"process"``, ``"ray"``), without starting it."""
        return self._backend_choice.name

    @property
    def backend(self) -> Backend:
        """The backend, started on first use; its workers live until ``close``."""
        if self._backend is None:
            self._backend_choice.start(self._spec())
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
        callback=None,
        allow_pickle: bool = False,
        logger=None,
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
        ``checkpoint_path``, the trainer is saved every ``checkpoint_every`` generations and at
        the end (``allow_pickle`` as in ``save``); a path that cannot be written, or a trainer that
        cannot be saved, fails before the first generation. ``callback`` is a function
        ``callback(trainer, record)``, run after each generation once the record is logged and
        saved, or an ``evoes.callbacks.Callback`` or a list of them (see ``evoes.callbacks``).

        Ctrl-C undoes the generation it cuts short, saves to ``checkpoint_path`` (if given), prints
        one line saying how to go on and returns; the budget is left unfinished, so ``fit()`` with
        no budget goes on with the rest of it.
        ``logger`` is an ``evoes.metrics.Logger`` or a list of them (``evoes.loggers``: Weights &
        Biases, MLflow), given each record after the callbacks; ``verbose=1`` prints each
        generation's record as a table, as stable-baselines3 does.
        """
        args = fit_loop.checked(self, generations, env_steps, seconds, stop, progress, log_dir, checkpoint_path,
                                checkpoint_every, callback, allow_pickle, logger, verbose)
        return fit_loop.run(self, args)

    def check_fit(self, **arguments) -> None:
        """Raise now what ``fit(**arguments)`` would refuse before its first generation, and train
        nothing (the CLI checks a config so before it writes a run directory)."""
        bound = inspect.signature(self.fit).bind(**arguments)
        bound.apply_defaults()
        fit_loop.checked(self, **bound.arguments)

    def step(self) -> dict:
        """One generation: sample, evaluate, update; returns its history record. A generation that
        fails leaves the trainer as it was at its start, so ``fit`` can be called again."""
        state = copy.deepcopy(self._run_state())
        try:
            with driver_threads():
                return self._generation()
        except BaseException:
            self._load_run_state(state)
            raise

    def _run_state(self) -> dict:
        return trainer_state.run_state(self)

    def _load_run_state(self, state: dict) -> None:
        trainer_state.load_run_state(self, state)

    def _generation(self) -> dict:
        start = time.perf_counter()
        g = self.generation
        generation.check_start(self.population, self.obs_stats, self.optimizer, self.env_name, g)
        drawn = generation.draw(self.population, self.strategy, self.rng, self.obs_stats.probability)
        samples = drawn.samples
        result = self._evaluate(g, samples, drawn.env_seeds, drawn.record)
        self._check(result, g)
        outcome = Outcome(torch.from_numpy(result.bc), torch.from_numpy(result.fitness))
        loss, objective = generation.update(self.strategy, self.population, self.optimizer, outcome, samples, g)
        self.obs_stats.merge(result.moments[i] for i in sorted(result.moments))

        self.generation += 1
        self.last_samples, self.last_result = samples, result
        record = generation_record(
            g, result, samples, self.population.components, loss, objective, time.perf_counter() - start,
        )
        record["total_env_steps"] = total_env_steps(self.history) + record["env_steps"]
        record["workers_lost"] = self.backend.workers_lost
        self.history.append(record)
        return record

    def _evaluate(self, g: int, samples, env_seeds, record_mask):
        if self.config.deterministic_resets:
            env_seeds = np.full_like(env_seeds, self.seed)
        request = EvaluationRequest(
            g, self.population.centers(), self.population.sigma, samples, env_seeds, record_mask,
            self.obs_stats.normalization(),
        )
        return self.backend.evaluate(request)

    @validation.keyword_hints
    def sample_behaviors(self, n: int, *, seed: int | None = None, components: bool = False):
        """The BCs of ``n`` fresh samples of the current population, an ``(n, bc_dim)`` array.

        What the paper's heat-maps show: the behaviours of the population itself, not of the
        training samples. The samples are rolled out on the trainer's backend and engine with the
        current observation statistics, but from their own RNG (``seed``, by default derived from
        the trainer's seed and generation), so training's RNG stream, optimizer and observation
        statistics are untouched: a ``fit`` after this call is the ``fit`` it would have been. With
        ``components=True``, returns ``(bcs, component)``, the mixture component of each sample
        (all 0 for a Gaussian)."""
        n = validation.positive_int("n", n)
        seed = validation.optional(validation.non_negative_int, "seed", seed)
        components = validation.boolean("components", components)
        bc_dim = self._bc_dim or (self.policy.obs_dim if self.behavior == "final_obs" else 1)
        size = n * (resources.DRIVER_PER_SAMPLE + 3 * 8 * bc_dim)
        resources.check_fits(resources.MemoryEstimate({f"{n:,} samples": size}, {"n": size}))
        entropy = np.random.SeedSequence(self.seed, spawn_key=(9, self.generation)) if seed is None else seed
        rng = np.random.default_rng(entropy)
        samples = generation.sample(self.population, n, rng)
        result = self._evaluate(self.generation, samples, samples.env_seed, np.zeros(n, dtype=bool))
        spec = self._spec()
        result_checks.finite(result.bc, "behaviour", spec.behavior_name, self.env_name, self.generation)
        return (result.bc, samples.component.copy()) if components else result.bc

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False, *,
                component: int | None = None):
        """stable-baselines3's ``predict`` for the population's mean policy (a mixture's
        ``component``): ``(actions, None)`` for one observation or a batch, acting as the rollouts
        do with the current observation statistics (see ``evoes.mean_policy``)."""
        return mean_policy.of_trainer(self, component).predict(observation, state, episode_start, deterministic)

    def _check(self, result, g: int) -> None:
        spec = self._spec()
        result_checks.finite(result.bc, "behaviour", spec.behavior_name, self.env_name, g)
        result_checks.finite(result.fitness.reshape(-1, 1), "fitness", spec.fitness_name, self.env_name, g)
        self._bc_dim = result_checks.same_width(result.bc, self._bc_dim, spec.behavior_name, self.env_name, g)

    # -- persistence -------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The whole driver state: the strategy, policy and behaviour objects, settings, and the
        population, optimizer, RNG, observation statistics, strategy state, history and budget."""
        return {
            "strategy": self.strategy,
            "fitness": self.fitness,
            "env_id": self.env_id,
            "population_sigma": self.population.sigma,
            **self.config.state(),
            "noise": {"size": self.noise.size, "seed": self.noise.seed},
            **self._run_state(),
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
        unless ``allow_pickle=True``; such a file then opens only with ``allow_pickle=True``."""
        allow_pickle = validation.boolean("allow_pickle", allow_pickle)
        bad = [p for p in self.population.parameters() if not torch.isfinite(p).all()]
        if bad:
            raise ValueError(f"refusing to save to {os.fspath(path)}: the population mean is not finite")
        checkpoint.save(self.state_dict(), path, allow_pickle=allow_pickle)

    @classmethod
    def load(cls, path: str | os.PathLike, env=None, *, allow_pickle: bool = False, **overrides) -> "Trainer":
        """Restore a saved trainer without running code from the file (unless ``allow_pickle``,
        for a checkpoint saved with it). ``env`` defaults to the saved env id; ``overrides``
        (such as ``workers``) are passed to the constructor. Every field of the file is checked
        first; the optimizer's settings are the strategy's, whatever the file says. ``path`` is a
        checkpoint or a run folder (``evoes train``'s, ``fit(log_dir=...)``'s), whose checkpoint it loads."""
        if os.path.isdir(path):
            folder, path = path, run_folder.checkpoint_path(path)
            if not os.path.exists(path):
                raise checkpoint.CheckpointError(folder, f"a directory with no {os.path.basename(path)}: not a run folder")
        return trainer_state.load(cls, path, env, allow_pickle, overrides)

    def load_state_dict(self, state: dict) -> None:
        """Restore what ``state_dict`` returned (the objects themselves are not replaced)."""
        trainer_state.check(self, state)
        if state["noise"]["seed"] != self.noise.seed or state["noise"]["size"] != self.noise.size:
            self.noise = NoiseTable(state["noise"]["size"], state["noise"]["seed"])
            self.population.noise = self.noise
            self.close()
        self._load_run_state(state)
        self.history = with_totals(list(state["history"]))
        self.generation = state["generation"]
        self.budget = Budget.from_state(state["budget"]) if state.get("budget") else None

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


def _name(fn, default: str) -> str:
    """A behaviour's or fitness's name in messages: its registered name, else the function's."""
    return fn if isinstance(fn, str) else getattr(fn, "__name__", default)


Trainer.__init__.__signature__ = inspect.Signature([
    inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD),
    inspect.Parameter("strategy", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=Strategy | str),
    inspect.Parameter("env", inspect.Parameter.POSITIONAL_OR_KEYWORD),
    *run_config.parameters().values(),
])


Trainer.__doc__ = f"{Trainer.__doc__.rstrip()}\n\n{run_config.settings_doc()}"
