"""Ask/tell: the trainer's run replayed from its own BCs, dense and memory-flat samples, the update
left as it was when it fails, and save/load between an ask and its tell."""

import pathlib
import re

import numpy as np
import pytest
import torch

from evoes import (
    GMM,
    AskTell,
    CheckpointError,
    EvaluationError,
    InsufficientMemoryError,
    MaxEnt,
    MaxVar,
    QualityEvolvability,
    StandardES,
    Trainer,
)
from evoes import checkpoint
from evoes.run import resources
from evoes.populations import Samples
from refusals import raises

ENV = "evoes/InterferencePattern-v0"
NAN, INF = float("nan"), float("inf")


def replayed(strategy, env, generations=3, **trainer_kwargs):
    """A trainer run and what it evaluated each generation: (trainer, its initial population
    state, [(samples, bcs, fitness, lengths)])."""
    trainer = Trainer(strategy(), env, workers=0, seed=5, **trainer_kwargs)
    initial = {k: v.clone() for k, v in trainer.population.state_dict().items()}
    seen = []
    trainer.fit(
        generations,
        progress=False,
        callback=lambda t, r: seen.append(
            (t.last_samples, t.last_result.bc.copy(), t.last_result.fitness.copy(), t.last_result.length.copy())
        ),
    )
    return trainer, next(iter(initial.values())), seen


CASES = {
    "maxent-interference-preset": (lambda: MaxEnt(population_size=8, sigma=0.5), ENV, {}),
    "maxvar-cartpole-linear-unmirrored": (
        lambda: MaxVar(population_size=7, sigma=0.1, mirrored=False),
        "CartPole-v1",
        {"policy": "linear", "horizon": 15, "obs_probability": 0.5},
    ),
    "standard-es-cartpole": (
        lambda: StandardES(population_size=6, sigma=0.1),
        "CartPole-v1",
        {"policy": "linear", "horizon": 15, "obs_probability": 1.0},
    ),
    "gmm-two-components": (lambda: GMM(base="maxvar", components=2, population_size=8, sigma=0.5), ENV, {}),
}


@pytest.mark.parametrize("case", CASES)
def test_ask_tell_with_the_trainers_bcs_is_the_trainers_run(case):
    strategy, env, kwargs = CASES[case]
    trainer, initial, seen = replayed(strategy, env, **kwargs)
    es = AskTell(strategy(), init_params=initial, seed=5)
    for samples, bcs, fitness, lengths in seen:
        params = es.ask()
        assert np.array_equal(es.samples.noise_index, samples.noise_index) and np.array_equal(
            es.samples.sign, samples.sign
        )
        assert np.array_equal(es.samples.component, samples.component)
        assert params.shape == (len(samples), trainer.policy.num_params)
        es.tell(bcs=bcs, fitness=fitness, lengths=lengths)
    for key, value in trainer.population.state_dict().items():
        assert torch.equal(value, es.population.state_dict()[key]), key
    assert not torch.equal(trainer.population.mean.detach(), initial.reshape(-1, trainer.population.dim).mean(0))
    assert es.rng.bit_generator.state == trainer.rng.bit_generator.state
    skip = ("seconds", "stopped_by", "workers_lost")
    assert [{k: v for k, v in r.items() if k not in skip} for r in trainer.history] == [
        {k: v for k, v in r.items() if k not in skip} for r in es.history
    ]


def test_ask_gives_dense_parameters_or_descriptors_that_rebuild_them():
    theta = np.linspace(-1.0, 1.0, 12)
    dense = AskTell(MaxEnt(population_size=10, sigma=0.1), init_params=theta, seed=1)
    flat = AskTell(MaxEnt(population_size=10, sigma=0.1), init_params=theta, seed=1)
    params = dense.ask()
    samples = flat.ask(dense=False)
    assert params.shape == (10, 12) and params.dtype == np.float32 and isinstance(samples, Samples)
    assert np.array_equal(flat.parameters_of(), params)
    assert np.array_equal(flat.parameters_of(3), params[3]) and np.array_equal(
        flat.parameters_of([0, 9]), params[[0, 9]]
    )
    expected = theta.astype(np.float32) + np.float32(0.1) * flat.noise.get(samples.noise_index[3], 12) * samples.sign[3]
    assert np.array_equal(params[3], expected)
    assert np.allclose(params[0] + params[1], 2 * theta) and not np.allclose(params[0], theta)  # a mirrored pair
    assert np.array_equal(dense.env_seeds[0::2], dense.env_seeds[1::2])  # mirrored pairs share an env seed


