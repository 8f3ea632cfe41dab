"""The training loop: climbing, history, determinism, save/load, and clear errors on bad input."""

import json
import os

import gymnasium as gym
import numpy as np
import pytest
import torch

from evoes import GMM, EvaluationError, MaxEnt, MaxVar, StandardES, Trainer, register_behavior
from evoes.behaviors import BEHAVIORS
from helpers import BadEnv, QuadraticEnv, RandomStartEnv, TupleActionEnv
from refusals import raises, tiny

ENV = "evoes/InterferencePattern-v0"
NAN, INF = float("nan"), float("inf")


def small(strategy_cls=MaxVar, **kwargs):
    return strategy_cls(**{"population_size": 20, "sigma": 0.5, "lr": 0.05, **kwargs})


def strip(history):
    """Records without wall times and without which budget ended each ``fit`` call."""
    return [{k: v for k, v in r.items() if k not in ("seconds", "stopped_by")} for r in history]


def test_standard_es_climbs_a_quadratic():
    trainer = Trainer(StandardES(population_size=50, sigma=0.2, lr=0.05), QuadraticEnv(), policy="constant", workers=0)
    history = trainer.fit(150, progress=False)
    assert history[-1]["fitness_mean"] > history[0]["fitness_mean"]
    assert np.allclose(trainer.population.mean.detach().numpy(), [1.5, -0.5], atol=0.1)


def test_history_records_each_generation():
    trainer = Trainer(small(), ENV, init_params=[1.0], workers=0)
    history = trainer.fit(3, progress=False)
    assert [r["generation"] for r in history] == [0, 1, 2] and trainer.history is history
    record = history[-1]
    for key in ("bc_mean", "bc_std", "fitness_max", "fitness_mean", "env_steps", "seconds"):
        assert key in record
    assert len(record["bc_mean"]) == len(record["bc_std"]) == 1
    assert record["env_steps"] == 20 and 0 < record["seconds"] < 60
    trainer.fit(2, progress=False)
    assert [r["generation"] for r in trainer.history] == [0, 1, 2, 3, 4]
    assert trainer.population.mean.shape == (1,)


def test_same_seed_same_run_and_different_seed_differs():
    runs = [Trainer(small(MaxEnt), ENV, init_params=[1.0], seed=s, workers=0).fit(5, progress=False) for s in (3, 3, 4)]
    assert strip(runs[0]) == strip(runs[1])
    assert strip(runs[0]) != strip(runs[2])


def test_worker_count_does_not_change_the_run():
    results = []
    for workers in (0, 1, 2):
        with Trainer(
            small(MaxEnt, population_size=40), ENV, init_params=[1.0], seed=9, workers=workers, block_size=4
        ) as t:
            t.fit(3, progress=False)
            results.append((strip(t.history), t.population.mean.detach().clone(), t.last_result.bc.copy()))
    for history, mean, bc in results[1:]:
        assert history == results[0][0]
        assert torch.equal(mean, results[0][1])
        assert np.array_equal(bc, results[0][2])


@pytest.mark.parametrize("strategy_cls", [MaxVar, MaxEnt, StandardES])
def test_save_load_resume_is_bit_identical(tmp_path, strategy_cls):
    straight = Trainer(small(strategy_cls), ENV, init_params=[1.0], seed=1, workers=0)
    straight.fit(4, progress=False)

    first = Trainer(small(strategy_cls), ENV, init_params=[1.0], seed=1, workers=0)
    first.fit(2, progress=False)
    path = tmp_path / "run.pt"
    first.save(path)
    resumed = Trainer.load(path, workers=0)
    resumed.fit(2, progress=False)

    assert torch.equal(resumed.population.mean, straight.population.mean)
    assert strip(resumed.history) == strip(straight.history)
    assert resumed.generation == 4
    from evoes.checkpoint.container import TEMP_SUFFIX

    assert sorted(os.listdir(tmp_path)) == ["run.pt"] and not [
        p for p in os.listdir(tmp_path) if p.endswith(TEMP_SUFFIX)
    ]


