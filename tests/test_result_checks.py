"""What envs and user code return during rollouts is checked as it arrives: a bad observation,
reward, behaviour, fitness or break of Gymnasium's API is named with the env, the generation and the
sample, a user function that raises is named as the user's, no worker process is left behind and the
checkpoint saved before is left byte for byte as it was."""

import math
import multiprocessing
import os
import re

import gymnasium as gym
import numpy as np
import pytest
import torch

from evoes import EvaluationError, StandardES, Trainer
from evoes.util import validation
from evoes.util.errors import UserCodeError
from evoes.util.user_code import env_from_factory
from helpers import BadEnv
from refusals import bad_env, on_bad_env, raises, tiny

ENV = "evoes/InterferencePattern-v0"
NAN, INF = float("nan"), float("inf")


class Poisoned:
    """A behaviour returning the final observation for its first ``after`` calls, then ``value``."""

    __name__ = "poisoned"

    def __init__(self, value, after=4):
        self.value, self.after, self.calls = value, after, 0

    def __call__(self, episode):
        self.calls += 1
        return np.asarray(episode.observation, dtype=float) if self.calls <= self.after else self.value


class Lengths:
    """A behaviour of ``lengths[i]`` zeros on its i-th call (the last length after that)."""

    __name__ = "lengths"

    def __init__(self, lengths):
        self.lengths, self.calls = list(lengths), 0

    def __call__(self, episode):
        self.calls += 1
        return np.zeros(self.lengths[min(self.calls, len(self.lengths)) - 1])


class LongerInOneWorker:
    """One length everywhere in generation 0; in generation 1 the worker that wins ``token`` returns 2 values."""

    __name__ = "longer_in_one_worker"

    def __init__(self, token, per_generation):
        self.token, self.per_generation, self.calls, self.won = token, per_generation, 0, None

    def __call__(self, episode):
        self.calls += 1
        if self.calls <= self.per_generation:
            return np.zeros(1)
        if self.won is None:
            try:
                os.close(os.open(self.token, os.O_CREAT | os.O_EXCL))
                self.won = True
            except FileExistsError:
                self.won = False
        return np.zeros(2 if self.won else 1)


@pytest.mark.parametrize(
    "factory,what",
    [
        (lambda: 3, "3 (int)"),
        (lambda: None, "None (NoneType)"),
        (lambda: "CartPole-v1", "'CartPole-v1' (str)"),
        (lambda: BadEnv, "(type)"),
        (lambda: gym.spaces.Box(-1, 1, (2,)), "(Box)"),
        (lambda: gym.make_vec("CartPole-v1", num_envs=2), "VectorEnv"),
    ],
)
def test_env_factory_that_does_not_return_an_env(factory, what):
    error = raises(
        TypeError,
        lambda: Trainer(tiny(), factory, policy="linear", workers=0),
        "env factory",
        "<lambda>",
        what,
        "not a gymnasium.Env",
    )
    assert "close" not in str(error)


def test_env_factory_that_stops_returning_envs_is_named_in_rollouts():
    calls = []

    def flaky():
        calls.append(1)
        return BadEnv() if len(calls) == 1 else 3

    trainer = Trainer(tiny(), flaky, policy="linear", noise_table_size=2**14, workers=0)
    raises(TypeError, lambda: trainer.fit(1, progress=False), "env factory", "flaky", "3 (int)")


def _alive_children():
    return [p for p in multiprocessing.active_children() if p.is_alive()]


def _fails_cleanly(tmp_path, trainer, pattern_words, generation=1, sample=0):
    """Save, fail while going on from that checkpoint; the checkpoint is unchanged and no worker is left."""
    path = tmp_path / "ck.pt"
    trainer.fit(1, progress=False)
    trainer.save(path, allow_pickle=True)  # the behaviours here are unregistered callables
    before = path.read_bytes()
    pids = [p.pid for p in getattr(trainer._backend, "processes", [])]
    error = raises(
        EvaluationError, lambda: trainer.fit(2, progress=False, checkpoint_path=path, allow_pickle=True), *pattern_words
    )
    assert f"generation {generation}" in str(error) and error.generation == generation
    if sample is not None:
        assert re.search(rf"\bsamples? {sample}\b", str(error)) and error.sample == sample
    assert path.read_bytes() == before
    assert trainer._backend is None and not _alive_children()
    assert not any(os.path.exists(f"/proc/{pid}") for pid in pids)
    return error