def test_a_numpy_evaluation_loop_climbs():
    target = np.array([1.5, -0.5])
    es = AskTell(StandardES(population_size=20, sigma=0.2, lr=0.1), init_params=np.zeros(2), seed=0)
    for _ in range(60):
        params = es.ask()
        fitness = -((params - target) ** 2).sum(axis=1)
        record = es.tell(bcs=params, fitness=fitness)
    assert np.linalg.norm(es.mean.numpy() - target) < 0.3 < np.linalg.norm(target)
    assert record["generation"] == 59 and record["env_steps"] == 0 and len(es.history) == 60


def test_an_update_that_is_not_finite_changes_nothing_and_the_samples_stay_asked():
    es = AskTell(StandardES(population_size=8, sigma=0.01, optimizer="sgd", lr=3e38), init_params=[1.0], seed=2)
    twin = AskTell(StandardES(population_size=8, sigma=0.01, optimizer="sgd", lr=0.01), init_params=[1.0], seed=2)
    params, _ = es.ask(), twin.ask()
    fitness = params[:, 0].astype(np.float64)  # the fitness follows the noise: a steep gradient
    with pytest.raises(EvaluationError, match="generation 0: the update made the population mean non-finite"):
        es.tell(bcs=params, fitness=fitness)
    assert (
        es.generation == 0
        and es.history == []
        and es.mean.tolist() == [1.0]
        and np.array_equal(es.parameters_of(), params)
    )
    es.optimizer.param_groups[0]["lr"] = 0.01
    es.tell(bcs=params, fitness=fitness)
    twin.tell(bcs=params, fitness=fitness)
    assert torch.equal(es.mean, twin.mean) and es.mean.tolist() != [1.0] and es.generation == 1


@pytest.mark.parametrize(
    "strategy",
    [
        lambda: MaxEnt(population_size=8, sigma=0.3),
        lambda: GMM(base="maxent", components=2, population_size=8, sigma=0.3),
    ],
)
def test_save_and_load_between_an_ask_and_its_tell_goes_on_bit_for_bit(tmp_path, strategy):
    init = np.zeros((2, 3)) + [[0.0], [1.0]] if isinstance(strategy(), GMM) else np.zeros(3)
    straight, interrupted = AskTell(strategy(), init_params=init, seed=4), AskTell(strategy(), init_params=init, seed=4)

    def evaluate(params):
        return np.stack([np.sin(params).sum(1), params[:, 0]], axis=1)

    for es in (straight, interrupted):
        for _ in range(2):
            params = es.ask()
            es.tell(bcs=evaluate(params), fitness=params[:, 1])
    interrupted.ask()
    interrupted.save(tmp_path / "es.ckpt")
    resumed = AskTell.load(tmp_path / "es.ckpt")
    assert resumed.generation == 2 and resumed.history == interrupted.history
    for es in (straight, resumed):
        params = es.ask() if es is straight else es.parameters_of()
        es.tell(bcs=evaluate(params), fitness=params[:, 1])
        params = es.ask()
        es.tell(bcs=evaluate(params), fitness=params[:, 1])
    assert torch.equal(straight.population.state_dict().popitem()[1], resumed.population.state_dict().popitem()[1])
    assert straight.history[-1]["objective"] == resumed.history[-1]["objective"]
    assert resumed.optimizer.param_groups[0]["lr"] == straight.strategy.lr


def test_ask_tell_and_trainer_files_are_told_apart(tmp_path):
    es = AskTell(MaxVar(population_size=8), init_params=[0.0])
    es.save(tmp_path / "es.ckpt")
    trainer = Trainer(MaxVar(population_size=8), ENV, workers=0)
    trainer.save(tmp_path / "trainer.ckpt")
    with pytest.raises(CheckpointError, match="AskTell.load"):
        Trainer.load(tmp_path / "es.ckpt")
    with pytest.raises(CheckpointError, match="not an evoes-ask-tell file"):
        AskTell.load(tmp_path / "trainer.ckpt")
    blob = bytearray((tmp_path / "es.ckpt").read_bytes())
    blob[-3] ^= 1
    (tmp_path / "bad.ckpt").write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match="checksum"):
        AskTell.load(tmp_path / "bad.ckpt")