def test_log_dir_and_checkpoint_path(tmp_path):
    trainer = Trainer(small(), ENV, init_params=[1.0], workers=0)
    trainer.fit(3, progress=False, log_dir=tmp_path / "log", checkpoint_path=tmp_path / "ck.pt", checkpoint_every=2)
    lines = (tmp_path / "log" / "history.jsonl").read_text().splitlines()
    assert [json.loads(line)["generation"] for line in lines] == [0, 1, 2]
    assert Trainer.load(tmp_path / "ck.pt").generation == 3


def test_failed_save_keeps_the_old_checkpoint(tmp_path, monkeypatch):
    trainer = Trainer(small(), ENV, init_params=[1.0], workers=0)
    trainer.fit(1, progress=False)
    path = tmp_path / "ck.pt"
    trainer.save(path)
    before = path.read_bytes()

    import evoes.checkpoint

    def broken_fsync(fd):
        raise OSError("disk full")

    monkeypatch.setattr(evoes.checkpoint.os, "fsync", broken_fsync)
    trainer.fit(1, progress=False)
    with pytest.raises(OSError, match="disk full"):
        trainer.save(path)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["ck.pt"]


def test_non_finite_bc_names_generation_and_sample_and_keeps_checkpoint(tmp_path):
    state = {"poison": False}

    def fragile(episode):
        value = float(episode.observation[0])
        return [float("nan") if state["poison"] and value > 0 else value]

    trainer = Trainer(small(), ENV, behavior=fragile, init_params=[1.0], workers=0)
    path = tmp_path / "ck.pt"
    trainer.fit(2, progress=False, checkpoint_path=path, allow_pickle=True)
    before = path.read_bytes()
    state["poison"] = True
    with pytest.raises(
        EvaluationError, match=r"behaviour 'fragile' at generation 2, sample \d+ returned a non-finite value"
    ) as info:
        trainer.fit(2, progress=False, checkpoint_path=path, allow_pickle=True)
    assert info.value.generation == 2 and info.value.sample is not None
    assert path.read_bytes() == before


def test_non_finite_fitness_is_reported():
    trainer = Trainer(small(StandardES, fitness=lambda episode: float("inf")), ENV, init_params=[1.0], workers=0)
    with pytest.raises(
        EvaluationError, match=r"fitness '<lambda>' at generation 0, sample 0 returned a non-finite value \[inf\]"
    ):
        trainer.fit(1, progress=False)


def test_custom_behavior_registered_by_name():
    register_behavior("test-doubled", lambda episode: 2 * np.asarray(episode.observation, dtype=float))
    try:
        trainer = Trainer(small(), ENV, behavior="test-doubled", init_params=[1.0], workers=0)
        trainer.fit(1, progress=False)
        assert np.allclose(trainer.last_result.bc, 2 * np.asarray(trainer.last_result.fitness)[:, None], atol=1e-5)
    finally:
        BEHAVIORS._items.pop("test-doubled")


@pytest.mark.parametrize(
    "kwargs,error,message",
    [
        ({"behavior": "no-such-behaviour"}, ValueError, "unknown behaviour 'no-such-behaviour'"),
        ({"init_params": [1.0, 2.0]}, ValueError, "init_params has 2 values"),
        ({"seed": -1}, ValueError, "seed must be"),
        ({"policy": "transformer"}, ValueError, "unknown policy"),
        ({"horizon": 0}, ValueError, "horizon must be"),
    ],
)
def test_bad_trainer_arguments(kwargs, error, message):
    with pytest.raises(error, match=message):
        Trainer(small(), ENV, workers=0, **kwargs)


def test_bad_strategy_env_and_action_space():
    with pytest.raises(ValueError, match="unknown strategy 'maxfun'"):
        Trainer("maxfun", ENV)
    with pytest.raises(ValueError, match="unknown env id 'NoSuchEnv-v9'"):
        Trainer(small(), "NoSuchEnv-v9")
    with pytest.raises(TypeError, match="Box and Discrete action spaces, got Tuple"):
        Trainer(small(), TupleActionEnv(), policy="constant", workers=0)
    with pytest.raises(ValueError, match="generations must be"):
        Trainer(small(), ENV, workers=0).fit(-1)
    with pytest.raises(ValueError, match="env instance is evaluated in this process"):
        Trainer(small(), gym.make(ENV), workers=2)