OBSERVATION_CASES = [
    ("obs", np.zeros(2, np.float32), "shape (2,)"),
    ("obs", np.zeros((3, 1), np.float32), "shape (3, 1)"),
    ("obs", np.float32(1.0), "shape ()"),
    ("obs", [0.0, 1.0, 2.0, 3.0], "shape (4,)"),
    ("obs", np.array(["a", "b", "c"]), "<U1 values"),
    ("obs", ["a", "b", "c"], "<U1 values"),
    ("obs", None, "object values"),
    ("obs", [[1.0], [1.0, 2.0]], "not an array"),
    ("obs", np.zeros(3, np.complex64), "complex64 values"),
    ("reset_obs", np.zeros(4, np.float32), "shape (4,)"),
    ("reset_obs", "abc", "<U3 values"),
]


@pytest.mark.parametrize(
    "fault,value,words", OBSERVATION_CASES, ids=[f"{f}={v!r}"[:40] for f, v, _ in OBSERVATION_CASES]
)
def test_observation_of_wrong_shape_or_type(tmp_path, fault, value, words):
    trainer = on_bad_env(tiny(), fault, value)
    error = _fails_cleanly(tmp_path, trainer, ["env BadEnv", words])
    assert ("in reset" if fault == "reset_obs" else "in step 1") in str(error)
    if "shape" in words:
        assert "observation space declares (3,)" in str(error)


REWARD_CASES = ["1.0", "abc", None, 1 + 2j, NAN, INF, -INF, np.float32("nan"), np.array([1.0, 2.0]), [1.0], {"r": 1}]


@pytest.mark.parametrize("value", REWARD_CASES, ids=[repr(v)[:30] for v in REWARD_CASES])
def test_reward_that_is_not_a_finite_number(tmp_path, value):
    trainer = on_bad_env(tiny(StandardES), "reward", value)
    expected = "non-finite reward" if isinstance(value, (float, np.floating)) else "not a real number"
    _fails_cleanly(tmp_path, trainer, ["env BadEnv", "in step 1", expected])


BEHAVIOUR_CASES = [
    ([], "empty array"),
    (np.array([]), "empty array"),
    (np.zeros((0,)), "empty array"),
    ("abc", "not an array of numbers"),
    (b"abc", "not an array of numbers"),
    (None, "not an array of numbers"),
    (["a", "b"], "<U1 values"),
    (np.array(["1.0"]), "<U3 values"),
    (1 + 2j, "complex128 values"),
    ([1.0, 2j], "complex128 values"),
    (np.zeros(2, np.complex64), "complex64 values"),
    ([1.0, None], "object values"),
    ({"x": 1.0}, "object values"),
    (object(), "object values"),
    ([[1.0], [2.0, 3.0]], "not an array of numbers"),
    (np.zeros((2, 2)), "1-D array"),
    (torch.zeros(2, 2), "1-D array"),
    ([NAN, 1.0, 2.0], "non-finite value"),
    (np.array([0.0, INF, 0.0]), "non-finite value"),
    (torch.tensor([0.0, 0.0, -INF]), "non-finite value"),
]


@pytest.mark.parametrize("value,words", BEHAVIOUR_CASES, ids=[repr(v)[:30] for v, _ in BEHAVIOUR_CASES])
def test_behaviour_returning_what_is_not_a_vector_of_numbers(tmp_path, value, words):
    trainer = on_bad_env(tiny(), behavior=Poisoned(value))
    _fails_cleanly(tmp_path, trainer, ["env BadEnv", "behaviour 'poisoned'", words])


FITNESS_CASES = [
    ([1.0, 2.0], "must return a scalar"),
    ("high", "not an array"),
    (None, "not an array"),
    (NAN, "non-finite"),
    (1j, "complex"),
]


