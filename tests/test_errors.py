"""Bad input is refused with the right words: before any work, naming the argument, the value and
what is allowed; during rollouts, naming the env, the generation and the sample, with no worker
process left behind and the checkpoint saved before left byte for byte as it was."""

import math
import re
import multiprocessing
import os

import gymnasium as gym
import numpy as np
import pytest
import torch

from evoes import GMM, EvaluationError, InsufficientMemoryError, MaxEnt, MaxVar, StandardES, Trainer
from evoes.run import resources
from evoes.util import validation
from evoes.rollouts.result_checks import env_from_factory

ENV = "evoes/InterferencePattern-v0"
NAN, INF = float("nan"), float("inf")


class BadEnv(gym.Env):
    """Five-step episodes; from its second episode on, ``fault`` puts ``value`` in the
    observation (``"obs"``: at step 2, ``"reset_obs"``: at reset) or the reward (at step 2)."""

    def __init__(self, fault=None, value=None):
        self.fault, self.value = fault, value
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.episodes = 0

    def _faulty(self, kind):
        return self.fault == kind and self.episodes >= 2

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.episodes += 1
        self.t = 0
        obs = self.np_random.normal(size=3).astype(np.float32)
        return (self.value if self._faulty("reset_obs") else obs), {}

    def step(self, action):
        self.t += 1
        obs, reward = self.np_random.normal(size=3).astype(np.float32), float(np.sum(action))
        if self.t == 2 and self._faulty("obs"):
            obs = self.value
        if self.t == 2 and self._faulty("reward"):
            reward = self.value
        return obs, reward, False, self.t >= 5, {}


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


def small(cls=MaxVar, **kwargs):
    return cls(**{"population_size": 4, "sigma": 0.1, "lr": 0.05, **kwargs})


def bad_env(fault=None, value=None):
    return lambda: BadEnv(fault, value)


def on_bad_env(strategy, fault=None, value=None, **kwargs):
    """A trainer on ``BadEnv`` with a linear policy and a small noise table: cheap to build."""
    return Trainer(strategy, bad_env(fault, value), policy="linear", noise_table_size=2**14, **{"workers": 0, **kwargs})


def raises(error, call, *words):
    with pytest.raises(error) as info:
        call()
    message = str(info.value)
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    return info.value


# -- hyperparameters: refused before any work, naming the argument --------------------------------
def _numbers(name, *, positive=True, integer=False):
    bad_type = [True, False, np.bool_(True), "1", "0.1", None, [1], (1,), 1 + 2j, torch.tensor([1.0, 2.0])]
    if integer:
        bad_type += [16.0, 2.5, np.float64(4.0)]
    bad_value = [-1, -(10**6)] + ([0] if positive else []) + ([] if integer else [NAN, INF, -INF, np.float32("nan")])
    return [(name, v, TypeError) for v in bad_type] + [(name, v, ValueError) for v in bad_value]


STRATEGY_CASES = (
    _numbers("population_size", integer=True)
    + [("population_size", 1, ValueError), ("population_size", 7, ValueError)]
    + _numbers("sigma") + _numbers("lr") + _numbers("l2", positive=False)
    + [("mirrored", v, TypeError) for v in ("no", "yes", 0, 1, None, [True], np.int64(1))]
    + [("optimizer", v, ValueError) for v in ("adma", "Adam", "rmsprop", "")]
    + [("optimizer", v, TypeError) for v in (None, 1, torch.optim.Adam)]
    + [("fitness", v, TypeError) for v in (1, 1.5, [1], b"final_x")]
)


@pytest.mark.parametrize("name,value,error", STRATEGY_CASES, ids=[f"{n}={v!r}"[:40] for n, v, _ in STRATEGY_CASES])
def test_shared_hyperparameter_refused(name, value, error):
    kwargs = {"population_size": 8, name: value}
    message = str(raises(error, lambda: MaxVar(**kwargs), name))
    shown = [repr(value), str(value)] + ([str(float(value))] if isinstance(value, (int, float, np.floating)) else [])
    assert isinstance(value, (torch.Tensor, type)) or any(text in message for text in shown), message


SPECIFIC_CASES = (
    [(MaxEnt, "kernel_std", v, e) for _, v, e in _numbers("kernel_std")]
    + [(MaxEnt, "kernel", v, ValueError) for v in ("gausian", "Gaussian", "authours", "rbf")]
    + [(MaxEnt, "kernel", v, TypeError) for v in (None, 1.0)]
    + [(cls, "bc_normalizer", v, ValueError) for cls in (MaxVar, MaxEnt) for v in ("whitten", "ranks", "zscore")]
    + [(cls, "bc_normalizer", v, TypeError) for cls in (MaxVar, MaxEnt) for v in (None, 0)]
    + [(GMM, "components", v, e) for _, v, e in _numbers("components", integer=True)]
    + [(GMM, "base", v, ValueError) for v in ("maxnet", "max_var")]
    + [(GMM, "base", v, TypeError) for v in (1, GMM(population_size=8))]
)


@pytest.mark.parametrize("cls,name,value,error", SPECIFIC_CASES, ids=[f"{c.__name__}-{n}={v!r}"[:40] for c, n, v, _ in SPECIFIC_CASES])
def test_strategy_specific_argument_refused(cls, name, value, error):
    raises(error, lambda: cls(population_size=8, **{name: value}), "base" if name == "base" else name)


@pytest.mark.parametrize(
    "call,words",
    [
        (lambda: MaxVar(optimizer="adma"), ["optimizer", "'adma'", "did you mean 'adam'?"]),
        (lambda: MaxEnt(kernel="gausian"), ["kernel", "did you mean 'gaussian'?"]),
        (lambda: MaxVar(bc_normalizer="whitten"), ["bc_normalizer", "did you mean 'whiten'?"]),
        (lambda: Trainer("maxnet", ENV), ["unknown strategy 'maxnet'", "did you mean 'maxent'?"]),
        (lambda: GMM(base="maxvr"), ["unknown base strategy 'maxvr'", "did you mean 'maxvar'?"]),
        (lambda: Trainer(small(), ENV, behavior="final_ob", workers=0), ["unknown behaviour 'final_ob'", "did you mean 'final_obs'"]),
        (lambda: Trainer(small(StandardES, fitness="episode_retrun"), ENV, workers=0), ["did you mean 'episode_return'?"]),
        (lambda: Trainer(small(), ENV, policy="mpl", workers=0), ["unknown policy 'mpl'", "did you mean 'mlp'?"]),
        (lambda: Trainer(small(), ENV, policy="xyz", workers=0), ["unknown policy 'xyz'", "'constant', 'linear', 'mlp'"]),
    ],
)
def test_unknown_names_suggest_the_closest(call, words):
    raises(ValueError, call, *words)


def test_numpy_and_0d_numbers_are_accepted_and_normalised():
    strategy = MaxEnt(population_size=np.int64(16), sigma=np.float32(0.5), lr=torch.tensor(0.01), l2=np.int8(0),
                      kernel_std=np.float64(1.0), mirrored=np.bool_(True))
    assert type(strategy.population_size) is int and strategy.population_size == 16
    assert all(type(getattr(strategy, k)) is float for k in ("sigma", "lr", "l2", "kernel_std"))
    assert strategy.mirrored is True
    assert GMM(components=np.int32(3), population_size=8).components == 3
    trainer = Trainer(small(), ENV, seed=np.int64(3), workers=np.int64(0), horizon=np.int32(5), block_size=np.uint8(4),
                      noise_table_size=np.int64(2**12), obs_probability=np.float32(0.5), obs_clip=np.int64(3))
    assert (trainer.seed, trainer.workers, trainer.horizon, trainer.block_size, trainer.noise.size) == (3, 0, 5, 4, 2**12)
    assert all(type(v) is int for v in (trainer.seed, trainer.workers, trainer.horizon, trainer.block_size))
    trainer.fit(np.int64(1), progress=False, checkpoint_every=np.int16(1))
    assert trainer.generation == 1


# -- Trainer and fit arguments ---------------------------------------------------------------------
def _integer_cases(name, minimum, optional=True):
    cases = [(name, v, TypeError) for v in (True, False, 1.0, 2.5, "4", [4], 1 + 0j)]
    cases += [(name, v, ValueError) for v in range(minimum - 3, minimum)]
    return cases + ([] if optional else [(name, None, TypeError)])


TRAINER_CASES = (
    _integer_cases("seed", 0, optional=False)
    + _integer_cases("workers", 0)
    + _integer_cases("horizon", 1)
    + _integer_cases("block_size", 1)
    + _integer_cases("noise_table_size", 1)
    + [("noise_table_size", 10**12 + 0.5, TypeError)]
    + [("obs_probability", v, ValueError) for v in (-0.1, 1.5, NAN, INF)]
    + [("obs_probability", v, TypeError) for v in ("0.1", None, True)]
    + [("obs_clip", v, ValueError) for v in (0, -5.0, NAN, INF)]
    + [("obs_clip", v, TypeError) for v in ("5", None, False)]
    + [("env_kwargs", v, TypeError) for v in ([("a", 1)], "render_mode=human", 1)]
    + [("behavior", v, TypeError) for v in (1, 2.5, [1], b"final_obs")]
    + [("init_params", v, TypeError) for v in (["a"], "1.0", [1 + 2j], [True], {"x": 1}, [[1.0], [1.0, 2.0]], [None], object())]
    + [("init_params", v, ValueError) for v in ([NAN], [INF], np.array([-INF]), [1.0, 2.0], [])]
    + [("init_params", v, ValueError) for v in ([1e39],)]
)


