"""The training loop: sample → evaluate → loss → optimizer step, one generation at a time."""

import copy
import functools
import json
import os
import time
from typing import Callable

import cloudpickle
import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

from evoes import checkpoint
from evoes.backends import DEFAULT_WORKER_TIMEOUT, Backend, make_backend
from evoes.behaviors import get_behavior
from evoes.envs import make_env, preset_for
from evoes.errors import EvaluationError
from evoes.noise_table import NoiseTable
from evoes.observation_stats import ObservationStatistics
from evoes.policies import make_policy
from evoes.rollout import EvaluationRequest, WorkerSpec
from evoes.strategies import Outcome, Strategy, get_strategy

CHECKPOINT_FORMAT = 1
_RESTORING = object()


def _source(source) -> dict:
    """The mean, σ, policy and observation statistics of a trained uni-modal population:
    a ``Trainer`` or the path of its checkpoint."""
    if isinstance(source, Trainer):
        population, policy, obs, sigma = source.population.state_dict(), source.policy, source.obs_stats.state_dict(), source.population.sigma
    elif isinstance(source, (str, os.PathLike)):
        state = checkpoint.load(source)
        population, policy, obs = state["population"], cloudpickle.loads(state["policy"]), state["obs_stats"]
        sigma = cloudpickle.loads(state["strategy"]).sigma
    else:
        raise TypeError(f"init_from must be a Trainer or a checkpoint path, got {source!r}")
    if "mean" not in population:
        raise ValueError("init_from must be a uni-modal (Gaussian) population, not a mixture")
    return {"mean": population["mean"].detach().clone(), "sigma": sigma, "policy": policy, "obs_stats": obs}