# -- an AskTell file gets the checks a trainer's checkpoint gets ----------------------------------------
def saved_mid_generation(tmp_path, strategy=None) -> pathlib.Path:
    """An AskTell two generations in, asked for its third and saved before the tell."""
    es = AskTell(strategy or MaxEnt(population_size=8, sigma=0.1), init_params=np.zeros(10), seed=3)
    for _ in range(2):
        params = es.ask()
        es.tell(bcs=params[:, :2], fitness=params[:, 0], lengths=np.full(len(params), 5))
    es.ask()
    es.save(tmp_path / "es.ckpt")
    return tmp_path / "es.ckpt"


def rewritten(path, edit):
    """The file with ``edit(state description, tensors)`` applied and its checksum recomputed."""
    description, tensors = checkpoint.read_container(path)
    tensors = dict(tensors)
    edit(description["state"], tensors)
    out = path.parent / "tampered.ckpt"
    checkpoint.write(out, description, tensors)
    return out


def at(*keys, value):
    def edit(state, tensors):
        for key in keys[:-1]:
            state = state[key]
        state[keys[-1]] = value

    return edit


def tensor(name, make):
    def edit(state, tensors):
        tensors[name] = make(tensors[name])

    return edit


STEP, PENDING = "state.optimizer[0].step", "state.pending"
ASK_TELL_TAMPERED = {
    "step 1000": (tensor(STEP, lambda x: torch.tensor(1000.0)), "state.optimizer[0].step"),
    "step -5": (tensor(STEP, lambda x: torch.tensor(-5.0)), "state.optimizer[0].step"),
    "exp_avg_sq negative": (tensor("state.optimizer[0].exp_avg_sq", lambda x: -1 - x), "state.optimizer[0].exp_avg_sq"),
    "exp_avg NaN": (
        tensor("state.optimizer[0].exp_avg", lambda x: torch.full_like(x, float("nan"))),
        "state.optimizer[0].exp_avg",
    ),
    "exp_avg shape": (tensor("state.optimizer[0].exp_avg", lambda x: torch.zeros(3)), "state.optimizer[0].exp_avg"),
    "generation 7": (at("generation", value=7), "state.history"),
    "generation -3": (at("generation", value=-3), "state.generation"),
    "generation 2.9": (at("generation", value=2.9), "state.generation"),
    "history emptied": (at("history", value=[]), "state.history"),
    "history text": (at("history", value="abc"), "state.history"),
    "history record renumbered": (lambda s, t: s["history"][1].update(generation=0), "state.history[1].generation"),
    "sign 1000": (tensor(f"{PENDING}.sign", lambda x: x * 1000), "state.pending.sign"),
    "sign unmirrored": (tensor(f"{PENDING}.sign", lambda x: x.abs()), "state.pending.sign"),
    "noise_index at the table's end": (
        tensor(f"{PENDING}.noise_index", lambda x: torch.full_like(x, 2**20 - 1)),
        "state.pending.noise_index",
    ),
    "noise_index negative": (
        tensor(f"{PENDING}.noise_index", lambda x: torch.full_like(x, -4)),
        "state.pending.noise_index",
    ),
    "noise_index split pair": (
        tensor(f"{PENDING}.noise_index", lambda x: x + torch.arange(len(x)) % 2),
        "state.pending.noise_index",
    ),
    "noise_index fractional": (
        tensor(f"{PENDING}.noise_index", lambda x: x.double() + 0.5),
        "state.pending.noise_index",
    ),
    "env_seeds cut to 3": (tensor(f"{PENDING}.env_seeds", lambda x: x[:3].clone()), "state.pending.env_seeds"),
    "env_seeds beyond the draws": (
        tensor(f"{PENDING}.env_seeds", lambda x: torch.full_like(x, 2**40)),
        "state.pending.env_seeds",
    ),
    "component 3": (tensor(f"{PENDING}.component", lambda x: torch.full_like(x, 3)), "state.pending.component"),
    "pending keys": (lambda s, t: s["pending"].pop("sign"), "state.pending"),
    "bc_dim 5": (at("bc_dim", value=5), "state.bc_dim"),
    "bc_dim -1": (at("bc_dim", value=-1), "state.bc_dim"),
    "bc_dim text": (at("bc_dim", value="x"), "state.bc_dim"),
    "bc_dim null after generations": (at("bc_dim", value=None), "state.bc_dim"),
    "rng oversized": (at("rng", "state", "state", value=2**200), "state.rng.state.state"),
    "rng generator": (at("rng", "bit_generator", value="MT19937"), "state.rng.bit_generator"),
    "seed negative": (at("seed", value=-1), "state.seed"),
    "noise size text": (at("noise", "size", value="big"), "state.noise.size"),
    "noise smaller than the parameters": (at("noise", "size", value=4), "state.population.mean"),
    "strategy state infinite": (at("strategy_state", value={"scale": float("inf")}), "state.strategy_state.scale"),
    "unknown field": (at("extra", value=1), "state"),
}