@pytest.mark.parametrize("name,value,error", TRAINER_CASES, ids=[f"{n}={v!r}"[:40] for n, v, _ in TRAINER_CASES])
def test_trainer_argument_refused(name, value, error):
    raises(error, lambda: Trainer(small(), ENV, **{"workers": 0, name: value}), name)


def test_noise_table_smaller_than_the_policy_is_refused():
    raises(ValueError, lambda: Trainer(small(), "evoes/HalfCheetah-v5", noise_table_size=1000, workers=0),
           "noise_table_size", "1000", "parameters")


@pytest.mark.parametrize(
    "call,error,words",
    [
        (lambda: Trainer(MaxVar, ENV), TypeError, ["strategy", "class MaxVar", "MaxVar(...)"]),
        (lambda: Trainer(3, ENV), TypeError, ["strategy", "3"]),
        (lambda: Trainer(small(), None), TypeError, ["env", "None"]),
        (lambda: Trainer(small(), 42), TypeError, ["env", "42"]),
        (lambda: Trainer(small(), BadEnv(), env_kwargs={"x": 1}, workers=0), ValueError, ["env_kwargs", "env id"]),
        (lambda: Trainer(small(), "NoSuchEnv-v9"), ValueError, ["NoSuchEnv-v9"]),
        (lambda: Trainer(small(), BadEnv(), workers=2), ValueError, ["env instance", "workers=0"]),
        (lambda: Trainer(small(), ENV, init_from=3, workers=0), TypeError, ["init_from", "3"]),
    ],
)
def test_strategy_and_env_arguments_refused(call, error, words):
    raises(error, call, *words)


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
    error = raises(TypeError, lambda: Trainer(small(), factory, policy="linear", workers=0), "env factory", "<lambda>", what, "not a gymnasium.Env")
    assert "close" not in str(error)


def test_env_factory_that_stops_returning_envs_is_named_in_rollouts():
    calls = []

    def flaky():
        calls.append(1)
        return BadEnv() if len(calls) == 1 else 3

    trainer = Trainer(small(), flaky, policy="linear", noise_table_size=2**14, workers=0)
    raises(TypeError, lambda: trainer.fit(1, progress=False), "env factory", "flaky", "3 (int)")


FIT_CASES = (
    [("generations", v, TypeError) for v in (True, 1.0, "3", [1])]
    + [("generations", v, ValueError) for v in (0, -1, -100)]
    + [("checkpoint_every", v, TypeError) for v in (True, 1.5, "1", None)]
    + [("checkpoint_every", v, ValueError) for v in (0, -1)]
    + [("progress", v, TypeError) for v in ("no", 0, 1, None)]
    + [("log_dir", v, TypeError) for v in (1, "", ["runs"])]
    + [("checkpoint_path", v, TypeError) for v in (1, "", b"ck.pt")]
    + [("callback", v, TypeError) for v in (1, "print", [print])]
)


@pytest.mark.parametrize("name,value,error", FIT_CASES, ids=[f"{n}={v!r}"[:40] for n, v, _ in FIT_CASES])
def test_fit_argument_refused(name, value, error):
    trainer = Trainer(small(), ENV, workers=0)
    kwargs = {"generations": 1, "progress": False, name: value}
    raises(error, lambda: trainer.fit(**kwargs), name)
    assert trainer.generation == 0 and trainer._backend is None


# -- sizes that cannot fit: refused before anything is allocated -----------------------------------
def dense(strategy):
    """``strategy`` with MaxEnt's kernel computed whole (N×N) rather than in row blocks."""
    strategy.block_entries = None
    return strategy


@pytest.fixture
def sixteen_gib(monkeypatch):
    monkeypatch.setattr(resources, "available_memory", lambda: 16 * 2**30)


@pytest.mark.parametrize(
    "make,words",
    [
        (lambda: Trainer(MaxVar(population_size=10**9), ENV, workers=0), ["samples", "population_size"]),
        (lambda: Trainer(StandardES(population_size=10**10), ENV, workers=0), ["samples"]),
        (lambda: Trainer(dense(MaxEnt(population_size=10**5)), ENV, workers=0), ["update"]),
        (lambda: Trainer(small(), ENV, workers=10**5), ["100000 workers", "workers"]),
        (lambda: Trainer(small(), ENV, workers=0, noise_table_size=10**12), ["noise table", "noise_table_size"]),
        (lambda: Trainer(GMM(base=dense(MaxEnt(population_size=10**5)), components=2), ENV, workers=0), ["update"]),
    ],
)
def test_runs_that_cannot_fit_are_refused_with_the_figure_and_the_limit(sixteen_gib, make, words):
    error = raises(InsufficientMemoryError, make, "needs up to", "only 17.2 GB", *words)
    assert isinstance(error, MemoryError) and isinstance(error, ValueError)


def test_maxent_kernel_is_estimated_in_row_blocks_not_dense(sixteen_gib):
    n = 100_000
    strategy = MaxEnt(population_size=n)
    assert 8 * n * n > 16 * 2**30  # the dense kernel (80 GB) would not fit ...
    assert strategy.loss_memory(n, 1) < 8 * 1024 * n * 8  # ... its row blocks do
    Trainer(strategy, ENV, workers=0)


def test_available_cpus_follow_affinity_and_cgroup_quota(monkeypatch, tmp_path):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3, 4, 5})
    monkeypatch.setattr(resources, "_cgroup_paths", lambda controller: [])
    assert resources.available_cpus() == 6
    (tmp_path / "cpu.max").write_text("250000 100000\n")
    monkeypatch.setattr(resources, "_cgroup_paths", lambda controller: [str(tmp_path)])
    assert resources.available_cpus() == 3
    (tmp_path / "cpu.max").write_text("max 100000\n")
    assert resources.available_cpus() == 6
    os.remove(tmp_path / "cpu.max")
    (tmp_path / "cpu.cfs_quota_us").write_text("100000")
    (tmp_path / "cpu.cfs_period_us").write_text("100000")
    assert resources.available_cpus() == 1
    monkeypatch.setattr(resources, "available_cpus", lambda: 3)
    # workers start lazily: nothing is spawned here; 100 x 500 steps is a generation large enough for workers
    assert Trainer(small(population_size=100), "CartPole-v1").workers == 3


def test_available_memory_is_capped_by_the_cgroup(monkeypatch, tmp_path):
    (tmp_path / "memory.max").write_text(str(3 * 2**30))
    (tmp_path / "memory.current").write_text(str(2**30))
    monkeypatch.setattr(resources, "_cgroup_paths", lambda controller: [str(tmp_path)])
    assert resources.available_memory() == 2 * 2**30


# -- during rollouts: EvaluationError naming env, generation and sample ----------------------------
def _alive_children():
    return [p for p in multiprocessing.active_children() if p.is_alive()]


def _fails_cleanly(tmp_path, trainer, pattern_words, generation=1, sample=0):
    """Save, fail while going on from that checkpoint; the checkpoint is unchanged and no worker is left."""
    path = tmp_path / "ck.pt"
    trainer.fit(1, progress=False)
    trainer.save(path, allow_pickle=True)  # the behaviours here are unregistered callables
    before = path.read_bytes()
    pids = [p.pid for p in getattr(trainer._backend, "processes", [])]
    error = raises(EvaluationError, lambda: trainer.fit(2, progress=False, checkpoint_path=path, allow_pickle=True), *pattern_words)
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


@pytest.mark.parametrize("fault,value,words", OBSERVATION_CASES, ids=[f"{f}={v!r}"[:40] for f, v, _ in OBSERVATION_CASES])
def test_observation_of_wrong_shape_or_type(tmp_path, fault, value, words):
    trainer = on_bad_env(small(), fault, value)
    error = _fails_cleanly(tmp_path, trainer, ["env BadEnv", words])
    assert ("in reset" if fault == "reset_obs" else "in step 1") in str(error)
    if "shape" in words:
        assert "observation space declares (3,)" in str(error)


REWARD_CASES = ["1.0", "abc", None, 1 + 2j, NAN, INF, -INF, np.float32("nan"), np.array([1.0, 2.0]), [1.0], {"r": 1}]


@pytest.mark.parametrize("value", REWARD_CASES, ids=[repr(v)[:30] for v in REWARD_CASES])
def test_reward_that_is_not_a_finite_number(tmp_path, value):
    trainer = on_bad_env(small(StandardES), "reward", value)
    expected = "non-finite reward" if isinstance(value, (float, np.floating)) else "not a real number"
    _fails_cleanly(tmp_path, trainer, ["env BadEnv", "in step 1", expected])


BEHAVIOUR_CASES = [
    ([], "empty array"), (np.array([]), "empty array"), (np.zeros((0,)), "empty array"),
    ("abc", "not an array of numbers"), (b"abc", "not an array of numbers"), (None, "not an array of numbers"),
    (["a", "b"], "<U1 values"), (np.array(["1.0"]), "<U3 values"),
    (1 + 2j, "complex128 values"), ([1.0, 2j], "complex128 values"), (np.zeros(2, np.complex64), "complex64 values"),
    ([1.0, None], "object values"), ({"x": 1.0}, "object values"), (object(), "object values"),
    ([[1.0], [2.0, 3.0]], "not an array of numbers"),
    (np.zeros((2, 2)), "1-D array"), (torch.zeros(2, 2), "1-D array"),
    ([NAN, 1.0, 2.0], "non-finite value"), (np.array([0.0, INF, 0.0]), "non-finite value"), (torch.tensor([0.0, 0.0, -INF]), "non-finite value"),
]