@pytest.mark.parametrize("value,words", FITNESS_CASES, ids=[repr(v)[:30] for v, _ in FITNESS_CASES])
def test_fitness_that_is_not_one_finite_number(tmp_path, value, words):
    trainer = on_bad_env(tiny(StandardES, fitness=_fitness(value)))
    _fails_cleanly(tmp_path, trainer, ["env BadEnv", "fitness", words])


def _fitness(value):
    calls = []

    def fitness(episode):
        calls.append(1)
        return episode.total_return if len(calls) <= 4 else value

    return fitness


@pytest.mark.parametrize(
    "lengths,block_size,words,sample",
    [
        ([1] * 5 + [2], 8, ["returned 2 values for sample 1 but 1 for sample 0"], 1),  # within a block
        ([1] * 6 + [2], 2, ["returned 2 values for samples 2-3 but 1 for samples 0-1"], 2),  # between blocks
        (
            [1] * 4 + [2],
            8,
            ["returned 2 values at generation 1, 1 in earlier generations"],
            None,
        ),  # between generations
    ],
)
def test_behaviour_whose_length_changes(tmp_path, lengths, block_size, words, sample):
    if sample is None:
        lengths = [1] * 4 + [2] * 4
    trainer = on_bad_env(tiny(), behavior=Lengths(lengths), block_size=block_size)
    _fails_cleanly(
        tmp_path, trainer, ["env BadEnv", "behaviour 'lengths'", "same number of values", *words], sample=sample
    )


def test_observation_of_wrong_shape_on_worker_processes(tmp_path):
    trainer = on_bad_env(tiny(), "obs", np.zeros(5, np.float32), workers=2, block_size=2)
    error = _fails_cleanly(
        tmp_path, trainer, ["env BadEnv", "shape (5,)", "observation space declares (3,)"], sample=None
    )
    assert error.sample in (0, 2) and f"sample {error.sample}" in str(error)  # every block fails: the first reported
    assert re.search(
        r"\(in worker process \d+ \(pid \d+\); its traceback follows\)", str(error)
    )  # whichever worker drew the block
    assert "Traceback" in str(error)


def test_behaviour_length_differing_between_workers(tmp_path):
    behaviour = LongerInOneWorker(str(tmp_path / "token"), per_generation=2)
    trainer = on_bad_env(tiny(), behavior=behaviour, workers=2, block_size=2)
    error = _fails_cleanly(
        tmp_path, trainer, ["env BadEnv", "behaviour 'longer_in_one_worker'", "samples 2-3", "samples 0-1"], sample=2
    )
    assert "same number of values" in str(error)


def test_checks_cost_nothing_on_good_values():
    assert math.isclose(validation.real("x", np.float32(0.5)), 0.5)
    env = env_from_factory(lambda: BadEnv())
    assert isinstance(env, BadEnv)


class UserBug(Exception):
    def __init__(self, code):  # an exception class whose constructor the wrapper must not call again
        super().__init__(f"user bug {code}")


USER_EXCEPTIONS = [
    ValueError("bad value"),
    KeyError("missing"),
    ZeroDivisionError("division by zero"),
    UserBug(7),
    OSError(5, "io"),
]


def _raising(error, name):
    def fn(*args):
        raise error

    fn.__name__ = name
    return fn


@pytest.mark.parametrize("exception", USER_EXCEPTIONS, ids=[type(e).__name__ for e in USER_EXCEPTIONS])
@pytest.mark.parametrize("where", ["behavior", "fitness"])
def test_behaviour_or_fitness_that_raises_is_named_as_the_users_with_its_traceback(exception, where):
    fn = _raising(exception, "mybc")
    strategy = tiny(StandardES, fitness=fn) if where == "fitness" else tiny()
    trainer = on_bad_env(strategy, **({"behavior": fn} if where == "behavior" else {}))
    kind = "fitness" if where == "fitness" else "behaviour"
    error = raises(
        EvaluationError, lambda: trainer.fit(1, progress=False), f"{kind} 'mybc'", f"raised {type(exception).__name__}"
    )
    assert error.__cause__ is exception and trainer.generation == 0