@pytest.mark.parametrize("case", list(ASK_TELL_TAMPERED))
def test_a_tampered_ask_tell_file_is_refused_naming_the_file_and_the_field(tmp_path, case):
    edit, field = ASK_TELL_TAMPERED[case]
    path = rewritten(saved_mid_generation(tmp_path), edit)
    with pytest.raises(CheckpointError) as error:
        AskTell.load(path)
    message = str(error.value)
    assert message.startswith(f"{path}: ") and message.count(str(path)) == 1, message
    assert f"the field {field!r}" in message, message


@pytest.mark.parametrize(
    "strategy",
    [
        lambda: MaxEnt(population_size=8, sigma=0.1),
        lambda: MaxVar(population_size=7, mirrored=False),
        lambda: GMM(base="maxvar", components=2, population_size=8),
    ],
)
def test_an_untampered_ask_tell_file_passes_every_check(tmp_path, strategy):
    fresh = AskTell(strategy(), init_params=np.zeros((2, 10)) if isinstance(strategy(), GMM) else np.zeros(10))
    fresh.save(tmp_path / "fresh.ckpt")
    assert AskTell.load(rewritten(tmp_path / "fresh.ckpt", lambda s, t: None)).generation == 0
    if not isinstance(strategy(), GMM):
        path = saved_mid_generation(tmp_path, strategy())
        resumed = AskTell.load(rewritten(path, lambda s, t: None))
        assert (
            resumed.generation == 2
            and len(resumed.history) == 2
            and len(resumed.samples) == 7 + isinstance(strategy(), MaxEnt)
        )


def test_a_file_describing_more_memory_than_the_machine_names_the_file_and_field(tmp_path, monkeypatch):
    path = rewritten(saved_mid_generation(tmp_path), at("noise", "size", value=10**10))
    monkeypatch.setattr(resources, "available_memory", lambda: 2**30)
    with pytest.raises(InsufficientMemoryError, match=rf"^{re.escape(str(path))}: .*'state.noise.size' 10000000000"):
        AskTell.load(path)


def test_what_scales_with_a_users_number_is_estimated_before_it_is_allocated(monkeypatch):
    monkeypatch.setattr(resources, "available_memory", lambda: 2**28)
    with pytest.raises(InsufficientMemoryError, match="noise table 20.0 GB.*lower noise_table_size"):
        AskTell(MaxEnt(population_size=8), init_params=np.zeros(10), noise_table_size=5 * 10**9)
    with pytest.raises(InsufficientMemoryError, match="lower population_size"):
        AskTell(MaxEnt(population_size=10**9), init_params=np.zeros(10))
    wide = AskTell(MaxVar(population_size=2_000), init_params=np.zeros(50_000))
    with pytest.raises(InsufficientMemoryError, match=r"dense parameters.*ask\(dense=False\)"):
        wide.ask()
    assert len(wide.ask(dense=False)) == 2_000
    es = AskTell(MaxEnt(population_size=8), init_params=np.zeros(3))
    es.ask()
    for bcs in (np.broadcast_to(np.float64(0.0), (8, 2_000_000)), [[0.0] * 2_000_000] * 8):
        with pytest.raises(InsufficientMemoryError, match="lower the BCs' width"):
            es.tell(bcs=bcs, fitness=np.zeros(8))
    assert es.generation == 0 and es.history == []