@pytest.mark.parametrize("value,words", BEHAVIOUR_CASES, ids=[repr(v)[:30] for v, _ in BEHAVIOUR_CASES])
def test_behaviour_returning_what_is_not_a_vector_of_numbers(tmp_path, value, words):
    trainer = on_bad_env(small(), behavior=Poisoned(value))
    _fails_cleanly(tmp_path, trainer, ["env BadEnv", "behaviour 'poisoned'", words])


FITNESS_CASES = [([1.0, 2.0], "must return a scalar"), ("high", "not an array"), (None, "not an array"), (NAN, "non-finite"), (1j, "complex")]


@pytest.mark.parametrize("value,words", FITNESS_CASES, ids=[repr(v)[:30] for v, _ in FITNESS_CASES])
def test_fitness_that_is_not_one_finite_number(tmp_path, value, words):
    trainer = on_bad_env(small(StandardES, fitness=_fitness(value)))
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
        ([1] * 4 + [2], 8, ["returned 2 values at generation 1, 1 in earlier generations"], None),  # between generations
    ],
)
def test_behaviour_whose_length_changes(tmp_path, lengths, block_size, words, sample):
    if sample is None:
        lengths = [1] * 4 + [2] * 4
    trainer = on_bad_env(small(), behavior=Lengths(lengths), block_size=block_size)
    _fails_cleanly(tmp_path, trainer, ["env BadEnv", "behaviour 'lengths'", "same number of values", *words], sample=sample)


# -- the same on worker processes: the error crosses the pipe, the workers are stopped ---------------
def test_observation_of_wrong_shape_on_worker_processes(tmp_path):
    trainer = on_bad_env(small(), "obs", np.zeros(5, np.float32), workers=2, block_size=2)
    error = _fails_cleanly(tmp_path, trainer, ["env BadEnv", "shape (5,)", "observation space declares (3,)"], sample=None)
    assert error.sample in (0, 2) and f"sample {error.sample}" in str(error)  # every block fails: the first reported
    assert re.search(r"\(in worker process \d+ \(pid \d+\); its traceback follows\)", str(error))  # whichever worker drew the block
    assert "Traceback" in str(error)


def test_behaviour_length_differing_between_workers(tmp_path):
    behaviour = LongerInOneWorker(str(tmp_path / "token"), per_generation=2)
    trainer = on_bad_env(small(), behavior=behaviour, workers=2, block_size=2)
    error = _fails_cleanly(tmp_path, trainer, ["env BadEnv", "behaviour 'longer_in_one_worker'", "samples 2-3", "samples 0-1"], sample=2)
    assert "same number of values" in str(error)


def test_checks_cost_nothing_on_good_values():
    assert math.isclose(validation.real("x", np.float32(0.5)), 0.5)
    env = env_from_factory(lambda: BadEnv())
    assert isinstance(env, BadEnv)


# -- security switches, checkpoint files and the CLI's errors ----------------------------------------
# Every boolean switch is a real bool; a path where no file can be created fails before any work;
# a bad config, checkpoint or --out is one line on stderr naming the file, with nothing written.
import json  # noqa: E402
import pathlib  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

from evoes import NSRES, checkpoint, export_policy, register_behavior, register_policy, register_strategy  # noqa: E402
from evoes.cli import main as cli  # noqa: E402
from evoes.policies import ConstantPolicy  # noqa: E402
from helpers import WritesAFile, forge  # noqa: E402

FIXTURE = pathlib.Path(__file__).parent / "data" / "main-v2.ckpt"
NOT_BOOLS = ["no", "yes", "True", 1, 0, None, 1.0, [True]]


@pytest.fixture(scope="module")
def pickled(tmp_path_factory):
    """A checkpoint holding a pickle whose loading would write ``target``."""
    tmp = tmp_path_factory.mktemp("pickled")
    trainer = Trainer(small(), ENV, behavior=WritesAFile(tmp / "pwned.txt"), init_params=[1.0], workers=0)
    path = tmp / "pickled.ckpt"
    trainer.save(path, allow_pickle=True)
    return path, tmp / "pwned.txt"


@pytest.mark.parametrize("value", NOT_BOOLS, ids=repr)
def test_allow_pickle_that_is_not_a_bool_never_unpickles(pickled, value):
    path, target = pickled
    raises(TypeError, lambda: Trainer.load(path, allow_pickle=value), "allow_pickle must be True or False", repr(value))
    raises(TypeError, lambda: checkpoint.load(path, allow_pickle=value), "allow_pickle must be True or False")
    assert not target.exists()


@pytest.mark.parametrize("value", NOT_BOOLS, ids=repr)
def test_every_boolean_switch_is_a_real_bool(tmp_path, value):
    trainer = Trainer(small(), ENV, init_params=[1.0], workers=0)
    raises(TypeError, lambda: trainer.save(tmp_path / "a.ckpt", allow_pickle=value), "allow_pickle must be True or False")
    raises(TypeError, lambda: checkpoint.encode(trainer.state_dict(), allow_pickle=value), "allow_pickle must be True or False")
    raises(TypeError, lambda: trainer.fit(1, progress=False, allow_pickle=value), "allow_pickle must be True or False")
    raises(TypeError, lambda: trainer.fit(1, progress=value), "progress must be True or False")
    raises(TypeError, lambda: trainer.check_fit(generations=1, allow_pickle=value), "allow_pickle must be True or False")
    raises(TypeError, lambda: trainer.sample_behaviors(2, components=value), "components must be True or False")
    raises(TypeError, lambda: NSRES(adaptive=value), "adaptive must be True or False")
    raises(TypeError, lambda: MaxVar(mirrored=value), "mirrored must be True or False")
    for register, obj in ((register_strategy, MaxVar), (register_policy, ConstantPolicy), (register_behavior, len)):
        raises(TypeError, lambda: register("issue-17", obj, overwrite=value), "overwrite must be True or False")
    assert trainer.generation == 0 and not (tmp_path / "a.ckpt").exists()


@pytest.mark.parametrize("bad,words", [
    ("/proc/evoes-issue-17.ckpt", ["cannot be written", "no file can be created in /proc"]),
    ("/proc/self/evoes/run.ckpt", ["cannot be written"]),
    ("/sys/evoes-issue-17.ckpt", ["cannot be written", "/sys"]),
    ("/dev/null/run.ckpt", ["lies under /dev/null, which is a file"]),
])
def test_a_checkpoint_path_where_no_file_can_be_created_fails_before_the_first_generation(bad, words):
    trainer = Trainer(small(), ENV, init_params=[1.0], workers=0)
    raises(ValueError, lambda: trainer.fit(1, progress=False, checkpoint_path=bad), "checkpoint_path", *words)
    assert trainer.generation == 0 and trainer._backend is None


def test_output_files_that_are_directories_are_refused_before_any_work(tmp_path):
    trainer = Trainer.load(FIXTURE, workers=0)
    raises(ValueError, lambda: export_policy(trainer, tmp_path), "path", "is a directory")
    raises(ValueError, lambda: export_policy(trainer, "/proc/policy.npz"), "cannot be written")
    from evoes.outputs.video import record

    raises(ValueError, lambda: record(trainer, tmp_path, 0), "path", "is a directory")
    assert os.listdir(tmp_path) == []


# The CLI: each case is (files to write in tmp_path, argv, words of the one line on stderr).
RUN = ("strategy: {name: maxvar, population_size: 4, sigma: 0.5, lr: 0.05}\nenv: evoes/InterferencePattern-v0\n"
       "init_params: [1.0]\nworkers: 0\n")