@pytest.mark.parametrize("exception", USER_EXCEPTIONS, ids=[type(e).__name__ for e in USER_EXCEPTIONS])
@pytest.mark.parametrize("where", ["policy factory", "env factory", "stop", "callback"])
def test_user_function_that_raises_is_named_and_chained_and_still_its_class(exception, where):
    fn = _raising(exception, "mine")
    if where == "policy factory":
        call = lambda: Trainer(tiny(), bad_env(), policy=fn, workers=0)  # noqa: E731
    elif where == "env factory":
        call = lambda: Trainer(tiny(), fn, policy="linear", workers=0)  # noqa: E731
    else:
        trainer = on_bad_env(tiny())
        call = lambda: trainer.fit(2, progress=False, **{where: fn})  # noqa: E731
    error = raises(UserCodeError, call, f"{where} 'mine' raised {type(exception).__name__}")
    assert error.__cause__ is exception and isinstance(error, type(exception))
    if where in ("stop", "callback"):
        assert "after generation 0" in str(error)


def test_behaviour_that_raises_on_a_worker_process_is_named_with_its_traceback():
    trainer = on_bad_env(tiny(), behavior=_raising(ValueError("no x here"), "mybc"), workers=2, block_size=2)
    error = raises(
        EvaluationError, lambda: trainer.fit(1, progress=False), "behaviour 'mybc'", "raised ValueError", "no x here"
    )
    assert "Traceback" in str(error)
    trainer.close()


def test_an_error_of_evoes_raised_inside_a_user_function_passes_unchanged():
    def factory(observation_space, action_space):
        return Trainer(tiny(), ENV, workers=-1)  # evoes's own ValueError is a plain ValueError, not evoes's module

    def checked(record):
        raise EvaluationError("already named", generation=0)

    raises(
        UserCodeError,
        lambda: Trainer(tiny(), bad_env(), policy=factory, workers=0),
        "policy factory 'factory' raised ValueError",
    )
    error = raises(EvaluationError, lambda: on_bad_env(tiny()).fit(1, progress=False, stop=checked), "already named")
    assert not isinstance(error, UserCodeError)


class OldApiEnv(BadEnv):
    """``fault`` breaks Gymnasium's API from the second episode on: ``step4`` (gym's old four
    values), ``reset_obs_only``, ``terminated_array``, ``info_none``."""

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed)
        return obs if self.fault == "reset_obs_only" and self.episodes >= 2 else (obs, info)

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        if self.episodes >= 2 and self.t == 2:
            if self.fault == "step4":
                return obs, reward, terminated or truncated, info
            if self.fault == "terminated_array":
                return obs, reward, np.array([False, True]), truncated, info
            if self.fault == "info_none":
                return obs, reward, terminated, truncated, None
        return obs, reward, terminated, truncated, info


API_FAULTS = [
    (
        "step4",
        [
            "returned 4 values, not the 5 of Gymnasium's API (observation, reward, terminated, truncated, info)",
            "in step 1",
        ],
        0,
    ),
    ("reset_obs_only", ["not the tuple (observation, info) of Gymnasium's API", "in reset"], 0),
    ("terminated_array", ["returned terminated=array([False,  True]) (ndarray), not True or False", "in step 1"], 0),
    ("info_none", ["returned an info that is None (NoneType), not a dict", "in step 1"], 0),
]  # on worker processes the same checks run in the same batch code (see test_observation_of_wrong_shape_on_worker_processes)


@pytest.mark.parametrize("fault,words,workers", API_FAULTS, ids=[f"{f}-workers{w}" for f, _, w in API_FAULTS])
def test_an_env_that_breaks_gymnasiums_api_is_named_with_generation_and_sample(tmp_path, fault, words, workers):
    trainer = Trainer(
        tiny(), lambda: OldApiEnv(fault), policy="linear", noise_table_size=2**14, workers=workers, block_size=2
    )
    with trainer:
        error = raises(EvaluationError, lambda: trainer.fit(2, progress=False), "env OldApiEnv", *words)
    assert error.generation in (0, 1) and error.sample is not None and f"sample {error.sample}" in str(error)