def test_gmm_strategies_are_registered_and_validate():
    from evoes import GMM, GMMSplit, get_strategy

    assert isinstance(get_strategy("gmm", base="maxent", population_size=10), GMM)
    assert isinstance(get_strategy("gmm-split"), GMMSplit)
    with pytest.raises(ValueError, match="components must be"):
        GMM(components=0)
    with pytest.raises(ValueError, match="pass init_from"):
        Trainer(GMMSplit(), ENV, workers=0)


def test_vanilla_gmm_initialises_components_separately_and_reports_them():
    from evoes import GMM

    trainer = Trainer(
        GMM(base="maxvar", components=3, population_size=40, sigma=0.05), QuadraticEnv(), policy="linear", workers=0
    )
    means = trainer.population.means.detach()
    assert means.shape == (3, trainer.policy.num_params)
    assert not torch.equal(means[0], means[1]) and not torch.equal(means[1], means[2])
    record = trainer.fit(2, progress=False)[-1]
    assert [c["component"] for c in record["components"]] == [0, 1, 2]
    assert sum(c["count"] for c in record["components"]) == 40


def test_gmm_split_seeds_components_from_samples_of_the_source(tmp_path):
    from evoes import GMMSplit

    source = Trainer(MaxVar(population_size=20, sigma=0.3, lr=0.05), ENV, init_params=[7.0], workers=0)
    source.fit(2, progress=False)
    source.save(tmp_path / "source.pt")
    split = Trainer(
        GMMSplit(base="maxent", components=2, population_size=20, sigma=0.1),
        ENV,
        init_from=tmp_path / "source.pt",
        workers=0,
    )
    means = split.population.means.detach()
    centre = source.population.mean.detach()
    assert not torch.equal(means[0], means[1])
    assert torch.all((means - centre).abs() < 5 * 0.3)  # samples of N(θ, σ_source²)
    again = Trainer(
        GMMSplit(base="maxent", components=2, population_size=20, sigma=0.1), ENV, init_from=source, workers=0
    )
    assert torch.equal(again.population.means, split.population.means)  # seeded
    split.fit(3, progress=False)
    path = tmp_path / "split.pt"
    split.save(path)
    resumed = Trainer.load(path, workers=0)
    split.fit(2, progress=False)
    resumed.fit(2, progress=False)
    assert torch.equal(resumed.population.means, split.population.means)


def test_adaptation_from_a_checkpoint_keeps_policy_and_observation_statistics(tmp_path):
    pretrained = Trainer(
        MaxEnt(population_size=8, sigma=0.05), "evoes/HalfCheetah-v5", horizon=10, workers=0, obs_probability=1.0
    )
    pretrained.fit(2, progress=False)
    pretrained.save(tmp_path / "pre.pt")
    adapt = Trainer(
        StandardES(population_size=8, sigma=0.05, fitness="final_x"),
        "evoes/HalfCheetah-v5",
        horizon=10,
        init_from=tmp_path / "pre.pt",
        workers=0,
    )
    assert torch.equal(adapt.population.mean, pretrained.population.mean)
    assert np.array_equal(adapt.obs_stats.snapshot()[0], pretrained.obs_stats.snapshot()[0])
    assert adapt.policy.num_params == pretrained.policy.num_params
    record = adapt.fit(1, progress=False)[-1]
    assert record["fitness_mean"] == pytest.approx(record["bc_mean"][0])
    with pytest.raises(ValueError, match="init_params or init_from"):
        Trainer(
            StandardES(population_size=8),
            "evoes/HalfCheetah-v5",
            init_from=pretrained,
            init_params=np.zeros(3),
            workers=0,
        )


def ctrl_c_at(trainer, evaluation: int) -> Trainer:
    """``trainer`` with Ctrl-C arriving during its ``evaluation``-th generation's evaluation."""
    evaluate, calls = trainer._evaluate, []

    def interrupted(*args):
        calls.append(1)
        if len(calls) == evaluation:
            raise KeyboardInterrupt
        return evaluate(*args)

    trainer._evaluate = interrupted
    return trainer