LAUGHS = "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]\n" for i in range(1, 8))
CLI_CASES = {
    "generations 0": ({"run.yaml": RUN + "generations: 0\n"}, ["train", "run.yaml"], ["run.yaml", "generations must be positive"]),
    "env_steps 0": ({"run.yaml": RUN + "env_steps: 0\n"}, ["train", "run.yaml"], ["run.yaml", "env_steps"]),
    "checkpoint_every 0": ({"run.yaml": RUN + "generations: 1\ncheckpoint_every: 0\n"}, ["train", "run.yaml"],
                           ["run.yaml", "checkpoint_every must be positive"]),
    "generations 0 by --set": ({"run.yaml": RUN + "generations: 1\n"}, ["train", "run.yaml", "--set", "generations=0"],
                               ["run.yaml", "generations must be positive"]),
    "duplicate top-level key": ({"run.yaml": RUN + "generations: 1\nworkers: 2\n"}, ["train", "run.yaml"],
                                ["run.yaml", "the key 'workers' is given twice", "line 6"]),
    "duplicate key in a section": ({"run.yaml": RUN.replace("lr: 0.05", "lr: 0.05, sigma: 2") + "generations: 1\n"},
                                   ["train", "run.yaml"], ["run.yaml", "the key 'sigma' is given twice"]),
    "duplicate key in --set": ({"run.yaml": RUN + "generations: 1\n"}, ["train", "run.yaml", "--set", "env={id: a, id: b}"],
                               ["--set", "the key 'id' is given twice"]),
    "alias bomb": ({"run.yaml": "l0: &l0 [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n" + LAUGHS + RUN.replace("[1.0]", "*l7")},
                   ["train", "run.yaml"], ["run.yaml", "aliases expand to more than 1,000,000 values"]),
    "recursive alias": ({"run.yaml": RUN.replace("[1.0]", "&a [*a]") + "generations: 1\n"}, ["train", "run.yaml"],
                        ["run.yaml", "an alias refers to a node that contains it"]),
    "deep nesting": ({"run.yaml": RUN + "generations: 1\nseed: " + "[" * 5000 + "]" * 5000 + "\n"}, ["train", "run.yaml"],
                     ["run.yaml", "nested more than 64 levels deep"]),
    "invalid YAML": ({"run.yaml": "strategy: [\n"}, ["train", "run.yaml"], ["run.yaml is not valid YAML", "line 2"]),
    "binary config": ({"run.yaml": bytes(range(256)) * 4}, ["train", "run.yaml"], ["run.yaml is not a text file"]),
    "NUL bytes": ({"run.yaml": b"strategy: maxvar\x00\n"}, ["train", "run.yaml"], ["run.yaml is not a text file"]),
    "directory config": ({"conf/a": ""}, ["train", "conf"], ["conf is a directory, not a config file"]),
    "unwritable run directory": ({"run.yaml": RUN + "generations: 1\n"}, ["train", "run.yaml", "--out", "/proc/evoes-run"],
                                 ["checkpoint_path /proc/evoes-run/checkpoint.evoes cannot be written"]),
    "export --out a directory": ({"out/a": ""}, ["export", str(FIXTURE), "--out", "out"], ["--out", "out is a directory"]),
    "render --out a directory": ({"out/a": ""}, ["render", str(FIXTURE), "--out", "out"], ["--out", "out is a directory"]),
    "export a binary file": ({"x.ckpt": bytes(range(256))}, ["export", "x.ckpt", "--out", "p.npz"], ["x.ckpt: not an evoes checkpoint"]),
    "export a tampered file": ({"x.ckpt": "generation=-1"}, ["export", "x.ckpt", "--out", "p.npz"],
                               ["x.ckpt: the field 'generation' must be non-negative"]),
    "render a tampered file": ({"x.ckpt": "horizon=0"}, ["render", "x.ckpt", "--out", "v.mp4"], ["x.ckpt: the field 'horizon'"]),
    "resume a tampered run": ({"run/x": "run", "run/checkpoint.evoes": "observation.clip=-1"}, ["resume", "run"],
                              ["checkpoint.evoes: the field 'observation.clip'"]),
    "resume a nesting bomb": ({"run/x": "run", "run/checkpoint.evoes": "deep"}, ["resume", "run"],
                              ["checkpoint.evoes: its description nests arrays or objects more than 64 deep"]),
    "plot a history that is not JSON lines": ({"run/history.jsonl": '{"generation": 0}\nnot json\n'}, ["plot", "run"],
                                              ["run/history.jsonl: line 2 is not a history record"]),
    "plot a history nested without bound": ({"run/history.jsonl": "[" * 100_000 + "]" * 100_000 + "\n"}, ["plot", "run"],
                                            ["run/history.jsonl: line 1 is not a history record"]),
    "plot a binary history": ({"run/history.jsonl": bytes(range(256))}, ["plot", "run"], ["run/history.jsonl: not a history", "UTF-8"]),
    "plot a BC file that is not one": ({"run/bcs/gen_0000.npz": b"PK\x03\x04 not a zip"}, ["plot", "run"],
                                       ["run/bcs/gen_0000.npz: not a BC file"]),
    "resume a run whose config repeats a key": ({"run/x": "run", "run/config.yaml": RUN + "generations: 1\ngenerations: 2\n"},
                                                ["resume", "run"], ["config.yaml: the key 'generations' is given twice"]),
}


def _tampered(path: pathlib.Path, edit: str) -> None:
    """``path`` rewritten from the fixture with a ``key.sub=value`` (JSON value) edit, or ``deep``:
    a description nested 400 levels, either with its checksum recomputed."""
    description, tensors = checkpoint.read(FIXTURE)
    if edit == "deep":
        forge(path, json.dumps({**description, "history": [{"x": [[[[]]]]}]}).replace("[[[[]]]]", "[" * 400 + "]" * 400), tensors)
        return
    keys, _, value = edit.partition("=")
    node = description
    for key in keys.split(".")[:-1]:
        node = node[key]
    node[keys.split(".")[-1]] = json.loads(value)
    checkpoint.write(path, description, tensors)


def _write_case(tmp_path, files: dict) -> None:
    for name, content in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if content == "run":  # a run directory of `evoes train` (2 generations), its checkpoint the fixture
            assert cli(["train", str(write_run(tmp_path)), "--out", str(path.parent), "--quiet"]) == 0
            shutil.copy(FIXTURE, path.parent / "checkpoint.evoes")
        elif isinstance(content, bytes):
            path.write_bytes(content)
        elif name.endswith((".ckpt", ".pt", ".evoes")):
            _tampered(path, content)
        else:
            path.write_text(content)


def write_run(tmp_path) -> pathlib.Path:
    path = tmp_path / "good.yaml"
    path.write_text("strategy: {name: maxvar, population_size: 8, sigma: 0.1, lr: 0.05}\nenv: CartPole-v1\n"
                    "policy: {name: mlp, hidden: [8]}\nhorizon: 20\nseed: 3\nobs_probability: 0.5\n"
                    "noise_table_size: 4096\nworkers: 0\ngenerations: 2\n")
    return path


@pytest.mark.parametrize("case", list(CLI_CASES))
def test_cli_user_errors_are_one_line_naming_the_file_and_write_nothing(tmp_path, monkeypatch, capsys, case):
    files, argv, words = CLI_CASES[case]
    monkeypatch.chdir(tmp_path)
    _write_case(tmp_path, files)
    capsys.readouterr()
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"evoes {argv[0]}: error: ") and "Traceback" not in err, err
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written, no run directory
    assert not (tmp_path / "runs").exists()