@pytest.mark.parametrize(
    "lengths",
    [np.full(8, 1e20), np.full(8, 2**62, dtype=np.int64), np.full(8, 2**60 // 4), np.full(8, -1), np.full(8, 2.5)],
)
def test_episode_lengths_are_bounded_before_they_are_cast(lengths):
    es = AskTell(MaxEnt(population_size=8), init_params=np.zeros(3))
    params = es.ask()
    with pytest.raises(ValueError, match="lengths"):
        es.tell(bcs=params, fitness=params[:, 0], lengths=lengths)
    assert es.tell(bcs=params, fitness=params[:, 0], lengths=np.full(8, 2**40))["env_steps"] == 8 * 2**40


def test_rebuilding_many_samples_is_estimated_first(monkeypatch):
    es = AskTell(MaxVar(population_size=4), init_params=np.zeros(1000))
    es.ask(dense=False)
    monkeypatch.setattr(resources, "available_memory", lambda: 2**20)
    assert es.parameters_of([0, 1]).shape == (2, 1000)
    with pytest.raises(InsufficientMemoryError, match="lower the number of indices"):
        es.parameters_of(np.zeros(10**5, dtype=np.int64))


TELLS = {
    "standard-fitness-only": (lambda: StandardES(population_size=6, sigma=0.1), "fitness"),
    "maxvar-bcs-only": (lambda: MaxVar(population_size=6, sigma=0.1), "bcs"),
    "maxent-bcs-only": (lambda: MaxEnt(population_size=6, sigma=0.1), "bcs"),
    "gmm-reads-its-base": (lambda: GMM(base="maxent", components=2, population_size=8, sigma=0.1), "bcs"),
}


def told(es, g):
    """This generation's results of ``es.ask()``'s parameters, from a fixed function of them."""
    params = es.ask()
    return {"bcs": params[:, :2] * (g + 1.0), "fitness": -(params**2).sum(axis=1)}


@pytest.mark.parametrize("case", TELLS)
def test_tell_takes_only_what_the_strategy_reads_and_the_run_is_the_same(case, tmp_path):
    strategy, reads = TELLS[case]
    components = strategy().components
    theta = np.linspace(-1.0, 1.0, 6 * components, dtype=np.float32).reshape(components, 6).squeeze()
    both, alone = AskTell(strategy(), init_params=theta, seed=2), AskTell(strategy(), init_params=theta, seed=2)
    assert alone.strategy.reads == (reads,)
    for g in range(3):
        results = told(both, g)
        assert np.array_equal(told(alone, g)[reads], results[reads])
        both.tell(**results)
        record = alone.tell(**{reads: results[reads]})
    assert all(torch.equal(v, alone.population.state_dict()[k]) for k, v in both.population.state_dict().items())
    unread = {"bcs": ("bc_mean", "bc_std", "bc_min", "bc_max"), "fitness": ("fitness_max", "fitness_mean")}
    assert not set(unread["fitness" if reads == "bcs" else "bcs"]) & set(record)
    assert set(unread[reads]) <= set(record)
    alone.save(tmp_path / "alone.evoes")
    again = AskTell.load(tmp_path / "alone.evoes")
    assert again.generation == 3 and again.bc_dim == (2 if reads == "bcs" else None)


@pytest.mark.parametrize(
    "strategy, given, missing",
    [
        (lambda: StandardES(population_size=6), "bcs", "fitness"),
        (lambda: MaxEnt(population_size=6), "fitness", "bcs"),
        (lambda: QualityEvolvability(population_size=6), "bcs", "fitness"),
    ],
)
def test_a_missing_result_the_strategy_reads_is_a_type_error_naming_it_and_the_strategy(strategy, given, missing):
    es = AskTell(strategy(), init_params=np.zeros(4, dtype=np.float32), seed=0)
    params = es.ask()
    with pytest.raises(TypeError, match=rf"missing {missing}=: {type(es.strategy).__name__} reads"):
        es.tell(**{given: params[:, :2] if given == "bcs" else params.sum(axis=1)})
    assert es.generation == 0 and es.samples is not None


def test_maximize_false_minimises_the_fitness_told():
    theta = np.full(4, 0.5, dtype=np.float32)
    minimising, negated = (
        AskTell(StandardES(population_size=6, sigma=0.1), init_params=theta, seed=1) for _ in range(2)
    )
    for _ in range(3):
        cost = (minimising.ask() ** 2).sum(axis=1)
        assert np.array_equal((negated.ask() ** 2).sum(axis=1), cost)
        record = minimising.tell(fitness=cost, maximize=False)
        negated.tell(fitness=-cost)
    assert torch.equal(minimising.mean, negated.mean)
    assert record["fitness_mean"] == pytest.approx(cost.mean())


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
    (
        {"bcs": [[0.0], [NAN], [0.0], [INF]], "fitness": np.zeros(4)},
        ValueError,
        ["bcs must be finite", "sample 1", "2 of 4"],
    ),
    ({"bcs": np.zeros((4, 1)), "fitness": [0.0, 0.0, 0.0, -INF]}, ValueError, ["fitness must be finite", "sample 3"]),
    ({"bcs": np.zeros((4, 1)), "fitness": torch.tensor([0.0, NAN, 0.0, 0.0])}, ValueError, ["fitness must be finite"]),
    ({"bcs": "0101", "fitness": np.zeros(4)}, TypeError, ["bcs must be an array of real numbers"]),
    ({"bcs": np.zeros((4, 1), dtype=bool), "fitness": np.zeros(4)}, TypeError, ["bcs", "bool values"]),
    ({"bcs": np.zeros((4, 1)), "fitness": [None] * 4}, TypeError, ["fitness must be an array of real numbers"]),
    (
        {"bcs": np.zeros((4, 1)), "fitness": np.zeros(4), "lengths": [1, 2, -1, 3]},
        ValueError,
        ["lengths", "non-negative"],
    ),
    (
        {"bcs": np.zeros((4, 1)), "fitness": np.zeros(4), "lengths": [1, 2, 1.5, 3]},
        ValueError,
        ["lengths", "whole numbers"],
    ),
    (
        {"bcs": np.zeros((4, 1)), "fitness": np.zeros(4), "lengths": [1, 2]},
        ValueError,
        ["lengths must have shape (4,)"],
    ),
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
    raises(
        RuntimeError,
        lambda: es.tell(bcs=np.zeros((4, 1)), fitness=np.zeros(4)),
        "no samples asked for",
        "call ask() first",
    )
    raises(RuntimeError, lambda: es.parameters_of(), "no samples asked for")
    es.ask()
    raises(RuntimeError, es.ask, "ask() was called twice without tell()", "generation 0")
    es.tell(bcs=np.zeros((4, 1)), fitness=np.zeros(4))
    raises(RuntimeError, lambda: es.tell(bcs=np.zeros((4, 1)), fitness=np.zeros(4)), "no samples asked for")
    es.ask()
    raises(
        ValueError,
        lambda: es.tell(bcs=np.zeros((4, 2)), fitness=np.zeros(4)),
        "bcs must have 1 values per sample",
        "got 2",
    )


@pytest.mark.parametrize(
    "make,error,words",
    [
        (
            lambda: AskTell(MaxVar(population_size=4), init_params=[[0.0, 1.0]] * 2),
            ValueError,
            ["init_params must have shape (P,)"],
        ),
        (
            lambda: AskTell(GMM(components=3, population_size=6), init_params=[0.0]),
            ValueError,
            ["(3, P), one mean per component"],
        ),
        (lambda: AskTell(MaxVar(population_size=4), init_params=[]), ValueError, ["init_params must have shape (P,)"]),
        (lambda: AskTell(MaxVar(population_size=4), init_params=[NAN]), ValueError, ["init_params must be finite"]),
        (lambda: AskTell(MaxVar(population_size=4), init_params="theta"), TypeError, ["init_params"]),
        (lambda: AskTell(MaxVar, init_params=[0.0]), TypeError, ["strategy must be a Strategy instance"]),
        (lambda: AskTell("maxvr", init_params=[0.0]), ValueError, ["maxvar"]),
        (lambda: AskTell(MaxVar(population_size=4), init_params=[0.0], seed=-1), ValueError, ["seed"]),
        (
            lambda: AskTell(MaxVar(population_size=4), init_params=[0.0], noise_table_size=0),
            ValueError,
            ["noise_table_size"],
        ),
        (lambda: asked().ask(dense="no"), TypeError, ["dense must be True or False"]),
        (lambda: asked().parameters_of(4), ValueError, ["index must be within the 4 samples"]),
        (lambda: asked().parameters_of(1.5), TypeError, ["index must be an integer"]),
        (lambda: asked().save(""), TypeError, ["path"]),
    ],
)
def test_ask_tell_arguments_refused(make, error, words):
    raises(error, make, *words)