def test_ctrl_c_in_fit_undoes_the_cut_generation_saves_and_says_how_to_go_on(tmp_path, capsys):
    make = lambda: Trainer(small(), ENV, init_params=[1.0], workers=0)
    straight = make()
    straight.fit(5, progress=False)
    path = tmp_path / "run.ckpt"
    cut = ctrl_c_at(make(), 3)
    history = cut.fit(5, progress=False, checkpoint_path=path, checkpoint_every=10)
    err = capsys.readouterr().err
    assert cut.generation == 2 and len(history) == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"interrupted after generation 2: Trainer.load({str(path)!r}).fit() goes on" in err
    assert Trainer.load(path, workers=0).generation == 2
    cut.fit(progress=False)
    assert cut.generation == 5 and torch.equal(cut.population.mean, straight.population.mean)
    assert strip(cut.history) == strip(straight.history)


def test_ctrl_c_without_a_checkpoint_path_says_the_trainer_holds_the_run(capsys):
    trainer = ctrl_c_at(Trainer(small(), ENV, init_params=[1.0], workers=0), 2)
    trainer.fit(3, progress=False)
    err = capsys.readouterr().err
    assert "interrupted after generation 1: trainer.fit() goes on" in err and "Traceback" not in err


def test_help_lists_every_setting_with_its_meaning():
    import dataclasses
    import pydoc

    from evoes.run.run_config import Execution, RunConfig

    text = pydoc.render_doc(Trainer, renderer=pydoc.plaintext)
    for cls in (RunConfig, Execution):
        for field in dataclasses.fields(cls):
            assert len(field.metadata["doc"].split()) >= 3, f"{field.name} has no sentence"
            assert f"{field.name} (default {field.default!r}): {field.metadata['doc']}" in text


def test_the_memory_estimate_counts_the_behaviours_declared_width():
    from evoes.run.resources import DRIVER_PER_SAMPLE

    n = 100
    parts = {
        behavior: Trainer(MaxVar(population_size=n), "evoes/Ant-v5", behavior=behavior, workers=0)
        .memory_estimate()
        .parts
        for behavior in ("final_x", "final_xy")
    }
    assert parts["final_x"]["samples"] == n * (DRIVER_PER_SAMPLE + 3 * 8 * 1)
    assert parts["final_xy"]["samples"] == n * (DRIVER_PER_SAMPLE + 3 * 8 * 2)


@pytest.mark.parametrize("deterministic", [False, True])
def test_deterministic_resets_start_every_episode_from_the_runs_seed(deterministic):
    trainer = Trainer(
        StandardES(population_size=8, sigma=0.1, lr=0.01),
        RandomStartEnv(),
        behavior="final_obs",
        workers=0,
        seed=5,
        deterministic_resets=deterministic,
    )
    trainer.fit(2, progress=False)
    starts = np.concatenate([trainer.last_result.bc, trainer.sample_behaviors(6)])
    seeded = RandomStartEnv().reset(seed=5)[0]
    if deterministic:
        assert np.array_equal(starts, np.tile(seeded, (len(starts), 1)))
    else:
        assert len(np.unique(starts, axis=0)) > 1
    assert trainer.state_dict()["deterministic_resets"] is deterministic


def test_deterministic_resets_are_kept_by_the_checkpoint(tmp_path):
    trainer = Trainer(small(), ENV, init_params=[1.0], workers=0, deterministic_resets=True)
    trainer.save(tmp_path / "run.evoes")
    assert Trainer.load(tmp_path / "run.evoes").config.deterministic_resets is True
    with pytest.raises(TypeError, match="deterministic_resets"):
        Trainer(small(), ENV, workers=0, deterministic_resets="yes")