def test_no_traceback_reaches_the_terminal_from_the_command(tmp_path):
    _tampered(tmp_path / "x.ckpt", "deep")
    (tmp_path / "dup.yaml").write_text("strategy: maxvar\nstrategy: maxent\n")
    for argv in (["export", "x.ckpt", "--out", "p.npz"], ["train", "dup.yaml"], ["train", "."]):
        done = subprocess.run([sys.executable, "-m", "evoes", *argv], cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
        assert argv[1] in done.stderr or argv[1] == "." and "is a directory" in done.stderr


# -- Ray sessions and worker starts -------------------------------------------------------------------
RAY_FORMS = "'auto' (the cluster `ray start` made on this machine), 'HOST:PORT'"


@pytest.mark.parametrize("address", ["garbage!!", "10.0.0.1", "10.0.0.1:0", "10.0.0.1:65536", "10.0.0.1:", ":6379",
                                     "ray://", "ray://10.0.0.1", "http://10.0.0.1:6379", "head node:6379", "[::1:6379",
                                     "10.0.0.1:6379/x", "-head:6379", ""])
def test_ray_address_of_a_form_ray_does_not_accept(address):
    with pytest.raises(ValueError, match=re.escape(f"ray_address must be {RAY_FORMS}") + r".*with a port in 1-65535; got "
                       + re.escape(repr(address))):
        Trainer(small(), ENV, init_params=[1.0], backend="ray", ray_address=address)


@pytest.mark.parametrize("address", [6379, b"10.0.0.1:6379", ["auto"]])
def test_ray_address_of_a_wrong_type(address):
    with pytest.raises(TypeError, match=re.escape(f"ray_address must be a string, {RAY_FORMS}") + r".*got " + re.escape(repr(address))):
        Trainer(small(), ENV, init_params=[1.0], backend="ray", ray_address=address)


@pytest.mark.parametrize("address", ["auto", "local", "10.0.0.1:6379", "head-1.cluster.local:6379", "[::1]:6379", "ray://10.0.0.1:10001"])
def test_ray_address_of_each_accepted_form_is_accepted(address):
    assert Trainer(small(), ENV, init_params=[1.0], backend="ray", ray_address=address).workers == 0


@pytest.mark.parametrize("value", ["yes", 1, 0, None, "False"])
def test_ray_dashboard_must_be_a_bool(value):
    with pytest.raises(TypeError, match=re.escape(f"ray_dashboard must be True or False, got {value!r}")):
        Trainer(small(), ENV, init_params=[1.0], backend="ray", ray_dashboard=value)


@pytest.mark.parametrize("kwargs,message", [
    ({"backend": "process", "ray_dashboard": True}, "ray_dashboard is for backend='ray', not 'process'"),
    ({"backend": "ray", "ray_dashboard": True, "ray_address": "10.0.0.1:6379"},
     "ray_dashboard=True is for a local Ray that evoes starts, not the cluster at ray_address '10.0.0.1:6379'"),
    ({"backend": "ray", "ray_connect_timeout": 0}, "ray_connect_timeout must be positive (a finite number > 0), got 0.0"),
    ({"backend": "ray", "ray_connect_timeout": -3.0}, "ray_connect_timeout must be positive (a finite number > 0), got -3.0"),
    ({"backend": "ray", "ray_connect_timeout": NAN}, "ray_connect_timeout must be a finite number, got nan"),
    ({"backend": "ray", "ray_connect_timeout": INF}, "ray_connect_timeout must be a finite number, got inf"),
])
def test_bad_ray_options(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        Trainer(small(), ENV, init_params=[1.0], **kwargs)


def test_ray_connect_timeout_of_a_wrong_type():
    with pytest.raises(TypeError, match=re.escape("ray_connect_timeout must be a real number, got '5' (str)")):
        Trainer(small(), ENV, init_params=[1.0], backend="ray", ray_connect_timeout="5")
    assert Trainer(small(), ENV, init_params=[1.0], backend="ray", ray_connect_timeout=np.float32(2.5)).workers == 0


@pytest.mark.parametrize("address", ["127.0.0.1:1", "ray://127.0.0.1:1", "silent", "not-grpc"])
def test_ray_address_where_no_cluster_answers_fails_within_the_timeout(monkeypatch, address):
    """A closed port, a port that accepts and stays silent, and one that answers but not as gRPC:
    each refused within ray_connect_timeout, naming the address and how to start a cluster."""
    import socket
    import threading
    import time

    ray = pytest.importorskip("ray")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert not ray.is_initialized()
    server = socket.create_server(("127.0.0.1", 0))
    if address in ("silent", "not-grpc"):
        reply = b"HTTP/1.1 400 Bad Request\r\n\r\n" if address == "not-grpc" else b""
        address = f"127.0.0.1:{server.getsockname()[1]}"
        accepted = []

        def answer():
            connection, _ = server.accept()
            accepted.append(connection)
            connection.sendall(reply)

        threading.Thread(target=answer, daemon=True).start()
    trainer = Trainer(small(), ENV, init_params=[1.0], backend="ray", ray_address=address, ray_connect_timeout=2)
    start = time.monotonic()
    with pytest.raises(ConnectionError, match=re.escape(f"no Ray cluster answers at ray_address {address!r} (")
                       + r".*ray_connect_timeout 2 s\): start a cluster with `ray start --head --port=6379`"):
        trainer.fit(1, progress=False)
    assert time.monotonic() - start < 2 + 1.0 and not ray.is_initialized()
    assert trainer.generation == 0
    server.close()


@pytest.mark.parametrize("value", ["garbage!!", "10.0.0.1", "ray://10.0.0.1:99999"])
def test_ray_address_variable_of_a_bad_form_is_named(monkeypatch, value):
    ray = pytest.importorskip("ray")
    monkeypatch.setenv("RAY_ADDRESS", value)
    assert not ray.is_initialized()
    trainer = Trainer(small(), ENV, init_params=[1.0], backend="ray")
    with pytest.raises(ValueError, match=re.escape(f"RAY_ADDRESS must be {RAY_FORMS}") + r".*got " + re.escape(repr(value))):
        trainer.fit(1, progress=False)
    assert not ray.is_initialized() and trainer.generation == 0


# -- a first day's names ----------------------------------------------------------------------------
@pytest.mark.parametrize("env_id, close", [("evoes/HalfCheeta-v5", "evoes/HalfCheetah-v5"), ("evoes/Ant-v4", "evoes/Ant-v5"),
                                           ("CartPole-v9", "CartPole-v1")])
def test_an_unknown_env_id_suggests_the_close_ones(env_id, close):
    with pytest.raises(ValueError, match=f"unknown env id {re.escape(repr(env_id))}; did you mean .*{re.escape(repr(close))}"):
        Trainer(MaxVar(population_size=4), env_id)


def test_an_env_id_unlike_any_says_how_to_register_one():
    with pytest.raises(ValueError, match=r"unknown env id 'zzzz'; an id must be registered with gymnasium"):
        Trainer(MaxVar(population_size=4), "zzzz")


# -- ask/tell and callbacks -------------------------------------------------------------------------
from evoes import AskTell  # noqa: E402
from evoes.run.callbacks import CheckpointCallback, EvalCallback, StopOnThreshold  # noqa: E402


def asked(n=4, dim=2, **kwargs):
    es = AskTell(MaxVar(population_size=n, sigma=0.1), init_params=np.zeros(dim), **kwargs)
    es.ask()
    return es


TELL_CASES = [
    ({"bcs": np.zeros(4), "fitness": np.zeros(4)}, ValueError, ["bcs must have shape (4, D)", "got shape (4,)"]),
    ({"bcs": np.zeros((3, 2)), "fitness": np.zeros(4)}, ValueError, ["bcs must have shape (4, D)", "got shape (3, 2)"]),
    ({"bcs": np.zeros((4, 2, 1)), "fitness": np.zeros(4)}, ValueError, ["bcs must have shape (4, D)", "(4, 2, 1)"]),
    ({"bcs": np.zeros((4, 0)), "fitness": np.zeros(4)}, ValueError, ["bcs must have shape (4, D)", "(4, 0)"]),
    ({"bcs": np.zeros((4, 1)), "fitness": np.zeros((4, 1))}, ValueError, ["fitness must have shape (4,)", "(4, 1)"]),
    ({"bcs": np.zeros((4, 1)), "fitness": np.zeros(5)}, ValueError, ["fitness must have shape (4,)", "(5,)"]),
    ({"bcs": np.zeros((4, 1)), "fitness": 1.0}, ValueError, ["fitness must have shape (4,)", "got shape ()"]),
    ({"bcs": [[0.0], [NAN], [0.0], [INF]], "fitness": np.zeros(4)}, ValueError, ["bcs must be finite", "sample 1", "2 of 4"]),
    ({"bcs": np.zeros((4, 1)), "fitness": [0.0, 0.0, 0.0, -INF]}, ValueError, ["fitness must be finite", "sample 3"]),
    ({"bcs": np.zeros((4, 1)), "fitness": torch.tensor([0.0, NAN, 0.0, 0.0])}, ValueError, ["fitness must be finite"]),
    ({"bcs": "0101", "fitness": np.zeros(4)}, TypeError, ["bcs must be an array of real numbers"]),
    ({"bcs": np.zeros((4, 1), dtype=bool), "fitness": np.zeros(4)}, TypeError, ["bcs", "bool values"]),
    ({"bcs": np.zeros((4, 1)), "fitness": [None] * 4}, TypeError, ["fitness must be an array of real numbers"]),
    ({"bcs": np.zeros((4, 1)), "fitness": np.zeros(4), "lengths": [1, 2, -1, 3]}, ValueError, ["lengths", "non-negative"]),
    ({"bcs": np.zeros((4, 1)), "fitness": np.zeros(4), "lengths": [1, 2, 1.5, 3]}, ValueError, ["lengths", "whole numbers"]),
    ({"bcs": np.zeros((4, 1)), "fitness": np.zeros(4), "lengths": [1, 2]}, ValueError, ["lengths must have shape (4,)"]),
]


@pytest.mark.parametrize("kwargs,error,words", TELL_CASES, ids=[str(i) for i in range(len(TELL_CASES))])
def test_tell_refuses_bad_results_and_changes_nothing(kwargs, error, words):
    es = asked()
    params = es.parameters_of()
    raises(error, lambda: es.tell(**kwargs), *words)
    assert es.generation == 0 and es.history == [] and np.array_equal(es.parameters_of(), params)
    es.tell(bcs=np.zeros((4, 1)), fitness=np.zeros(4))  # still asked: the good results go in
    assert es.generation == 1


def test_ask_and_tell_out_of_order():
    es = AskTell(MaxVar(population_size=4), init_params=[0.0])
    raises(RuntimeError, lambda: es.tell(bcs=np.zeros((4, 1)), fitness=np.zeros(4)), "no samples asked for", "call ask() first")
    raises(RuntimeError, lambda: es.parameters_of(), "no samples asked for")
    es.ask()
    raises(RuntimeError, es.ask, "ask() was called twice without tell()", "generation 0")
    es.tell(bcs=np.zeros((4, 1)), fitness=np.zeros(4))
    raises(RuntimeError, lambda: es.tell(bcs=np.zeros((4, 1)), fitness=np.zeros(4)), "no samples asked for")
    es.ask()
    raises(ValueError, lambda: es.tell(bcs=np.zeros((4, 2)), fitness=np.zeros(4)), "bcs must have 1 values per sample", "got 2")


@pytest.mark.parametrize(
    "make,error,words",
    [
        (lambda: AskTell(MaxVar(population_size=4), init_params=[[0.0, 1.0]] * 2), ValueError, ["init_params must have shape (P,)"]),
        (lambda: AskTell(GMM(components=3, population_size=6), init_params=[0.0]), ValueError, ["(3, P), one mean per component"]),
        (lambda: AskTell(MaxVar(population_size=4), init_params=[]), ValueError, ["init_params must have shape (P,)"]),
        (lambda: AskTell(MaxVar(population_size=4), init_params=[NAN]), ValueError, ["init_params must be finite"]),
        (lambda: AskTell(MaxVar(population_size=4), init_params="theta"), TypeError, ["init_params"]),
        (lambda: AskTell(MaxVar, init_params=[0.0]), TypeError, ["strategy must be a Strategy instance"]),
        (lambda: AskTell("maxvr", init_params=[0.0]), ValueError, ["maxvar"]),
        (lambda: AskTell(MaxVar(population_size=4), init_params=[0.0], seed=-1), ValueError, ["seed"]),
        (lambda: AskTell(MaxVar(population_size=4), init_params=[0.0], noise_table_size=0), ValueError, ["noise_table_size"]),
        (lambda: asked().ask(dense="no"), TypeError, ["dense must be True or False"]),
        (lambda: asked().parameters_of(4), ValueError, ["index must be within the 4 samples"]),
        (lambda: asked().parameters_of(1.5), TypeError, ["index must be an integer"]),
        (lambda: asked().save(""), TypeError, ["path"]),
    ],
)
def test_ask_tell_arguments_refused(make, error, words):
    raises(error, make, *words)


CALLBACK_CASES = [
    (lambda: EvalCallback(ENV, every=0), ValueError, ["every must be positive"]),
    (lambda: EvalCallback(ENV, episodes=True), TypeError, ["episodes must be an integer"]),
    (lambda: EvalCallback(ENV, samples=-1), ValueError, ["samples must be non-negative"]),
    (lambda: EvalCallback(ENV, seed=1.5), TypeError, ["seed must be an integer"]),
    (lambda: EvalCallback("evoes/Nowhere-v0"), ValueError, ["unknown env id"]),
    (lambda: EvalCallback(ENV, env_kwargs=[1]), TypeError, ["env_kwargs must be a dict"]),
    (lambda: CheckpointCallback("ck", keep_last=0), ValueError, ["keep_last must be positive"]),
    (lambda: CheckpointCallback("ck", best_mode="maximum"), ValueError, ["best_mode must be one of 'max', 'min'"]),
    (lambda: CheckpointCallback("ck", best_key=3), TypeError, ["best_key must be a record key"]),
    (lambda: CheckpointCallback("ck", prefix="a/b"), ValueError, ["prefix must be a plain file-name part"]),
    (lambda: CheckpointCallback(None), TypeError, ["directory must be a path"]),
    (lambda: StopOnThreshold("fitness_max", NAN), ValueError, ["threshold must be a finite number"]),
    (lambda: StopOnThreshold("", 1.0), TypeError, ["key must be a record key"]),
    (lambda: StopOnThreshold("fitness_max", 1.0, below="yes"), TypeError, ["below must be True or False"]),
]


@pytest.mark.parametrize("make,error,words", CALLBACK_CASES, ids=[str(i) for i in range(len(CALLBACK_CASES))])
def test_callback_arguments_refused(make, error, words):
    raises(error, make, *words)


@pytest.mark.parametrize(
    "callback,error,words",
    [
        ([StopOnThreshold("fitness_max", 1.0), print], TypeError, ["callback[1] must be an evoes.run.callbacks.Callback"]),
        ((StopOnThreshold, ), TypeError, ["callback[0]"]),
        (StopOnThreshold("fitness_maxx", 1.0), ValueError, ["no key 'fitness_maxx'", "did you mean 'fitness_max'"]),
        (StopOnThreshold("bc_mean", 1.0), TypeError, ["'bc_mean' holds", "not a number", "'bc_mean/0'"]),
        (EvalCallback("CartPole-v1"), ValueError, ["policy expects observations of shape"]),
        (CheckpointCallback(os.devnull), ValueError, ["lies under", "not a directory"]),
    ],
)
def test_fit_refuses_bad_callbacks(callback, error, words):
    trainer = Trainer(small(), ENV, workers=0)
    raises(error, lambda: trainer.fit(2, progress=False, callback=callback), *words)
    assert trainer.generation <= 1 and not trainer.history[1:]


# -- validation and memory (policies, strategies, Trainer, MuJoCo env kwargs, user code) ------------
import functools  # noqa: E402

import evoes  # noqa: E402
import evoes.populations  # noqa: E402
from evoes import GMMSplit, NSRES, NoveltyES, QualityEvolvability  # noqa: E402
from evoes.util.errors import UserCodeError  # noqa: E402
from evoes.policies import ConstantPolicy, LinearPolicy, MLPPolicy, Policy  # noqa: E402

CHEETAH = "evoes/HalfCheetah-v5"
OBS, ACT = gym.spaces.Box(-1, 1, (3,)), gym.spaces.Box(-1, 1, (2,))

POLICY_CASES = (
    [(MLPPolicy, "hidden", v, ValueError) for v in [(-5,), (0,), (64, 0), [8, -1], (np.int64(-3),)]]
    + [(MLPPolicy, "hidden", v, TypeError) for v in [(2.5,), ("64",), (True,), (np.bool_(True),), "64", 64, None, {64}, (None,)]]
    + [(MLPPolicy, "init_std", v, ValueError) for v in [(NAN, 0.01), (1.0, INF), (-1.0, 0.01), (1.0, -INF), (1.0,), (1.0, 0.1, 0.1)]]
    + [(MLPPolicy, "init_std", v, TypeError) for v in [1.0, ("1", 0.01), (True, 0.01), None, (1.0, None)]]
    + [(LinearPolicy, "init_std", v, ValueError) for v in [NAN, INF, -0.1, np.float32("nan")]]
    + [(LinearPolicy, "init_std", v, TypeError) for v in ["0.01", True, None, (0.01,)]]
    + [(ConstantPolicy, "init", v, ValueError) for v in [NAN, INF, -INF, 1e39]]
    + [(ConstantPolicy, "init", v, TypeError) for v in ["0", True, None, [0.0]]]
)


@pytest.mark.parametrize("cls,name,value,error", POLICY_CASES, ids=[f"{c.__name__}-{n}={v!r}"[:50] for c, n, v, _ in POLICY_CASES])
def test_policy_argument_refused(cls, name, value, error):
    raises(error, lambda: cls(OBS, ACT, **{name: value}), name)
    factory = functools.partial(cls, **{name: value})
    raises(error, lambda: Trainer(small(), bad_env(), policy=factory, workers=0), name)  # the same through the Trainer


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
    raises(ValueError, lambda: Trainer(small(), bad_env(), policy=NaNPolicy, workers=0), "NaNPolicy.initial_params", "1 non-finite")


FACTORY_RETURNS = [3, None, "mlp", MLPPolicy, OBS, [LinearPolicy(OBS, ACT)]]


@pytest.mark.parametrize("value", FACTORY_RETURNS, ids=[repr(v)[:30] for v in FACTORY_RETURNS])
def test_policy_factory_returning_a_non_policy_is_named(value):
    def factory(observation_space, action_space):
        return value

    error = raises(TypeError, lambda: Trainer(small(), bad_env(), policy=factory, workers=0), "policy factory 'factory' returned", "not a Policy")
    assert type(value).__name__ in str(error)


ENGINE_BACKEND_CASES = (
    [("engine", v, TypeError) for v in (3, 3.0, None, ["mujoco"], b"auto", True)]
    + [("engine", v, ValueError) for v in ("mujco", "MuJoCo", "")]
    + [("backend", v, TypeError) for v in (3.0, 3, ["process"], object(), True, b"serial")]
    + [("backend", v, ValueError) for v in ("proces", "threads")]
    + [("env_kwargs", v, TypeError) for v in ({1: 2}, {None: 1}, {("a",): 1}, {b"x": 1})]
)


@pytest.mark.parametrize("name,value,error", ENGINE_BACKEND_CASES, ids=[f"{n}={v!r}"[:40] for n, v, _ in ENGINE_BACKEND_CASES])
def test_engine_backend_and_env_kwargs_of_the_wrong_kind(name, value, error):
    raises(error, lambda: Trainer(small(), ENV, **{name: value}), name)


STRATEGY_ARGUMENT_CASES = (
    [(NoveltyES, "k", v, TypeError) for v in ("3", 3.0, True, None, np.float64(3))]
    + [(NoveltyES, "k", v, ValueError) for v in (0, -1)]
    + [(NoveltyES, "archive_samples", v, TypeError) for v in ("1", 1.5, False)]
    + [(NoveltyES, "archive_samples", -1, ValueError)]
    + [(NoveltyES, "seed", v, TypeError) for v in (True, "0", 0.0)]
    + [(NoveltyES, "seed", -1, ValueError)]
    + [(NSRES, name, v, ValueError) for name in ("fitness_weight", "weight_step") for v in (1.5, -0.1, NAN, INF)]
    + [(NSRES, name, v, TypeError) for name in ("fitness_weight", "weight_step") for v in ("0.5", True, None)]
    + [(NSRES, "patience", v, e) for v, e in ((0, ValueError), (-2, ValueError), (1.5, TypeError), ("3", TypeError))]
    + [(NSRES, "adaptive", v, TypeError) for v in ("yes", 1, 0, None)]
    + [(QualityEvolvability, "weight", v, ValueError) for v in (INF, NAN, -1.0, -INF)]
    + [(QualityEvolvability, "weight", v, TypeError) for v in ("1", True, None, [1.0])]
    + [(QualityEvolvability, "evolvability", v, ValueError) for v in ("maxnet", "novelty")]
    + [(QualityEvolvability, "evolvability", v, TypeError) for v in (1, None)]
    + [(QualityEvolvability, "kernel_std", v, ValueError) for v in (0.0, -1.0, INF, NAN)]
    + [(QualityEvolvability, "kernel_std", v, TypeError) for v in ("1", True)]
    + [(QualityEvolvability, "kernel", v, ValueError) for v in ("rbf", "Gaussian")]
    + [(QualityEvolvability, "bc_normalizer", v, ValueError) for v in ("whitten", "z")]
    + [(QualityEvolvability, "bc_normalizer", v, TypeError) for v in (None, 0)]
)


@pytest.mark.parametrize("cls,name,value,error", STRATEGY_ARGUMENT_CASES,
                         ids=[f"{c.__name__}-{n}={v!r}"[:50] for c, n, v, _ in STRATEGY_ARGUMENT_CASES])
def test_novelty_and_quality_arguments_refused_in_validation_words(cls, name, value, error):
    message = str(raises(error, lambda: cls(population_size=8, **{name: value}), name))
    assert re.search(r"must be (an integer|a real number|positive|non-negative|a probability|True or False|a finite|one of)", message)


@pytest.mark.parametrize("evolvability", ["maxvar", "maxent"])
def test_novelty_and_quality_accept_numpy_numbers(evolvability):
    assert NoveltyES(k=np.int64(3), archive_samples=np.int32(2), seed=np.uint8(1)).k == 3
    nsr = NSRES(fitness_weight=np.float64(0.25), weight_step=np.float32(0.5), patience=np.int64(3), adaptive=np.bool_(True))
    assert (nsr.fitness_weight, nsr.weight_step, nsr.patience, nsr.adaptive) == (0.25, 0.5, 3, True)
    quality = QualityEvolvability(evolvability=evolvability, weight=np.float64(2.0), kernel_std=np.float32(0.5))
    assert type(quality.weight) is float and quality.weight == 2.0 and quality.kernel_std == 0.5


MIXTURE_CASES = [
    lambda: GMM(population_size=4, components=3),
    lambda: GMM(population_size=6, components=4),
    lambda: GMM(population_size=8, components=5, base="maxent"),
    lambda: GMM(population_size=3, mirrored=False, components=4),
    lambda: GMMSplit(population_size=4, components=3),
    lambda: GMM(base=MaxVar(population_size=4), components=3),
    lambda: GMM(population_size=2, components=2),
]


@pytest.mark.parametrize("make", MIXTURE_CASES)
def test_mixture_with_more_components_than_the_population_can_sample_is_refused(make):
    raises(ValueError, make, "components", "population_size", "each component can get samples")


def test_mixture_with_enough_samples_per_component_is_accepted():
    assert GMM(population_size=4, components=2).components == 2
    assert GMM(population_size=3, mirrored=False, components=3).components == 3


MUJOCO_KWARG_CASES = [
    (CHEETAH, "forward_reward_weight", "a", TypeError),
    (CHEETAH, "forward_reward_weight", NAN, ValueError),
    (CHEETAH, "ctrl_cost_weight", None, TypeError),
    (CHEETAH, "ctrl_cost_weight", INF, ValueError),
    (CHEETAH, "reset_noise_scale", "0.1", TypeError),
    (CHEETAH, "frame_skip", 2.5, TypeError),
    (CHEETAH, "frame_skip", "5", TypeError),
    ("evoes/Ant-v5", "healthy_z_range", (0.2, NAN), ValueError),
    ("evoes/Ant-v5", "healthy_z_range", "ab", TypeError),
    ("evoes/Ant-v5", "contact_force_range", (-1.0, "x"), TypeError),
    ("evoes/Ant-v5", "contact_cost_weight", "x", TypeError),
    ("evoes/Ant-v5", "terminate_when_unhealthy", "yes", TypeError),
    ("evoes/Ant-v5", "main_body", "nobody", ValueError),
    ("Hopper-v5", "healthy_state_range", (NAN, 100.0), ValueError),
    ("Hopper-v5", "healthy_reward", "1", TypeError),
    ("Walker2d-v5", "healthy_angle_range", (-1.0,), ValueError),
]


@pytest.mark.parametrize("env,name,value,error", MUJOCO_KWARG_CASES, ids=[f"{e}-{n}={v!r}"[:50] for e, n, v, _ in MUJOCO_KWARG_CASES])
def test_env_kwargs_the_mujoco_engine_cannot_use_are_named_at_construction(env, name, value, error):
    raises(error, lambda: Trainer(small(StandardES), env, env_kwargs={name: value}, policy="linear", workers=0,
                                  noise_table_size=2**14), name)


def test_mujoco_engine_accepts_numpy_env_kwargs_and_open_ranges():
    trainer = Trainer(small(StandardES), "Hopper-v5", policy="linear", workers=0, noise_table_size=2**14,
                      env_kwargs={"forward_reward_weight": np.float32(2.0), "healthy_z_range": (0.7, INF), "frame_skip": np.int64(4)})
    assert trainer.engine == "mujoco"


class UserBug(Exception):
    def __init__(self, code):  # an exception class whose constructor the wrapper must not call again
        super().__init__(f"user bug {code}")


USER_EXCEPTIONS = [ValueError("bad value"), KeyError("missing"), ZeroDivisionError("division by zero"), UserBug(7), OSError(5, "io")]


def _raising(error, name):
    def fn(*args):
        raise error

    fn.__name__ = name
    return fn


@pytest.mark.parametrize("exception", USER_EXCEPTIONS, ids=[type(e).__name__ for e in USER_EXCEPTIONS])
@pytest.mark.parametrize("where", ["behavior", "fitness"])
def test_behaviour_or_fitness_that_raises_is_named_as_the_users_with_its_traceback(exception, where):
    fn = _raising(exception, "mybc")
    strategy = small(StandardES, fitness=fn) if where == "fitness" else small()
    trainer = on_bad_env(strategy, **({"behavior": fn} if where == "behavior" else {}))
    kind = "fitness" if where == "fitness" else "behaviour"
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), f"{kind} 'mybc'", f"raised {type(exception).__name__}")
    assert error.__cause__ is exception and trainer.generation == 0


