"""Policies: arguments refused by name, factories returning what is not a policy, and a forward that
raises or returns the wrong actions, named with generation and sample on each backend and engine."""

import functools
import re

import gymnasium as gym
import numpy as np
import pytest

from evoes import EvaluationError, Trainer
from evoes.policies import ConstantPolicy, LinearPolicy, MLPPolicy
from refusals import bad_env, raises, tiny

CHEETAH = "evoes/HalfCheetah-v5"
NAN, INF = float("nan"), float("inf")


OBS, ACT = gym.spaces.Box(-1, 1, (3,)), gym.spaces.Box(-1, 1, (2,))


POLICY_CASES = (
    [(MLPPolicy, "hidden", v, ValueError) for v in [(-5,), (0,), (64, 0), [8, -1], (np.int64(-3),)]]
    + [
        (MLPPolicy, "hidden", v, TypeError)
        for v in [(2.5,), ("64",), (True,), (np.bool_(True),), "64", 64, None, {64}, (None,)]
    ]
    + [
        (MLPPolicy, "init_std", v, ValueError)
        for v in [(NAN, 0.01), (1.0, INF), (-1.0, 0.01), (1.0, -INF), (1.0,), (1.0, 0.1, 0.1)]
    ]
    + [(MLPPolicy, "init_std", v, TypeError) for v in [1.0, ("1", 0.01), (True, 0.01), None, (1.0, None)]]
    + [(LinearPolicy, "init_std", v, ValueError) for v in [NAN, INF, -0.1, np.float32("nan")]]
    + [(LinearPolicy, "init_std", v, TypeError) for v in ["0.01", True, None, (0.01,)]]
    + [(ConstantPolicy, "init", v, ValueError) for v in [NAN, INF, -INF, 1e39]]
    + [(ConstantPolicy, "init", v, TypeError) for v in ["0", True, None, [0.0]]]
)


@pytest.mark.parametrize(
    "cls,name,value,error", POLICY_CASES, ids=[f"{c.__name__}-{n}={v!r}"[:50] for c, n, v, _ in POLICY_CASES]
)
def test_policy_argument_refused(cls, name, value, error):
    raises(error, lambda: cls(OBS, ACT, **{name: value}), name)
    factory = functools.partial(cls, **{name: value})
    raises(error, lambda: Trainer(tiny(), bad_env(), policy=factory, workers=0), name)  # the same through the Trainer


def test_policy_arguments_accept_numpy_and_build_what_they_say():
    policy = MLPPolicy(OBS, ACT, hidden=np.array([4, 5]), init_std=(np.float32(0.5), np.float64(0.0)))
    assert policy.hidden == (4, 5) and all(type(h) is int for h in policy.hidden)
    assert policy.num_params == 3 * 4 + 4 + 4 * 5 + 5 + 5 * 2 + 2 and policy.init_std == (0.5, 0.0)
    assert LinearPolicy(OBS, ACT, init_std=np.float32(0.25)).init_std == (1.0, 0.25)
    assert ConstantPolicy(OBS, ACT, init=np.int64(2)).initial_params(np.random.default_rng(0)).tolist() == [2.0, 2.0]


class NaNPolicy(LinearPolicy):
    def initial_params(self, rng):
        params = super().initial_params(rng)
        params[1] = np.nan
        return params


def test_policy_whose_initial_parameters_are_not_finite_is_refused_at_construction():
    raises(
        ValueError,
        lambda: Trainer(tiny(), bad_env(), policy=NaNPolicy, workers=0),
        "NaNPolicy.initial_params",
        "1 non-finite",
    )


FACTORY_RETURNS = [3, None, "mlp", MLPPolicy, OBS, [LinearPolicy(OBS, ACT)]]