def test_numpy_and_0d_numbers_are_accepted_and_normalised():
    strategy = MaxEnt(
        population_size=np.int64(16),
        sigma=np.float32(0.5),
        lr=torch.tensor(0.01),
        l2=np.int8(0),
        kernel_std=np.float64(1.0),
        mirrored=np.bool_(True),
    )
    assert type(strategy.population_size) is int and strategy.population_size == 16
    assert all(type(getattr(strategy, k)) is float for k in ("sigma", "lr", "l2", "kernel_std"))
    assert strategy.mirrored is True
    assert GMM(components=np.int32(3), population_size=8).components == 3
    trainer = Trainer(
        tiny(),
        ENV,
        seed=np.int64(3),
        workers=np.int64(0),
        horizon=np.int32(5),
        block_size=np.uint8(4),
        noise_table_size=np.int64(2**12),
        obs_probability=np.float32(0.5),
        obs_clip=np.int64(3),
    )
    assert (trainer.seed, trainer.workers, trainer.horizon, trainer.block_size, trainer.noise.size) == (
        3,
        0,
        5,
        4,
        2**12,
    )
    assert all(type(v) is int for v in (trainer.seed, trainer.workers, trainer.horizon, trainer.block_size))
    trainer.fit(np.int64(1), progress=False, checkpoint_every=np.int16(1))
    assert trainer.generation == 1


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
    + [
        ("init_params", v, TypeError)
        for v in (["a"], "1.0", [1 + 2j], [True], {"x": 1}, [[1.0], [1.0, 2.0]], [None], object())
    ]
    + [("init_params", v, ValueError) for v in ([NAN], [INF], np.array([-INF]), [1.0, 2.0], [])]
    + [("init_params", v, ValueError) for v in ([1e39],)]
)


@pytest.mark.parametrize("name,value,error", TRAINER_CASES, ids=[f"{n}={v!r}"[:40] for n, v, _ in TRAINER_CASES])
def test_trainer_argument_refused(name, value, error):
    raises(error, lambda: Trainer(tiny(), ENV, **{"workers": 0, name: value}), name)


def test_noise_table_smaller_than_the_policy_is_refused():
    raises(
        ValueError,
        lambda: Trainer(tiny(), "evoes/HalfCheetah-v5", noise_table_size=1000, workers=0),
        "noise_table_size",
        "1000",
        "parameters",
    )


@pytest.mark.parametrize(
    "call,error,words",
    [
        (lambda: Trainer(MaxVar, ENV), TypeError, ["strategy", "class MaxVar", "MaxVar(...)"]),
        (lambda: Trainer(3, ENV), TypeError, ["strategy", "3"]),
        (lambda: Trainer(tiny(), None), TypeError, ["env", "None"]),
        (lambda: Trainer(tiny(), 42), TypeError, ["env", "42"]),
        (lambda: Trainer(tiny(), BadEnv(), env_kwargs={"x": 1}, workers=0), ValueError, ["env_kwargs", "env id"]),
        (lambda: Trainer(tiny(), "NoSuchEnv-v9"), ValueError, ["NoSuchEnv-v9"]),
        (lambda: Trainer(tiny(), BadEnv(), workers=2), ValueError, ["env instance", "workers=0"]),
        (lambda: Trainer(tiny(), ENV, init_from=3, workers=0), TypeError, ["init_from", "3"]),
    ],
)
def test_strategy_and_env_arguments_refused(call, error, words):
    raises(error, call, *words)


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
    trainer = Trainer(tiny(), ENV, workers=0)
    kwargs = {"generations": 1, "progress": False, name: value}
    raises(error, lambda: trainer.fit(**kwargs), name)
    assert trainer.generation == 0 and trainer._backend is None


ENGINE_BACKEND_CASES = (
    [("engine", v, TypeError) for v in (3, 3.0, None, ["mujoco"], b"auto", True)]
    + [("engine", v, ValueError) for v in ("mujco", "MuJoCo", "")]
    + [("backend", v, TypeError) for v in (3.0, 3, ["process"], object(), True, b"serial")]
    + [("backend", v, ValueError) for v in ("proces", "threads")]
    + [("env_kwargs", v, TypeError) for v in ({1: 2}, {None: 1}, {("a",): 1}, {b"x": 1})]
)


@pytest.mark.parametrize(
    "name,value,error", ENGINE_BACKEND_CASES, ids=[f"{n}={v!r}"[:40] for n, v, _ in ENGINE_BACKEND_CASES]
)
def test_engine_backend_and_env_kwargs_of_the_wrong_kind(name, value, error):
    raises(error, lambda: Trainer(tiny(), ENV, **{name: value}), name)