@pytest.mark.parametrize("exception", USER_EXCEPTIONS, ids=[type(e).__name__ for e in USER_EXCEPTIONS])
@pytest.mark.parametrize("where", ["policy factory", "env factory", "stop", "callback"])
def test_user_function_that_raises_is_named_and_chained_and_still_its_class(exception, where):
    fn = _raising(exception, "mine")
    if where == "policy factory":
        call = lambda: Trainer(small(), bad_env(), policy=fn, workers=0)  # noqa: E731
    elif where == "env factory":
        call = lambda: Trainer(small(), fn, policy="linear", workers=0)  # noqa: E731
    else:
        trainer = on_bad_env(small())
        call = lambda: trainer.fit(2, progress=False, **{where: fn})  # noqa: E731
    error = raises(UserCodeError, call, f"{where} 'mine' raised {type(exception).__name__}")
    assert error.__cause__ is exception and isinstance(error, type(exception))
    if where in ("stop", "callback"):
        assert "after generation 0" in str(error)


def test_behaviour_that_raises_on_a_worker_process_is_named_with_its_traceback():
    trainer = on_bad_env(small(), behavior=_raising(ValueError("no x here"), "mybc"), workers=2, block_size=2)
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), "behaviour 'mybc'", "raised ValueError", "no x here")
    assert "Traceback" in str(error)
    trainer.close()