class Trainer:
    """Train a population with a strategy on a Gymnasium env: ``Trainer(strategy, env).fit(100)``.

    ``env`` is a Gymnasium id (evoes presets included), an env instance (evaluated in this
    process) or a factory. ``policy`` is ``"mlp"``, ``"linear"``, ``"constant"``, a ``Policy`` or
    a factory of (observation_space, action_space); ``behavior`` a registered name or a callable
    of an ``Episode``. Both default to the env's preset, else an MLP and the final observation.
    ``init_params`` (flat) sets the initial mean; ``init_from`` (a trained ``Trainer`` or its
    checkpoint path) starts from that population's mean, policy and observation statistics, for
    fast adaptation with a new objective or for ``GMMSplit``. ``backend`` is ``"process"`` (the
    default: ``workers`` processes, one per core unless given), ``"serial"`` (this process; also
    ``workers=0``), ``"ray"`` (``workers`` Ray actors, on the cluster at ``ray_address`` or
    ``RAY_ADDRESS``, else a local Ray) or a ``Backend`` instance. A worker silent for
    ``worker_timeout`` seconds is treated as lost; lost workers are replaced and their blocks run
    again. The same ``seed`` gives the same run, whatever the backend and the number of workers.
    """

    def __init__(
        self,
        strategy: Strategy | str,
        env,
        *,
        policy=None,
        behavior: str | Callable | None = None,
        seed: int = 0,
        init_params=None,
        init_from=None,
        workers: int | None = None,
        backend: str | Backend | None = None,
        ray_address: str | None = None,
        worker_timeout: float = DEFAULT_WORKER_TIMEOUT,
        horizon: int | None = None,
        env_kwargs: dict | None = None,
        obs_probability: float = 0.01,
        obs_clip: float = 5.0,
        noise_table_size: int | None = None,
        block_size: int = 8,
    ):
        self.strategy = get_strategy(strategy) if isinstance(strategy, str) else strategy
        if not isinstance(self.strategy, Strategy):
            raise TypeError(f"strategy must be a Strategy or a registered name, got {strategy!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if workers is not None and (not isinstance(workers, int) or workers < 0):
            raise ValueError(f"workers must be a non-negative integer or None, got {workers!r}")
        if horizon is not None and (not isinstance(horizon, int) or horizon < 1):
            raise ValueError(f"horizon must be a positive integer or None, got {horizon!r}")
        if not isinstance(block_size, int) or block_size < 1:
            raise ValueError(f"block_size must be a positive integer, got {block_size!r}")
        self.seed = int(seed)
        self.env_kwargs = dict(env_kwargs or {})
        source = None
        if init_from is not _RESTORING:
            if init_from is not None and init_params is not None:
                raise ValueError("pass init_params or init_from, not both")
            if init_from is None and self.strategy.requires_source:
                raise ValueError(f"{type(self.strategy).__name__} starts from a trained population: pass init_from=")
            source = _source(init_from) if init_from is not None else None
            if source is not None and policy is None:
                policy = source["policy"]
        self._env_instance, self._env_factory, self.env_id = self._resolve_env(env)
        probe = self._env_instance or self._env_factory()
        try:
            self.env_name = self.env_id or type(probe.unwrapped).__name__
            preset = preset_for(self.env_id)
            self.policy = make_policy(policy or (preset.policy if preset else "mlp"), probe.observation_space, probe.action_space)
        finally:
            if self._env_instance is None:
                probe.close()
        self.behavior = behavior or (preset.behavior if preset else "final_obs")
        self._behavior_fn = get_behavior(self.behavior)
        self.fitness = self.strategy.fitness or "episode_return"
        self._fitness_fn = get_behavior(self.fitness)
        self.horizon = horizon if horizon is not None else (preset.horizon if preset else None)
        envs = [self._env_instance] if self._env_instance is not None else None
        self._backend_choice = make_backend(backend, workers, envs=envs, ray_address=ray_address, worker_timeout=worker_timeout)
        self.workers = self._backend_choice.workers
        self.block_size = 1 if self._env_instance is not None else block_size

        seeds = np.random.SeedSequence(self.seed).spawn(3)
        self.rng = np.random.default_rng(seeds[0])
        num_params = self.policy.num_params
        size = noise_table_size or max(min(max(1000 * num_params, 2**20), 2**25), 4 * num_params)
        self.noise = NoiseTable(size, int(seeds[1].generate_state(1)[0]))
        if source is not None:
            init = source["mean"]
            if init.numel() != num_params:
                raise ValueError(f"init_from has {init.numel()} parameters but the policy has {num_params}")
        else:
            init = self._initial_params(init_params, np.random.default_rng(seeds[2]))
        self.population = self.strategy.make_population(
            init,
            self.noise,
            initializer=self._fresh_params,
            rng=np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(7,))),
            source_sigma=source["sigma"] if source else None,
        )
        self.optimizer = self.strategy.make_optimizer(self.population.parameters())
        self.obs_stats = ObservationStatistics((self.policy.obs_dim,), obs_probability, obs_clip)
        if source is not None:
            self.obs_stats.load_state_dict(source["obs_stats"])
        self.history: list[dict] = []
        self.generation = 0
        self.last_result = None
        self._bc_dim = None
        self._backend = None
        self._announced = False

    # -- construction helpers ---------------------------------------------------------------
    def _resolve_env(self, env):
        if isinstance(env, str):
            if env not in gym.registry:
                raise ValueError(f"unknown env id {env!r}: register it with gymnasium first")
            return None, functools.partial(make_env, env, **self.env_kwargs), env
        if isinstance(env, gym.Env):
            return env, None, env.spec.id if env.spec is not None else None
        if callable(env):
            return None, env, None
        raise TypeError(f"env must be a Gymnasium id, an env instance or a factory, got {env!r}")

    def _initial_params(self, init_params, rng) -> torch.Tensor:
        if init_params is None:
            return torch.from_numpy(self.policy.initial_params(rng))
        init = torch.as_tensor(init_params, dtype=torch.float32).detach().flatten().clone()
        if init.numel() != self.policy.num_params:
            raise ValueError(f"init_params has {init.numel()} values but the policy has {self.policy.num_params} parameters")
        if not torch.isfinite(init).all():
            raise ValueError("init_params contains NaN or infinite values")
        return init

    def _fresh_params(self, k: int) -> torch.Tensor:
        """The policy's own initialisation, for mixture component ``k``, seeded from the trainer's seed."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(8, k)))
        return torch.from_numpy(self.policy.initial_params(rng))

    def _spec(self) -> WorkerSpec:
        return WorkerSpec(
            env_factory=self._env_factory,
            env_name=self.env_name,
            policy=self.policy,
            behavior=self._behavior_fn,
            behavior_name=self.behavior if isinstance(self.behavior, str) else getattr(self.behavior, "__name__", "behavior"),
            fitness=self._fitness_fn,
            fitness_name=self.fitness if isinstance(self.fitness, str) else getattr(self.fitness, "__name__", "fitness"),
            noise_size=self.noise.size,
            noise_seed=self.noise.seed,
            horizon=self.horizon,
            block_size=self.block_size,
        )

    @property
    def backend(self) -> Backend:
        """The backend, started on first use; its workers live until ``close``."""
        if self._backend is None:
            self._backend_choice.start(self._spec())
            self._backend = self._backend_choice
        return self._backend

    # -- training ----------------------------------------------------------------------------
    def fit(
        self,
        generations: int,
        *,
        progress: bool = True,
        log_dir: str | os.PathLike | None = None,
        checkpoint_path: str | os.PathLike | None = None,
        checkpoint_every: int = 1,
        callback: Callable[["Trainer", dict], None] | None = None,
    ) -> list[dict]:
        """Run ``generations`` more generations and return the whole history.

        With ``log_dir``, each generation's record is appended to ``log_dir/history.jsonl`` (and
        to TensorBoard). With ``checkpoint_path``, the trainer is saved every ``checkpoint_every``
        generations and at the end. ``callback(trainer, record)`` runs after each generation.
        """
        if isinstance(generations, bool) or not isinstance(generations, int) or generations < 0:
            raise ValueError(f"generations must be a non-negative integer, got {generations!r}")
        if not isinstance(checkpoint_every, int) or checkpoint_every < 1:
            raise ValueError(f"checkpoint_every must be a positive integer, got {checkpoint_every!r}")
        if progress and not self._announced:
            tqdm.write(f"evoes: {type(self.strategy).__name__} on {self.env_name}, {self.policy.describe()}, "
                       f"population {self.strategy.population_size}, {self.backend.name} backend, workers {self.backend.workers}")
            self._announced = True
        logger = _Logger(log_dir) if log_dir is not None else None
        bar = tqdm(total=generations, disable=not progress, desc="generation", unit="gen")
        try:
            for i in range(generations):
                record = self.step()
                if logger:
                    logger.write(record)
                bar.update(1)
                bar.set_postfix(
                    steps_per_s=f"{record['env_steps'] / max(record['seconds'], 1e-9):,.0f}",
                    bc_std=f"{np.mean(record['bc_std']):.3g}",
                    fitness_max=f"{record['fitness_max']:.3g}",
                )
                if checkpoint_path is not None and ((i + 1) % checkpoint_every == 0 or i + 1 == generations):
                    self.save(checkpoint_path)
                if callback is not None:
                    callback(self, record)
        except BaseException:
            self.close()
            raise
        finally:
            bar.close()
            if logger:
                logger.close()
        return self.history

    def step(self) -> dict:
        """One generation: sample, evaluate, update; returns its history record. A generation that
        fails leaves the trainer as it was at its start, so ``fit`` can be called again."""
        state = self._state_at_start()
        try:
            return self._generation()
        except BaseException:
            self._restore(state)
            raise

    def _state_at_start(self) -> dict:
        state = {"rng": self.rng.bit_generator.state, "population": self.population.state_dict(),
                 "optimizer": self.optimizer.state_dict(), "obs_stats": self.obs_stats.state_dict(), "bc_dim": self._bc_dim}
        if hasattr(self.strategy, "state_dict"):
            state["strategy"] = self.strategy.state_dict()
        return copy.deepcopy(state)

    def _restore(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.population.load_state_dict(state["population"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.obs_stats.load_state_dict(state["obs_stats"])
        self._bc_dim = state["bc_dim"]
        if "strategy" in state:
            self.strategy.load_state_dict(state["strategy"])

    def _generation(self) -> dict:
        start = time.perf_counter()
        n, g = self.strategy.population_size, self.generation
        samples = self.population.sample(n, self.rng)
        if self.strategy.mirrored:
            env_seeds = np.repeat(self.rng.integers(0, 2**31 - 1, n // 2), 2)
        else:
            env_seeds = self.rng.integers(0, 2**31 - 1, n)
        record_mask = self.rng.random(n) < self.obs_stats.probability
        obs_mean, obs_std = self.obs_stats.snapshot()
        request = EvaluationRequest(
            g, self.population.centers(), self.population.sigma, samples, env_seeds, record_mask,
            obs_mean, obs_std, self.obs_stats.clip,
        )
        result = self.backend.evaluate(request)
        self._check(result, g)

        outcome = Outcome(torch.from_numpy(result.bc), torch.from_numpy(result.fitness))
        log_prob = self.population.log_prob(samples)
        loss = self.strategy.loss(outcome, log_prob)
        if not torch.isfinite(loss):
            raise EvaluationError(f"generation {g}: the {self.strategy.name} loss is not finite ({loss.item()})", generation=g)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        self.obs_stats.merge(result.moments[i] for i in sorted(result.moments))

        self.generation += 1
        self.last_samples, self.last_result = samples, result
        record = {
            "generation": g,
            "bc_mean": result.bc.mean(axis=0).tolist(),
            "bc_std": result.bc.std(axis=0).tolist(),
            "bc_min": result.bc.min(axis=0).tolist(),
            "bc_max": result.bc.max(axis=0).tolist(),
            "fitness_max": float(result.fitness.max()),
            "fitness_mean": float(result.fitness.mean()),
            "loss": float(loss.item()),
            "episode_length_mean": float(result.length.mean()),
            "env_steps": int(result.length.sum()),
            "seconds": time.perf_counter() - start,
            "workers_lost": self.backend.workers_lost,
        }
        if getattr(self.population, "components", 1) > 1:
            record["components"] = [
                {
                    "component": k,
                    "count": int(mask.sum()),
                    "bc_mean": result.bc[mask].mean(axis=0).tolist() if mask.any() else None,
                    "bc_std": result.bc[mask].std(axis=0).tolist() if mask.any() else None,
                    "fitness_max": float(result.fitness[mask].max()) if mask.any() else None,
                }
                for k in range(self.population.components)
                for mask in [samples.component == k]
            ]
        self.history.append(record)
        return record

    def _check(self, result, g: int) -> None:
        for name, values in (("behaviour", result.bc), ("fitness", result.fitness.reshape(-1, 1))):
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if len(bad):
                raise EvaluationError(
                    f"generation {g}: {name} of sample {bad[0]} is not finite ({values[bad[0]].tolist()}); "
                    f"{len(bad)} of {len(values)} samples affected",
                    generation=g,
                    sample=int(bad[0]),
                )
        if self._bc_dim is None:
            self._bc_dim = result.bc.shape[1]
        elif result.bc.shape[1] != self._bc_dim:
            raise EvaluationError(
                f"generation {g}: behaviour returned {result.bc.shape[1]} values, earlier generations {self._bc_dim}",
                generation=g,
            )

    # -- persistence -------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "format": CHECKPOINT_FORMAT,
            "strategy": self.strategy,
            "policy": self.policy,
            "behavior": self.behavior,
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "seed": self.seed,
            "horizon": self.horizon,
            "block_size": self.block_size,
            "noise": {"size": self.noise.size, "seed": self.noise.seed},
            "obs_settings": {"probability": self.obs_stats.probability, "clip": self.obs_stats.clip},
            "population": self.population.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "rng": self.rng.bit_generator.state,
            "obs_stats": self.obs_stats.state_dict(),
            "history": list(self.history),
            "generation": self.generation,
            "bc_dim": self._bc_dim,
        }

    def save(self, path: str | os.PathLike) -> None:
        """Save the whole driver state atomically; ``Trainer.load`` goes on bit for bit."""
        state = self.state_dict()
        state["strategy"] = cloudpickle.dumps(self.strategy)
        state["policy"] = cloudpickle.dumps(self.policy)
        state["behavior"] = self.behavior if isinstance(self.behavior, str) else cloudpickle.dumps(self.behavior)
        checkpoint.save_atomic(state, path)

    @classmethod
    def load(cls, path: str | os.PathLike, env=None, **overrides) -> "Trainer":
        """Restore a saved trainer. ``env`` defaults to the saved env id; ``overrides`` (such as
        ``workers``) are passed to the constructor."""
        state = checkpoint.load(path)
        if state.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{path} is not an evoes checkpoint of format {CHECKPOINT_FORMAT}")
        env = env if env is not None else state["env_id"]
        if env is None:
            raise ValueError(f"{path} was trained on an env without an id: pass env= to Trainer.load")
        behavior = state["behavior"]
        kwargs = dict(
            init_from=_RESTORING,
            policy=cloudpickle.loads(state["policy"]),
            behavior=behavior if isinstance(behavior, str) else cloudpickle.loads(behavior),
            seed=state["seed"],
            horizon=state["horizon"],
            env_kwargs=state["env_kwargs"],
            obs_probability=state["obs_settings"]["probability"],
            obs_clip=state["obs_settings"]["clip"],
            noise_table_size=state["noise"]["size"],
            block_size=state["block_size"],
        )
        kwargs.update(overrides)
        trainer = cls(cloudpickle.loads(state["strategy"]), env, **kwargs)
        trainer.load_state_dict(state)
        return trainer

    def load_state_dict(self, state: dict) -> None:
        if state["noise"]["seed"] != self.noise.seed or state["noise"]["size"] != self.noise.size:
            self.noise = NoiseTable(state["noise"]["size"], state["noise"]["seed"])
            self.population.noise = self.noise
            self._backend = None
        self.population.load_state_dict(state["population"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]
        self.obs_stats.load_state_dict(state["obs_stats"])
        self.history = list(state["history"])
        self.generation = state["generation"]
        self._bc_dim = state["bc_dim"]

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


class _Logger:
    """Appends history records to ``history.jsonl`` and, where TensorBoard is installed, its events."""

    def __init__(self, log_dir):
        os.makedirs(log_dir, exist_ok=True)
        self.file = open(os.path.join(log_dir, "history.jsonl"), "a", buffering=1)
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(log_dir)
        except ImportError:
            self.writer = None

    def write(self, record: dict) -> None:
        self.file.write(json.dumps(record) + "\n")
        if self.writer is not None:
            g = record["generation"]
            for key in ("fitness_max", "fitness_mean", "loss", "env_steps", "seconds"):
                self.writer.add_scalar(key, record[key], g)
            for j, (m, s) in enumerate(zip(record["bc_mean"], record["bc_std"])):
                self.writer.add_scalar(f"bc_mean/{j}", m, g)
                self.writer.add_scalar(f"bc_std/{j}", s, g)

    def close(self) -> None:
        self.file.close()
        if self.writer is not None:
            self.writer.close()
