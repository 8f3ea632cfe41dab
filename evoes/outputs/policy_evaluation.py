"""``evaluate_policy``: a trained policy's return over episodes, as stable-baselines3's
``evaluate_policy`` gives it, and the behaviours of those episodes when asked.

The episodes are rolled out by the engine the training would use (mujoco for an id it supports,
else the env's own ``step``), with the policy's observation statistics read and never updated,
from episode seeds drawn from ``seed``: the same call gives the same numbers.
"""

import typing

import numpy as np

from evoes.util import validation
from evoes.behaviors import get_behavior
from evoes.engines import make_engine, planned
from evoes.envs.resolve import resolve_env
from evoes.rollouts.messages import Block, EvaluationResult, WorkerSpec, blocks
from evoes.outputs.mean_policy import MeanPolicy, of_trainer


def evaluate_policy(
    policy: typing.Any,
    env: typing.Any = None,
    n_episodes: int = 10,
    deterministic: bool = True,
    *,
    return_episode_rewards: bool = False,
    return_bcs: bool = False,
    behavior: str | typing.Callable | None = None,
    horizon: int | None = None,
    seed: int = 0,
    env_kwargs: dict | None = None,
    component: int | None = None,
    engine: str = "auto",
):
    """Run ``policy`` for ``n_episodes`` episodes on ``env``; ``(mean_return, std_return)``.

    Args:
        policy: a ``Trainer`` (its mean policy, mixture ``component``'s centre) or a loaded
            policy (``evoes.load_policy``).
        env: a Gymnasium id, an env instance, a factory or a vector env, as ``Trainer`` takes;
            ``None`` for the env the policy was trained on (its id and ``env_kwargs``).
        n_episodes: the number of episodes, each from its own seed.
        deterministic: accepted as stable-baselines3 has it; evoes policies always act deterministically.
        return_episode_rewards: return the per-episode returns and lengths (two lists) instead
            of their mean and standard deviation, as stable-baselines3 does.
        return_bcs: add a last element, the episodes' behaviours, an ``(n_episodes, bc_dim)`` array.
        behavior: the behaviour ``return_bcs`` computes (a registered name or a function of an
            ``Episode``); by default the trainer's, else the env's preset's, else ``final_obs``.
        horizon: the most steps an episode runs; by default the training's (a trainer's, or
            the one an exported policy recorded), else the env's preset's, else the env's own limit.
        seed: the seed the episodes' seeds are drawn from.

    Raises:
        ValueError: the env's observations or actions are not those the policy was trained with.
    """
    n_episodes = validation.positive_int("n_episodes", n_episodes)
    validation.boolean("deterministic", deterministic)
    return_episode_rewards = validation.boolean("return_episode_rewards", return_episode_rewards)
    return_bcs = validation.boolean("return_bcs", return_bcs)
    horizon = validation.optional(validation.positive_int, "horizon", horizon)
    seed = validation.non_negative_int("seed", seed)
    acting, env, env_kwargs, horizon, behavior = _defaults(policy, env, env_kwargs, horizon, behavior, component)
    resolved = resolve_env(env, env_kwargs)
    if horizon is None and resolved.preset is not None:
        horizon = resolved.preset.horizon
    if behavior is None:
        behavior = resolved.preset.behavior if resolved.preset is not None else "final_obs"
    setup = planned(resolved, engine, None, n_episodes, check=lambda probe, name: _check_spaces(acting, probe, name))
    plan = setup.plan
    spec = WorkerSpec(
        env_factory=setup.factory,
        env_name=f"{setup.name} (evaluate_policy)",
        policy=acting.policy,
        behavior=get_behavior(behavior),
        behavior_name=behavior if isinstance(behavior, str) else getattr(behavior, "__name__", "behavior"),
        fitness=get_behavior("episode_return"),
        fitness_name="episode_return",
        noise_size=0,
        noise_seed=0,
        horizon=horizon,
        block_size=plan.block_size,
        engine=plan.engine,
    )
    result = _roll_out(
        spec,
        plan.envs,
        acting,
        np.random.default_rng(seed).integers(0, 2**31 - 1, n_episodes),
        close=resolved.instance is None,
    )
    returns = result.fitness.astype(np.float64)
    out = (
        ([float(r) for r in returns], [int(n) for n in result.length])
        if return_episode_rewards
        else (float(returns.mean()), float(returns.std()))
    )
    return (*out, result.bc) if return_bcs else out


def _defaults(policy, env, env_kwargs, horizon, behavior, component):
    """The acting policy and, where not given, the env, kwargs, horizon and behaviour of its training."""
    from evoes.run.trainer import Trainer

    if isinstance(policy, Trainer):
        acting = of_trainer(policy, component)
        if env is None:
            if policy.env_id is not None:
                env, env_kwargs = policy.env_id, {**policy.env_kwargs, **(env_kwargs or {})}
            else:
                env = policy.env_source
        horizon = horizon if horizon is not None else policy.horizon
        behavior = behavior if behavior is not None else policy.behavior
        return acting, env, env_kwargs, horizon, behavior
    if not isinstance(policy, MeanPolicy):
        raise TypeError(
            f"policy must be an evoes Trainer or a loaded policy (evoes.load_policy), got {policy!r} "
            f"({type(policy).__name__})"
        )
    if component is not None:
        raise ValueError(
            "component= chooses a mixture component of a Trainer; an exported policy is one component already"
        )
    if env is None:
        if policy.env_id is None:
            raise ValueError(f"{policy.source} was trained on an env without an id: pass env=")
        env, env_kwargs = policy.env_id, {**getattr(policy, "env_kwargs", {}), **(env_kwargs or {})}
    horizon = horizon if horizon is not None else getattr(policy, "horizon", None)
    return policy, env, env_kwargs, horizon, behavior


def _check_spaces(acting: MeanPolicy, env, name: str) -> None:
    """Refuse an env whose observations or actions are not the policy's, naming both."""
    trained = f"{acting.source} (trained on {acting.env_id or 'an env without an id'})"
    shape = tuple(env.observation_space.shape or ())
    if int(np.prod(shape)) != acting.obs_dim:
        raise ValueError(
            f"env {name} gives observations of shape {shape}, and {trained} takes {acting.observation_shape}"
        )
    mine, theirs = acting.policy.action_space, env.action_space
    if (
        type(mine) is not type(theirs)
        or getattr(mine, "shape", None) != getattr(theirs, "shape", None)
        or getattr(mine, "n", None) != getattr(theirs, "n", None)
    ):
        raise ValueError(f"env {name} has actions {theirs}, and {trained} acts in {mine}")


def _roll_out(spec: WorkerSpec, envs, acting: MeanPolicy, env_seeds: np.ndarray, close: bool) -> EvaluationResult:
    """Every episode of ``env_seeds`` with ``acting``'s parameters, block by block."""
    engine = make_engine(spec, envs)
    try:
        parts = []
        for index in blocks(len(env_seeds), spec.block_size):
            params = np.repeat(acting.params[None, :], len(index), axis=0)
            parts.append(
                engine.run(
                    Block(0, index, params, env_seeds[index], np.zeros(len(index), dtype=bool), acting.normalization)
                )
            )
        return EvaluationResult.concat(parts)
    finally:
        if close:
            engine.close()