STOP_ANSWERS = [1, 0, "yes", None, np.float64(1.0), [True], np.array([True]), torch.tensor(True)]


@pytest.mark.parametrize("answer", STOP_ANSWERS, ids=[repr(v)[:30] for v in STOP_ANSWERS])
def test_stop_must_return_a_real_bool(answer):
    def criterion(record):
        return answer

    trainer = on_bad_env(small())
    error = raises(TypeError, lambda: trainer.fit(3, progress=False, stop=criterion), "stop 'criterion' must return True or False",
                   type(answer).__name__)
    assert trainer.generation == 1 and "after generation 0" in str(error)


@pytest.mark.parametrize("answer", [True, np.bool_(True)])
def test_stop_accepts_python_and_numpy_booleans(answer):
    trainer = on_bad_env(small())
    history = trainer.fit(3, progress=False, stop=lambda record: answer)
    assert len(history) == 1 and history[-1]["stopped_by"] == "stop"


OPTIMIZER_CASES = [("lr", NAN), ("lr", INF), ("lr", -1.0), ("weight_decay", NAN), ("weight_decay", -0.5), ("eps", NAN),
                   ("betas", (0.9, 1.5)), ("betas", (NAN, 0.999)), ("lr", "0.1")]


@pytest.mark.parametrize("key,value", OPTIMIZER_CASES, ids=[f"{k}={v!r}" for k, v in OPTIMIZER_CASES])
def test_optimizer_hyperparameters_changed_by_the_user_are_named_not_blamed_on_the_lr_being_large(key, value):
    trainer = on_bad_env(small())
    trainer.optimizer.param_groups[0][key] = value
    error = raises((ValueError, TypeError), lambda: trainer.fit(1, progress=False), f"param_groups[0]['{key}']")
    assert "too large" not in str(error) and trainer.generation == 0


def test_a_finite_step_too_large_for_the_mean_names_the_lr_actually_used():
    trainer = Trainer(small(optimizer="sgd"), ENV, workers=0)
    trainer.optimizer.param_groups[0]["lr"] = 3e38  # the strategy's lr stays 0.05
    raises(EvaluationError, lambda: trainer.fit(1, progress=False), "population mean non-finite", "lr 3e+38 may be too large")


@pytest.mark.parametrize("lr", [1e38, 3e38])
def test_a_step_torch_refuses_is_named_with_the_lr(lr):
    trainer = on_bad_env(small(lr=lr))
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), "the Adam step failed", f"lr {lr}")
    assert isinstance(error.__cause__, RuntimeError) and trainer.generation == 0


class InfiniteGradient(StandardES):
    """A loss whose value is finite (0) but whose gradient is not (the derivative of √x at 0)."""

    def loss(self, outcome, log_prob):
        return torch.sqrt((log_prob - log_prob.detach()).sum())


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # the noise table's weighted sum of inf
def test_a_non_finite_gradient_of_a_finite_loss_is_not_blamed_on_the_lr():
    trainer = on_bad_env(InfiniteGradient(population_size=4))
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), "the gradient is non-finite", "backward overflowed")
    assert "lr" not in str(error)


@pytest.mark.parametrize("field,value,words", [
    ("mean", INF, "observation mean"), ("mean", NAN, "observation mean"),
    ("var", INF, "observation standard deviation"), ("var", NAN, "observation standard deviation"),
])
def test_non_finite_observation_statistics_name_the_observations_not_the_fitness(field, value, words):
    trainer = on_bad_env(small(StandardES))
    getattr(trainer.obs_stats.rms, field)[1] = value
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), "env BadEnv", words, "generation 0")
    assert "fitness" not in str(error)