@pytest.mark.parametrize("value", FACTORY_RETURNS, ids=[repr(v)[:30] for v in FACTORY_RETURNS])
def test_policy_factory_returning_a_non_policy_is_named(value):
    def factory(observation_space, action_space):
        return value

    error = raises(
        TypeError,
        lambda: Trainer(tiny(), bad_env(), policy=factory, workers=0),
        "policy factory 'factory' returned",
        "not a Policy",
    )
    assert type(value).__name__ in str(error)


class Misbehaving(LinearPolicy):
    """A linear policy whose forward misbehaves in its third step (``kind``): raises, returns one
    output too many, or strings; ``"bind"``: raises when bound to a block's parameters."""

    kind = "raise"

    def forward(self, params):
        if self.kind == "bind":
            raise ArithmeticError("no parameters today")
        run, calls, kind, n = super().forward(params), [], self.kind, self.action_dim

        def act(obs):
            calls.append(1)
            out = run(obs)
            if len(calls) < 3:
                return out
            if kind == "raise":
                raise ArithmeticError("policy blew up")
            if kind == "wide":
                return np.zeros((len(obs), n + 1), np.float32)
            return np.full((len(obs), n), "a")

        return act


def _misbehaving(kind):
    return type(f"Misbehaving_{kind}", (Misbehaving,), {"kind": kind, "__module__": __name__})


for _kind in ("raise", "wide", "text", "bind"):
    globals()[f"Misbehaving_{_kind}"] = _misbehaving(_kind)  # importable by name, so worker processes unpickle it


POLICY_FAULTS = [
    (
        "raise",
        ["policy Misbehaving_raise raised ArithmeticError: policy blew up", "(in step 2 at generation 0, samples "],
    ),
    (
        "wide",
        [
            "policy Misbehaving_wide forward returned outputs of shape (",
            "but the action space",
            "in step 2 at generation 0",
        ],
    ),
    ("text", ["policy Misbehaving_text forward returned <U1 values, not real numbers", "in step 2"]),
    (
        "bind",
        ["policy Misbehaving_bind raised ArithmeticError: no parameters today", "when bound to the block's parameters"],
    ),
]


POLICY_CASES = [
    (kind, words, f"serial-{engine}") for kind, words in POLICY_FAULTS for engine in ("gymnasium", "mujoco")
] + [(*POLICY_FAULTS[0], "process-gymnasium"), (*POLICY_FAULTS[1], "process-mujoco")]  # workers cost seconds each


@pytest.mark.parametrize("kind,words,where", POLICY_CASES, ids=[f"{k}-{w}" for k, _, w in POLICY_CASES])
def test_a_policy_that_raises_or_returns_the_wrong_actions_is_named_with_generation_and_sample(kind, words, where):
    backend, engine = where.split("-")
    env = bad_env() if engine == "gymnasium" else CHEETAH
    trainer = Trainer(
        tiny(),
        env,
        policy=globals()[f"Misbehaving_{kind}"],
        noise_table_size=2**14,
        horizon=5,
        engine=engine,
        workers=0 if backend == "serial" else 2,
        block_size=2,
    )
    with trainer:
        error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), *words)
    assert error.generation == 0 and error.sample in (0, 2) and trainer.generation == 0
    if "samples " in words[-1]:  # the block that failed first (with two workers, either) is the one named
        assert f"samples {error.sample}-{error.sample + 1})" in str(error)
    if backend == "serial":
        assert error.__cause__ is not None
    else:
        assert re.search(r"\(in worker process \d+ \(pid \d+\); its traceback follows\)", str(error))


def test_a_discrete_policy_with_the_wrong_number_of_logits_is_named():
    class ThreeLogits(LinearPolicy):
        def forward(self, params):
            return lambda obs: np.zeros((len(obs), 3), np.float32)

    trainer = Trainer(tiny(), "CartPole-v1", policy=ThreeLogits, workers=0, noise_table_size=2**14, horizon=3)
    raises(
        EvaluationError,
        lambda: trainer.fit(1, progress=False),
        "policy ThreeLogits forward returned outputs of shape (",
        "Discrete(2) needs (",
        "2 logits per observation",
        "in step 0 at generation 0",
    )