def test_a_population_mean_made_non_finite_by_the_user_is_named_before_evaluation():
    trainer = on_bad_env(small(StandardES))
    with torch.no_grad():
        trainer.population.mean[0] = NAN
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), "population mean is not finite", "before evaluation")
    assert "fitness" not in str(error)


@pytest.mark.parametrize("make,words", [
    (lambda: Trainer(MaxEnt(population_size=10**8), ENV, workers=0), ["update", "population_size"]),
    (lambda: Trainer(MaxEnt(population_size=10**6), ENV, workers=0), ["update", "population_size"]),
    (lambda: Trainer(QualityEvolvability(evolvability="maxent", population_size=10**7), ENV, workers=0), ["update", "population_size"]),
    (lambda: Trainer(GMM(base="maxent", population_size=10**7), ENV, workers=0), ["update", "population_size"]),
    (lambda: Trainer(NoveltyES(population_size=10**11), ENV, workers=0), ["samples", "population_size"]),
])
def test_populations_that_cannot_fit_on_this_machine_are_refused_before_allocating(monkeypatch, make, words):
    monkeypatch.setattr("evoes.run.trainer.NoiseTable", lambda *args: pytest.fail("the noise table was allocated"))
    raises(InsufficientMemoryError, make, "needs up to", *words)  # the machine's real available memory


@pytest.mark.parametrize("make", [
    lambda: Trainer(small(), ENV, workers=0, block_size=10**10),
    lambda: Trainer(small(StandardES), CHEETAH, workers=0, block_size=10**6),
    lambda: Trainer(small(StandardES), CHEETAH, workers=4, block_size=10**5),
])
def test_a_block_size_too_large_is_refused_with_a_hint_naming_block_size(sixteen_gib, make):
    raises(InsufficientMemoryError, make, "lower block_size")


REGISTER_CASES = [
    (lambda: evoes.register_strategy(3, MaxVar), TypeError, "strategy name"),
    (lambda: evoes.register_strategy("", MaxVar), ValueError, "strategy name"),
    (lambda: evoes.register_strategy("x-test", MaxVar, overwrite="yes"), TypeError, "overwrite"),
    (lambda: evoes.register_strategy("x-test", MaxVar()), TypeError, "Strategy subclass"),
    (lambda: evoes.register_strategy("x-test", print), TypeError, "Strategy subclass"),
    (lambda: evoes.register_policy(None, MLPPolicy), TypeError, "policy name"),
    (lambda: evoes.register_policy("x-test", MLPPolicy, overwrite=1), TypeError, "overwrite"),
    (lambda: evoes.register_behavior(b"x", lambda episode: 0.0), TypeError, "behaviour name"),
]


@pytest.mark.parametrize("call,error,words", REGISTER_CASES)
def test_registering_under_a_bad_name_or_switch_is_refused(call, error, words):
    raises(error, call, words)


@pytest.mark.parametrize("value,error", [("x", TypeError), (2.5, TypeError), (True, TypeError), (0, ValueError), (-4, ValueError)])
def test_maxent_block_entries_set_by_the_user_is_checked_at_construction(value, error):
    strategy = MaxEnt(population_size=8)
    strategy.block_entries = value
    raises(error, lambda: Trainer(strategy, ENV, workers=0), "block_entries")


@pytest.mark.parametrize("make", [
    lambda noise: evoes.populations.IsotropicGaussian(torch.tensor([0.0, NAN]), 0.1, noise),
    lambda noise: evoes.populations.IsotropicGaussian(np.array([INF, 0.0]), 0.1, noise),
    lambda noise: evoes.populations.IsotropicGaussian([1e39, 0.0], 0.1, noise),
    lambda noise: evoes.populations.GaussianMixture(torch.tensor([[0.0, 0.0], [NAN, 0.0]]), 0.1, noise),
])
def test_population_with_a_non_finite_mean_is_refused(make):
    from evoes.search.noise_table import NoiseTable

    raises(ValueError, lambda: make(NoiseTable(64, 0)), "must be finite", "1 non-finite")


@pytest.mark.parametrize("name,value,error", [("lr", NAN, ValueError), ("lr", -0.1, ValueError), ("lr", "0.1", TypeError),
                                              ("l2", INF, ValueError), ("optimizer", "adamw", ValueError)])
def test_strategy_hyperparameters_set_after_construction_are_checked_when_the_optimizer_is_made(name, value, error):
    strategy = small()
    setattr(strategy, name, value)
    message = str(raises(error, lambda: Trainer(strategy, ENV, workers=0), name))
    assert "Invalid" not in message  # not torch's own words


@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")  # 1e300 into the float32 observations
@pytest.mark.parametrize("fault,value", [("obs", np.full(3, INF, np.float32)), ("obs", np.array([0.0, NAN, 0.0], np.float32)),
                                         ("obs", np.full(3, 1e300)), ("reset_obs", np.array([-INF, 0.0, 0.0], np.float32))])
def test_an_env_returning_non_finite_observations_is_named_not_the_fitness(fault, value):
    trainer = on_bad_env(small(StandardES), fault, value, obs_probability=1.0)
    trainer.fit(1, progress=False)
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), "env BadEnv", "non-finite observation", "generation 1")
    assert "fitness" not in str(error) and np.isfinite(trainer.obs_stats.snapshot()[0]).all()


def test_an_error_of_evoes_raised_inside_a_user_function_passes_unchanged():
    def factory(observation_space, action_space):
        return Trainer(small(), ENV, workers=-1)  # evoes's own ValueError is a plain ValueError, not evoes's module

    def checked(record):
        raise EvaluationError("already named", generation=0)

    raises(UserCodeError, lambda: Trainer(small(), bad_env(), policy=factory, workers=0), "policy factory 'factory' raised ValueError")
    error = raises(EvaluationError, lambda: on_bad_env(small()).fit(1, progress=False, stop=checked), "already named")
    assert not isinstance(error, UserCodeError)


# -- the user's policy and the env's API are user code, named on every backend and engine -------------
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
    ("raise", ["policy Misbehaving_raise raised ArithmeticError: policy blew up", "(in step 2 at generation 0, samples 0-"]),
    ("wide", ["policy Misbehaving_wide forward returned outputs of shape (", "but the action space", "in step 2 at generation 0"]),
    ("text", ["policy Misbehaving_text forward returned <U1 values, not real numbers", "in step 2"]),
    ("bind", ["policy Misbehaving_bind raised ArithmeticError: no parameters today", "when bound to the block's parameters"]),
]


POLICY_CASES_28 = ([(kind, words, f"serial-{engine}") for kind, words in POLICY_FAULTS for engine in ("gymnasium", "mujoco")]
                   + [(*POLICY_FAULTS[0], "process-gymnasium"), (*POLICY_FAULTS[1], "process-mujoco")])  # workers cost seconds each


@pytest.mark.parametrize("kind,words,where", POLICY_CASES_28, ids=[f"{k}-{w}" for k, _, w in POLICY_CASES_28])
def test_a_policy_that_raises_or_returns_the_wrong_actions_is_named_with_generation_and_sample(kind, words, where):
    backend, engine = where.split("-")
    env = bad_env() if engine == "gymnasium" else CHEETAH
    trainer = Trainer(small(), env, policy=globals()[f"Misbehaving_{kind}"], noise_table_size=2**14, horizon=5, engine=engine,
                      workers=0 if backend == "serial" else 2, block_size=2)
    with trainer:
        error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), *words)
    assert error.generation == 0 and error.sample in (0, 2) and trainer.generation == 0
    if backend == "serial":
        assert error.__cause__ is not None
    else:
        assert re.search(r"\(in worker process \d+ \(pid \d+\); its traceback follows\)", str(error))


def test_a_discrete_policy_with_the_wrong_number_of_logits_is_named():
    class ThreeLogits(LinearPolicy):
        def forward(self, params):
            return lambda obs: np.zeros((len(obs), 3), np.float32)

    trainer = Trainer(small(), "CartPole-v1", policy=ThreeLogits, workers=0, noise_table_size=2**14, horizon=3)
    raises(EvaluationError, lambda: trainer.fit(1, progress=False), "policy ThreeLogits forward returned outputs of shape (",
           "Discrete(2) needs (", "2 logits per observation", "in step 0 at generation 0")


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
    ("step4", ["returned 4 values, not the 5 of Gymnasium's API (observation, reward, terminated, truncated, info)", "in step 1"], 0),
    ("reset_obs_only", ["not the tuple (observation, info) of Gymnasium's API", "in reset"], 0),
    ("terminated_array", ["returned terminated=array([False,  True]) (ndarray), not True or False", "in step 1"], 0),
    ("info_none", ["returned an info that is None (NoneType), not a dict", "in step 1"], 0),
]  # on worker processes the same checks run in the same batch code (see test_observation_of_wrong_shape_on_worker_processes)


@pytest.mark.parametrize("fault,words,workers", API_FAULTS, ids=[f"{f}-workers{w}" for f, _, w in API_FAULTS])
def test_an_env_that_breaks_gymnasiums_api_is_named_with_generation_and_sample(tmp_path, fault, words, workers):
    trainer = Trainer(small(), lambda: OldApiEnv(fault), policy="linear", noise_table_size=2**14, workers=workers, block_size=2)
    with trainer:
        error = raises(EvaluationError, lambda: trainer.fit(2, progress=False), "env OldApiEnv", *words)
    assert error.generation in (0, 1) and error.sample is not None and f"sample {error.sample}" in str(error)
