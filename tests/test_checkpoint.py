"""Checkpoints are data: resumes are bit-exact, nothing is unpickled, damage is refused by name."""

import json
import os
import pathlib
import pickle

import numpy as np
import pytest
import torch

from evoes import (
    GMM,
    CheckpointError,
    EvaluationError,
    GMMSplit,
    InsufficientMemoryError,
    MaxEnt,
    MaxVar,
    StandardES,
    Trainer,
)
from evoes import checkpoint, register_behavior, register_policy, register_strategy
from evoes.behaviors import BEHAVIORS
from evoes.policies import POLICIES, ConstantPolicy
from evoes.strategies import STRATEGIES
import portable
from helpers import QuadraticEnv, WritesAFile, forge
from refusals import NOT_BOOLS, raises, tiny

ENV = "evoes/InterferencePattern-v0"


def strip(history):
    return [{k: v for k, v in r.items() if k not in ("seconds", "stopped_by")} for r in history]


def small(cls=MaxVar, **kwargs):
    return cls(**{"population_size": 8, "sigma": 0.5, "lr": 0.05, **kwargs})


def trained(tmp_path, generations=2, **kwargs) -> tuple[Trainer, pathlib.Path]:
    trainer = Trainer(small(), ENV, init_params=[1.0], workers=0, obs_probability=1.0, **kwargs)
    trainer.fit(generations, progress=False)
    path = tmp_path / "run.ckpt"
    trainer.save(path)
    return trainer, path


def assert_same_state(a: Trainer, b: Trainer):
    sa, sb = a.state_dict(), b.state_dict()
    for key, value in sa["population"].items():
        assert torch.equal(value, sb["population"][key])
    for (ka, va), (kb, vb) in zip(sa["optimizer"]["state"].items(), sb["optimizer"]["state"].items()):
        assert ka == kb and va.keys() == vb.keys() and all(torch.equal(va[k], vb[k]) for k in va)
    assert sa["optimizer"]["param_groups"] == sb["optimizer"]["param_groups"]
    assert sa["rng"] == sb["rng"]
    assert all(np.array_equal(sa["obs_stats"][k], sb["obs_stats"][k]) for k in ("mean", "var"))
    assert sa["obs_stats"]["count"] == sb["obs_stats"]["count"]
    assert strip(sa["history"]) == strip(sb["history"])


def make_gmm_split(tmp_path):
    source = Trainer(small(MaxVar, sigma=0.3), ENV, init_params=[7.0], workers=0)
    source.fit(1, progress=False)
    return lambda: Trainer(
        small(GMMSplit, base="maxent", components=2, sigma=0.1), ENV, init_from=source, workers=0, obs_probability=1.0
    )


MAKERS = {
    "standard": lambda tmp: (
        lambda: Trainer(small(StandardES), ENV, init_params=[1.0], seed=1, workers=0, obs_probability=1.0)
    ),
    "maxvar": lambda tmp: (
        lambda: Trainer(small(MaxVar), ENV, init_params=[1.0], seed=1, workers=0, obs_probability=1.0)
    ),
    "maxent": lambda tmp: (
        lambda: Trainer(small(MaxEnt), ENV, init_params=[1.0], seed=1, workers=0, obs_probability=1.0)
    ),
    "gmm": lambda tmp: (
        lambda: Trainer(
            GMM(base="maxvar", components=3, population_size=12, sigma=0.05),
            QuadraticEnv(),
            policy="linear",
            workers=0,
            obs_probability=1.0,
        )
    ),
    "gmm-split": make_gmm_split,
}


@pytest.mark.parametrize("name", list(MAKERS))
def test_resume_is_bit_exact_for_every_strategy(tmp_path, name):
    make = MAKERS[name](tmp_path)
    straight = make()
    straight.fit(4, progress=False)
    first = make()
    first.fit(2, progress=False)
    path = tmp_path / "run.ckpt"
    first.save(path)
    env = QuadraticEnv() if name == "gmm" else None
    resumed = Trainer.load(path, env=env, workers=0)
    assert type(resumed.strategy) is type(straight.strategy) and repr(resumed.strategy) == repr(straight.strategy)
    resumed.fit(2, progress=False)
    assert_same_state(resumed, straight)
    assert resumed.generation == 4


def test_loading_unpickles_nothing(tmp_path, monkeypatch):
    _, path = trained(tmp_path)

    def refuse(*args, **kwargs):
        raise AssertionError("something was unpickled")

    import cloudpickle

    for module, name in ((pickle, "loads"), (pickle, "load"), (cloudpickle, "loads"), (torch, "load")):
        monkeypatch.setattr(module, name, refuse)
    trainer = Trainer.load(path, workers=0)
    assert trainer.generation == 2
    Trainer(small(StandardES), ENV, init_from=path, workers=0)


def test_crafted_pickles_are_refused_before_anything_runs(tmp_path):
    target = tmp_path / "pwned.txt"
    legacy = tmp_path / "legacy.pt"
    torch.save({"format": 1, "strategy": WritesAFile(target)}, legacy)
    raw = tmp_path / "raw.pkl"
    raw.write_bytes(pickle.dumps({"strategy": WritesAFile(target)}, protocol=4))
    for path in (legacy, raw):
        with pytest.raises(
            CheckpointError, match=f"{path}: a checkpoint of evoes' earlier pickled format.*allow_pickle=True"
        ):
            Trainer.load(path)
        with pytest.raises(CheckpointError, match="pickled format"):
            Trainer(small(StandardES), ENV, init_from=path, workers=0)

    trainer = Trainer(small(), ENV, behavior=WritesAFile(target), init_params=[1.0], workers=0)
    trainer.fit(1, progress=False)
    opted_in = tmp_path / "opted-in.ckpt"
    trainer.save(opted_in, allow_pickle=True)
    with pytest.raises(CheckpointError, match=r"pickled objects \(behaviour\).*allow_pickle=True"):
        Trainer.load(opted_in)
    with pytest.raises(CheckpointError, match="init_from=Trainer.load"):
        Trainer(small(StandardES), ENV, init_from=opted_in, workers=0)
    assert not target.exists()
    with pytest.raises(Exception):
        Trainer.load(opted_in, allow_pickle=True)  # the payload runs, as it would for any pickle
    assert target.read_text() == "pwned"


def test_old_format_converts_when_trusted(tmp_path):
    import cloudpickle

    trainer, _ = trained(tmp_path)
    state = trainer.state_dict()
    old = {
        "format": 1,
        "strategy": cloudpickle.dumps(trainer.strategy),
        "policy": cloudpickle.dumps(trainer.policy),
        "behavior": trainer.behavior,
        "env_id": ENV,
        "env_kwargs": {},
        "seed": 0,
        "horizon": 1,
        "block_size": 8,
        "noise": state["noise"],
        "obs_settings": state["observation"],
        "population": state["population"],
        "optimizer": state["optimizer"],
        "rng": state["rng"],
        "obs_stats": state["obs_stats"],
        "history": state["history"],
        "generation": 2,
        "bc_dim": 1,
    }
    torch.save(old, tmp_path / "old.pt")
    converted = Trainer.load(tmp_path / "old.pt", allow_pickle=True, workers=0)
    converted.save(tmp_path / "new.ckpt")
    assert_same_state(Trainer.load(tmp_path / "new.ckpt", workers=0), trainer)


def test_every_flipped_bit_and_zeroed_block_is_refused(tmp_path):
    _, path = trained(tmp_path)
    blob = path.read_bytes()
    rng = np.random.default_rng(0)
    damaged = tmp_path / "damaged.ckpt"
    positions = rng.integers(0, len(blob), 300)
    for position, bit in zip(positions, rng.integers(0, 8, len(positions))):
        changed = bytearray(blob)
        changed[position] ^= 1 << bit
        damaged.write_bytes(bytes(changed))
        with pytest.raises(CheckpointError, match=str(damaged)):
            Trainer.load(damaged, workers=0)
    for start in rng.integers(0, len(blob) - 64, 30):
        changed = bytearray(blob)
        if changed[start : start + 64] == bytes(64):
            continue
        changed[start : start + 64] = bytes(64)
        damaged.write_bytes(bytes(changed))
        with pytest.raises(CheckpointError, match=str(damaged)):
            Trainer.load(damaged, workers=0)


def test_files_that_are_not_checkpoints_get_one_clear_error(tmp_path):
    _, path = trained(tmp_path)
    blob = path.read_bytes()
    cases = {
        "empty": (b"", "the file is empty"),
        "text": (b"hello, this is not a checkpoint\n" * 4, "not an evoes checkpoint"),
        "json": (json.dumps({"format": "evoes-checkpoint"}).encode(), "not an evoes checkpoint"),
    }
    for cut in (7, 8, 100, len(blob) // 2, len(blob) - 1):
        cases[f"truncated-{cut}"] = (blob[:cut], "")
    from safetensors.torch import save as save_tensors

    cases["safetensors"] = (save_tensors({"x": torch.zeros(3)}), "without evoes metadata")
    for name, (content, message) in cases.items():
        bad = tmp_path / f"{name}.ckpt"
        bad.write_bytes(content)
        with pytest.raises(CheckpointError, match=f"{bad}: .*{message}"):
            Trainer.load(bad)
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        Trainer.load(tmp_path / "missing.ckpt")
    with pytest.raises(CheckpointError, match="a directory"):
        Trainer.load(tmp_path)


def test_missing_fields_and_wrong_sizes_are_named(tmp_path):
    trainer, _ = trained(tmp_path)
    for field in ("seed", "history", "state"):
        description, tensors = checkpoint.encode(trainer.state_dict())
        del description[field]
        checkpoint.write(tmp_path / "missing.ckpt", description, tensors)
        with pytest.raises(CheckpointError, match=f"missing.ckpt: the field '{field}' is missing"):
            Trainer.load(tmp_path / "missing.ckpt")
    description, tensors = checkpoint.encode(trainer.state_dict())
    description["seed"] = "zero"
    checkpoint.write(tmp_path / "typed.ckpt", description, tensors)
    with pytest.raises(CheckpointError, match="typed.ckpt: the field 'seed' has the wrong type"):
        Trainer.load(tmp_path / "typed.ckpt")

    state = trainer.state_dict()
    state["population"] = {"mean": torch.zeros(3)}
    checkpoint.save(state, tmp_path / "wide.ckpt")
    with pytest.raises(
        CheckpointError, match=r"wide.ckpt: .*population mean has shape \(3,\), the policy's 1 parameters need \(1,\)"
    ):
        Trainer.load(tmp_path / "wide.ckpt")
    with pytest.raises(ValueError, match=r"init_from \S+wide.ckpt has 3 parameters but the policy has 1"):
        Trainer(small(StandardES), ENV, init_from=tmp_path / "wide.ckpt", workers=0)


class Archive(StandardES):
    """Standard ES that keeps every generation's mean BC: a strategy with state."""

    def __init__(self, *, keep: int = 100, **kwargs):
        super().__init__(**kwargs)
        self.keep = keep
        self.archive = torch.zeros(0, 1, dtype=torch.float64)

    def update(self, outcome):
        self.archive = torch.cat([self.archive, outcome.bc.mean(0, keepdim=True)])[-self.keep :]

    def state_dict(self):
        return {"archive": self.archive.clone()}

    def load_state_dict(self, state):
        self.archive = state["archive"].clone()


class Doubling(ConstantPolicy):
    def __init__(self, observation_space, action_space, scale: float = 2.0):
        super().__init__(observation_space, action_space)
        self.scale = scale

    def forward(self, params):
        return lambda obs: self.scale * params


def test_custom_strategy_policy_and_behaviour_are_saved_by_name(tmp_path):
    def doubled(episode):
        return 2 * np.asarray(episode.observation, dtype=float)

    make = lambda: Trainer(
        Archive(keep=3, population_size=8, sigma=0.5, fitness=doubled),
        ENV,
        init_params=[1.0],  # noqa: E731
        policy=Doubling,
        behavior=doubled,
        workers=0,
    )
    trainer = make()
    trainer.fit(2, progress=False)
    with pytest.raises(
        ValueError, match=r"strategy Archive is not registered: call evoes.register_strategy\('my-name', Archive\)"
    ):
        trainer.save(tmp_path / "a.ckpt")
    with pytest.raises(ValueError, match="strategy Archive is not registered"):
        make().fit(1, progress=False, checkpoint_path=tmp_path / "a.ckpt")  # refused before the first generation
    register_strategy("test-archive", Archive)
    with pytest.raises(
        ValueError,
        match=r"strategy.hyperparameters.fitness: the callable 'doubled' is not registered: call evoes.register_behavior",
    ):
        trainer.save(tmp_path / "a.ckpt")
    register_behavior("test-doubled", doubled)
    with pytest.raises(ValueError, match=r"policy Doubling is not registered: call evoes.register_policy"):
        trainer.save(tmp_path / "a.ckpt")
    register_policy("test-doubling", Doubling)
    try:
        straight = make()
        straight.fit(4, progress=False)
        trainer.save(tmp_path / "a.ckpt")
        description, _ = checkpoint.read(tmp_path / "a.ckpt")
        assert description["strategy"]["name"] == "test-archive" and description["policy"]["name"] == "test-doubling"
        assert description["behavior"] == {"name": "test-doubled"} == description["fitness"]
        assert description["strategy"]["hyperparameters"]["fitness"] == {"__behavior__": "test-doubled"}
        resumed = Trainer.load(tmp_path / "a.ckpt", workers=0)
        assert torch.equal(resumed.strategy.archive, trainer.strategy.archive) and resumed.policy.scale == 2.0
        resumed.fit(2, progress=False)
        assert_same_state(resumed, straight)
        assert torch.equal(resumed.strategy.archive, straight.strategy.archive) and len(resumed.strategy.archive) == 3
    finally:
        STRATEGIES._items.pop("test-archive")
        POLICIES._items.pop("test-doubling")
        BEHAVIORS._items.pop("test-doubled")


def test_allow_pickle_round_trip_must_be_repeated_at_load(tmp_path):
    trainer = Trainer(
        small(),
        ENV,
        behavior=lambda episode: np.asarray(episode.observation, dtype=float) + 1,
        init_params=[1.0],
        workers=0,
    )
    trainer.fit(1, progress=False)
    path = tmp_path / "pickled.ckpt"
    with pytest.raises(ValueError, match="behaviour '<lambda>' is not registered.*or save with allow_pickle=True"):
        trainer.save(path)
    trainer.save(path, allow_pickle=True)
    with pytest.raises(CheckpointError, match="pickled objects"):
        Trainer.load(path)
    resumed = Trainer.load(path, allow_pickle=True, workers=0)
    trainer.fit(1, progress=False)
    resumed.fit(1, progress=False)
    assert_same_state(resumed, trainer)


def test_saving_cleans_up_follows_the_umask_and_checks_the_path(tmp_path):
    trainer, path = trained(tmp_path)
    leftover = tmp_path / f".{path.name}.0badf00d{checkpoint.TEMP_SUFFIX}"
    leftover.write_bytes(b"half a checkpoint")
    other = tmp_path / ".other.ckpt.0badf00d.evoes-tmp"
    other.write_bytes(b"another file's")
    old = os.umask(0o027)
    try:
        trainer.save(path)
        assert (path.stat().st_mode & 0o777) == 0o640
        os.umask(0o002)
        trainer.save(path)
        assert (path.stat().st_mode & 0o777) == 0o664
    finally:
        os.umask(old)
    assert not leftover.exists() and other.exists()

    (tmp_path / "a-file").write_text("")
    for bad, message in ((tmp_path, "is a directory"), (tmp_path / "a-file" / "ck.ckpt", "which is a file")):
        fresh = Trainer(small(), ENV, init_params=[1.0], workers=0)
        with pytest.raises(ValueError, match=message):
            fresh.fit(2, progress=False, checkpoint_path=bad)
        assert fresh.generation == 0


class Reckless(StandardES):
    """Standard ES with a loss scaled so that a large SGD step overflows float32."""

    def loss(self, outcome, log_prob):
        return 1e10 * super().loss(outcome, log_prob)


def test_a_non_finite_update_raises_and_is_never_saved(tmp_path):
    trainer = Trainer(small(Reckless, optimizer="sgd", lr=1e-3), ENV, init_params=[1.0], workers=0)
    path = tmp_path / "good.ckpt"
    trainer.fit(2, progress=False, checkpoint_path=path, allow_pickle=True)
    before = path.read_bytes()
    trainer.optimizer.param_groups[0]["lr"] = 3e38
    with pytest.raises(
        EvaluationError, match="generation 2: the update made the population mean non-finite under standard"
    ) as info:
        trainer.fit(2, progress=False, checkpoint_path=path, allow_pickle=True)
    assert info.value.generation == 2
    assert torch.isfinite(trainer.population.mean).all()  # the failed generation was undone
    with torch.no_grad():
        trainer.population.mean.fill_(float("nan"))
    with pytest.raises(ValueError, match="refusing to save.*not finite"):
        trainer.save(path, allow_pickle=True)
    assert path.read_bytes() == before
    assert Trainer.load(path, allow_pickle=True).generation == 2


class Overflowing(StandardES):
    """A loss that is finite in float64 but whose gradient overflows the float32 mean."""

    def loss(self, outcome, log_prob):
        return 1e300 * super().loss(outcome, log_prob)


def test_a_non_finite_gradient_raises_before_the_step():
    trainer = Trainer(small(Overflowing), ENV, init_params=[1.0], workers=0)
    with pytest.raises(EvaluationError, match="generation 0: the gradient is non-finite under standard"):
        trainer.fit(1, progress=False)
    assert trainer.population.mean.tolist() == [1.0]


FIXTURE = pathlib.Path(__file__).parent / "data" / "main-v2.ckpt"


def fixture_run() -> Trainer:
    """The run that wrote ``tests/data/main-v2.ckpt`` (2 generations, checkpoint format 2)."""
    from functools import partial

    from evoes.policies import MLPPolicy

    return Trainer(
        MaxVar(population_size=8, sigma=0.1, lr=0.05),
        "CartPole-v1",
        policy=partial(MLPPolicy, hidden=(8,)),
        workers=0,
        horizon=20,
        seed=3,
        obs_probability=0.5,
        noise_table_size=4096,
    )


# -- tampered files: a recomputed checksum does not make a description trusted -----------------------
def rechecksummed(tmp_path, edit, name="tampered.ckpt") -> pathlib.Path:
    """The fixture with ``edit(description, tensors)`` applied and its checksum recomputed, as a
    forger would write it."""
    description, tensors = checkpoint.read(FIXTURE)
    edit(description, tensors)
    path = tmp_path / name
    checkpoint.write(path, description, tensors)
    return path


def forged(tmp_path, text: str, tensors: dict, name="forged.ckpt") -> pathlib.Path:
    return forge(tmp_path / name, text, tensors)


def setter(*keys, value):
    def edit(description, tensors):
        node = description
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = value

    return edit


def tensor(name, make):
    def edit(description, tensors):
        tensors[name] = make(tensors[name])

    return edit


GROUP = ("state", "optimizer", "param_groups", 0)
ADAM = "optimizer.state[0]"
TAMPERED = {
    "lr negative": (setter(*GROUP, "lr", value=-10.0), "state.optimizer.param_groups[0].lr"),
    "maximize": (setter(*GROUP, "maximize", value=True), "state.optimizer.param_groups[0].maximize"),
    "weight decay": (setter(*GROUP, "weight_decay", value=1e6), "state.optimizer.param_groups[0].weight_decay"),
    "betas": (setter(*GROUP, "betas", value={"__tuple__": [0.0, 0.5]}), "state.optimizer.param_groups[0].betas"),
    "param indices": (setter(*GROUP, "params", value=[1]), "state.optimizer.param_groups[0].params"),
    "extra group": (
        lambda d, t: d["state"]["optimizer"]["param_groups"].append({"params": [1]}),
        "state.optimizer.param_groups",
    ),
    "exp_avg shape": (tensor(f"{ADAM}.exp_avg", lambda x: torch.zeros(3)), "state.optimizer.state[0].exp_avg"),
    "exp_avg NaN": (
        tensor(f"{ADAM}.exp_avg", lambda x: torch.full_like(x, float("nan"))),
        "state.optimizer.state[0].exp_avg",
    ),
    "exp_avg dtype": (tensor(f"{ADAM}.exp_avg", lambda x: x.double()), "state.optimizer.state[0].exp_avg"),
    "exp_avg_sq negative": (tensor(f"{ADAM}.exp_avg_sq", lambda x: -1 - x), "state.optimizer.state[0].exp_avg_sq"),
    "step negative": (tensor(f"{ADAM}.step", lambda x: torch.tensor(-1.0)), "state.optimizer.state[0].step"),
    "step not the generation": (tensor(f"{ADAM}.step", lambda x: x + 5), "state.optimizer.state[0].step"),
    "step infinite": (tensor(f"{ADAM}.step", lambda x: torch.tensor(float("inf"))), "state.optimizer.state[0].step"),
    "optimizer entry missing": (
        lambda d, t: d["state"]["optimizer"]["state"]["__items__"][0][1].pop("exp_avg_sq"),
        "state.optimizer.state[0]",
    ),
    "optimizer state emptied": (setter("state", "optimizer", "state", value={}), "state.optimizer.state"),
    "generation negative": (setter("generation", value=-1), "generation"),
    "generation beyond history": (setter("generation", value=7), "history"),
    "history of numbers": (setter("history", value=[1, 2]), "history[0]"),
    "spent generations negative": (setter("budget", "spent_generations", value=-1), "budget.spent_generations"),
    "spent beyond the run": (setter("budget", "spent_generations", value=9), "budget.spent_generations"),
    "budget of zero generations": (setter("budget", "generations", value=0), "budget.generations"),
    "spent seconds NaN": (setter("budget", "spent_seconds", value=float("nan")), "budget.spent_seconds"),
    "spent env steps fractional": (setter("budget", "spent_env_steps", value=2.5), "budget.spent_env_steps"),
    "budget stopped by nonsense": (setter("budget", "stopped_by", value="gremlins"), "budget.stopped_by"),
    "budget field unknown": (setter("budget", "bonus", value=1), "budget"),
    "seed negative": (setter("seed", value=-1), "seed"),
    "horizon zero": (setter("horizon", value=0), "horizon"),
    "block size zero": (setter("block_size", value=0), "block_size"),
    "noise size zero": (setter("noise", "size", value=0), "noise.size"),
    "noise smaller than the policy": (setter("noise", "size", value=10), "state.population.mean"),
    "noise seed negative": (setter("noise", "seed", value=-5), "noise.seed"),
    "noise seed text": (setter("noise", "seed", value="1"), "noise.seed"),
    "observation probability": (setter("observation", "probability", value=2.0), "observation.probability"),
    "observation clip": (setter("observation", "clip", value=-1.0), "observation.clip"),
    "population sigma infinite": (setter("population_sigma", value=float("inf")), "population_sigma"),
    "bc dim zero": (setter("bc_dim", value=0), "bc_dim"),
    "bc dim not the records'": (lambda d, t: d.update(bc_dim=d["bc_dim"] + 3), "bc_dim"),
    "bc dim null after generations": (setter("bc_dim", value=None), "bc_dim"),
    "history record renumbered": (lambda d, t: d["history"][-1].update(generation=-3), "history[1].generation"),
    "obs count zero": (setter("state", "obs_stats", "count", value=0.0), "state.obs_stats.count"),
    "obs var negative": (tensor("obs_stats.var", lambda x: -x), "state.obs_stats.var"),
    "obs mean NaN": (tensor("obs_stats.mean", lambda x: torch.full_like(x, float("nan"))), "state.obs_stats.mean"),
    "obs var shape": (tensor("obs_stats.var", lambda x: torch.ones(2, dtype=torch.float64)), "state.obs_stats.var"),
    "rng generator": (setter("state", "rng", "bit_generator", value="MT19937"), "state.rng.bit_generator"),
    "rng state too large": (setter("state", "rng", "state", "inc", value=2**130), "state.rng.state.inc"),
    "rng has_uint32": (setter("state", "rng", "has_uint32", value=7), "state.rng.has_uint32"),
    "rng form": (setter("state", "rng", value={"seed": 1}), "state.rng"),
    "population NaN": (tensor("population.mean", lambda x: torch.full_like(x, float("nan"))), "state.population.mean"),
    "population dtype": (tensor("population.mean", lambda x: x.double()), "state.population.mean"),
    "strategy population zero": (setter("strategy", "hyperparameters", "population_size", value=0), "strategy"),
    "strategy unknown": (setter("strategy", "name", value="nonsense"), "strategy"),
    "policy hidden huge": (setter("policy", "arguments", "hidden", value={"__tuple__": [10**9]}), "policy"),
    "policy argument unknown": (setter("policy", "arguments", "depth", value=3), "policy"),
    "behaviour not a name": (setter("behavior", value={"name": 5}), "behavior"),
    "env id not a string": (setter("env", "id", value=3), "env.id"),
}


@pytest.mark.parametrize("case", list(TAMPERED))
def test_a_tampered_rechecksummed_field_is_refused_naming_the_file_once_and_the_field(tmp_path, case):
    edit, field = TAMPERED[case]
    path = rechecksummed(tmp_path, edit)
    with pytest.raises(CheckpointError) as error:
        Trainer.load(path, workers=0)
    message = str(error.value)
    assert message.startswith(f"{path}: ") and message.count(str(path)) == 1, message
    assert f"the field {field!r}" in message or f"the fields {field!r}" in message, message


def test_the_fixture_itself_passes_every_check(tmp_path):
    path = rechecksummed(tmp_path, lambda d, t: None)
    assert Trainer.load(path, workers=0).generation == 2


def test_the_optimizer_settings_come_from_the_strategy():
    trainer = Trainer.load(FIXTURE, workers=0)
    description, _ = checkpoint.encode(trainer.state_dict())
    assert description["state"]["optimizer"]["param_groups"] == [{"params": [0]}]  # only what cannot be derived
    state = trainer.state_dict()
    state["optimizer"]["param_groups"][0].update(lr=-10.0, maximize=True)
    trainer.load_state_dict(state)
    group = trainer.optimizer.param_groups[0]
    assert group["lr"] == trainer.strategy.lr == 0.05 and group["maximize"] is False


def test_nesting_bombs_are_refused_before_any_recursion(tmp_path):
    _, tensors = checkpoint.read(FIXTURE)
    deep = "[" * 100_000 + "]" * 100_000
    with pytest.raises(CheckpointError, match="description nests arrays or objects more than 64 deep"):
        Trainer.load(forged(tmp_path, deep, tensors))
    description, _ = checkpoint.read(FIXTURE)
    text = json.dumps(description).replace('"history": [', '"history": [{"x": ' + "[" * 400 + "]" * 400 + "}, ", 1)
    with pytest.raises(CheckpointError, match="more than 64 deep"):
        Trainer.load(forged(tmp_path, text, tensors))
    header = b'{"__metadata__": {"format": "evoes-checkpoint"}, "x": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    bomb = tmp_path / "header.ckpt"
    bomb.write_bytes(len(header).to_bytes(8, "little") + header)
    with pytest.raises(CheckpointError, match=f"{bomb}: .*header nests arrays or objects more than 64 deep"):
        Trainer.load(bomb)


def test_a_description_too_deep_to_read_back_is_never_written(tmp_path):
    trainer = Trainer.load(FIXTURE, workers=0)
    for depth in (70, 5000):
        nested = []
        for _ in range(depth):
            nested = [nested]
        trainer.history[0]["deep"] = nested
        with pytest.raises(ValueError, match="more than 64 levels deep"):
            trainer.save(tmp_path / "deep.ckpt")
    assert not (tmp_path / "deep.ckpt").exists()


def test_a_header_over_the_limit_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(checkpoint.container, "HEADER_LIMIT", 1000)
    with pytest.raises(CheckpointError, match=f"{FIXTURE}: .*header is \\d+ bytes, more than the 1000"):
        Trainer.load(FIXTURE)


def fixture_mixture_run() -> Trainer:
    """The run that wrote ``tests/data/main-issue18-mixture.evoes`` (2 generations, written by the
    checkpoint writer before the current container): a mirrored MaxEnt mixture with observation statistics."""
    from functools import partial

    from evoes.policies import MLPPolicy

    return Trainer(
        GMM(base="maxent", components=2, population_size=8, sigma=0.1, lr=0.05),
        "Pendulum-v1",
        policy=partial(MLPPolicy, hidden=(8,)),
        workers=0,
        horizon=15,
        seed=5,
        obs_probability=0.5,
        noise_table_size=4096,
    )


def fixture_locomotion_run() -> Trainer:
    """The run that wrote ``tests/data/main-issue18-locomotion.evoes``: MaxEnt on HalfCheetah's
    MuJoCo batch engine."""
    from functools import partial

    from evoes.policies import MLPPolicy

    return Trainer(
        MaxEnt(population_size=8, sigma=0.05, lr=0.02),
        "evoes/HalfCheetah-v5",
        policy=partial(MLPPolicy, hidden=(16,)),
        workers=0,
        horizon=12,
        seed=2,
        engine="mujoco",
        obs_probability=0.5,
        noise_table_size=1 << 14,
    )


FIXTURES = {
    "v2": (FIXTURE, fixture_run),
    "mixture": (FIXTURE.parent / "main-issue18-mixture.evoes", fixture_mixture_run),
    "locomotion": (FIXTURE.parent / "main-issue18-locomotion.evoes", fixture_locomotion_run),
}


# -- fixtures written on another processor: settings exactly, numbers within the tolerance --------------
@pytest.mark.parametrize("name", list(FIXTURES))
def test_a_fixture_written_elsewhere_restores_every_setting_and_its_numbers(name):
    path, make = FIXTURES[name]
    here = make()
    here.fit(2, progress=False)
    loaded = Trainer.load(path, workers=0)
    assert loaded.generation == 2
    portable.assert_same_settings(loaded, here)
    portable.assert_states_close(loaded, here)


@pytest.mark.parametrize("name", list(FIXTURES))
def test_a_fixture_resumed_takes_its_recorded_next_step(name):
    path, make = FIXTURES[name]
    resumed = Trainer.load(path, workers=0)
    resumed.fit(1, progress=False)
    reference = portable.recorded(path)
    assert resumed.generation == reference["generation"] == 3
    torch.testing.assert_close(
        torch.tensor(portable.mean_of(resumed)), torch.tensor(reference["mean"]), rtol=portable.RTOL, atol=portable.ATOL
    )
    if portable.same_platform(reference):
        assert portable.mean_of(resumed) == reference["mean"]
    straight = make()
    straight.fit(3, progress=False)
    portable.assert_states_close(resumed, straight)


@pytest.mark.parametrize("name", list(FIXTURES))
def test_a_fixture_resumed_here_goes_on_bit_exact_through_a_save(name, tmp_path):
    path, _ = FIXTURES[name]
    straight = Trainer.load(path, workers=0)
    straight.fit(2, progress=False)
    first = Trainer.load(path, workers=0)
    first.fit(1, progress=False)
    first.save(tmp_path / "again.evoes")
    resumed = Trainer.load(tmp_path / "again.evoes", workers=0)
    resumed.fit(1, progress=False)
    assert_same_state(resumed, straight)
    assert resumed.generation == 4


def test_the_tolerance_still_catches_a_changed_update():
    """A learning rate 0.2 % off moves the mean far beyond the cross-processor tolerance."""
    from functools import partial

    from evoes.policies import MLPPolicy

    path, _ = FIXTURES["v2"]
    resumed = Trainer.load(path, workers=0)
    resumed.fit(1, progress=False)
    changed = Trainer(
        MaxVar(population_size=8, sigma=0.1, lr=0.0501),
        "CartPole-v1",
        policy=partial(MLPPolicy, hidden=(8,)),
        workers=0,
        horizon=20,
        seed=3,
        obs_probability=0.5,
        noise_table_size=4096,
    )
    changed.fit(3, progress=False)
    with pytest.raises(AssertionError, match="population"):
        portable.assert_states_close(resumed, changed)


@pytest.mark.parametrize(
    "change",
    [{"horizon": 21}, {"obs_probability": 0.25}, {"noise_table_size": 8192}, {"seed": 4}],
    ids=lambda change: next(iter(change)),
)
def test_the_settings_check_still_catches_a_changed_field(change):
    from functools import partial

    from evoes.policies import MLPPolicy

    loaded = Trainer.load(FIXTURES["v2"][0], workers=0)
    settings = {"workers": 0, "horizon": 20, "seed": 3, "obs_probability": 0.5, "noise_table_size": 4096, **change}
    changed = Trainer(
        MaxVar(population_size=8, sigma=0.1, lr=0.05), "CartPole-v1", policy=partial(MLPPolicy, hidden=(8,)), **settings
    )
    changed.fit(2, progress=False)
    with pytest.raises(AssertionError):
        portable.assert_same_settings(loaded, changed)


# -- values a checkpoint hands to the env, and sizes it asks for -----------------------------------------
@pytest.fixture(scope="module")
def cheetah(tmp_path_factory) -> pathlib.Path:
    """A generation of HalfCheetah with a linear policy, saved."""
    path = tmp_path_factory.mktemp("cheetah") / "cheetah.ckpt"
    trainer = Trainer(
        MaxVar(population_size=4, sigma=0.05), "evoes/HalfCheetah-v5", policy="linear", workers=0, horizon=2
    )
    trainer.fit(1, progress=False)
    trainer.save(path)
    return path


def with_env_kwargs(source, tmp_path, **kwargs) -> pathlib.Path:
    description, tensors = checkpoint.read(source)
    description["env"]["kwargs"].update(kwargs)
    path = tmp_path / "kwargs.ckpt"
    checkpoint.write(path, description, tensors)
    return path


@pytest.mark.parametrize(
    "value", ["/nonexistent/model.xml", "/etc/hostname", "../../model.xml", "~/model.xml", "./half_cheetah.xml"]
)
def test_an_env_file_outside_the_envs_package_is_refused_unless_passed(cheetah, tmp_path, value):
    path = with_env_kwargs(cheetah, tmp_path, xml_file=value)
    with pytest.raises(CheckpointError) as error:
        Trainer.load(path, workers=0)
    message = str(error.value)
    assert message.startswith(f"{path}: the field 'env.kwargs.xml_file' names the path") and "env_kwargs=" in message
    with pytest.raises(CheckpointError, match="cannot build the trainer it describes"):  # passed: the user's, tried
        Trainer.load(path, workers=0, env_kwargs={"xml_file": value})


def test_an_env_file_of_the_envs_own_assets_is_kept(cheetah, tmp_path):
    import gymnasium.envs.mujoco as assets

    for value in ("half_cheetah.xml", os.path.join(os.path.dirname(assets.__file__), "assets", "half_cheetah.xml")):
        assert (
            Trainer.load(with_env_kwargs(cheetah, tmp_path, xml_file=value), workers=0).env_kwargs["xml_file"] == value
        )


@pytest.mark.parametrize(
    "kwargs", [{"ctrl_cost_weight": "a"}, {"forward_reward_weight": [1, 2]}, {"no_such_argument": 1}]
)
def test_an_env_kwarg_the_env_refuses_is_named_with_the_file(cheetah, tmp_path, kwargs):
    path = with_env_kwargs(cheetah, tmp_path, **kwargs)
    with pytest.raises(CheckpointError) as error:
        Trainer.load(path, workers=0)
    assert str(error.value).startswith(f"{path}: cannot build the trainer it describes") and "'env.kwargs'" in str(
        error.value
    )


@pytest.mark.parametrize(
    "edit, field",
    [
        (setter("block_size", value=10**9), "'block_size' 1,000,000,000"),
        (setter("noise", "size", value=10**10), "'noise.size' 10,000,000,000"),
    ],
)
def test_a_run_too_large_for_the_machine_names_the_file_and_field(tmp_path, monkeypatch, edit, field):
    from evoes.run import resources

    monkeypatch.setattr(resources, "available_memory", lambda: 2**30)
    path = rechecksummed(tmp_path, edit)
    with pytest.raises(InsufficientMemoryError) as error:
        Trainer.load(path, workers=0)
    assert str(error.value).startswith(f"{path}: the run it describes does not fit") and field in str(error.value)


@pytest.fixture(scope="module")
def pickled(tmp_path_factory):
    """A checkpoint holding a pickle whose loading would write ``target``."""
    tmp = tmp_path_factory.mktemp("pickled")
    trainer = Trainer(tiny(), ENV, behavior=WritesAFile(tmp / "pwned.txt"), init_params=[1.0], workers=0)
    path = tmp / "pickled.ckpt"
    trainer.save(path, allow_pickle=True)
    return path, tmp / "pwned.txt"


@pytest.mark.parametrize("value", NOT_BOOLS, ids=repr)
def test_allow_pickle_that_is_not_a_bool_never_unpickles(pickled, value):
    path, target = pickled
    raises(TypeError, lambda: Trainer.load(path, allow_pickle=value), "allow_pickle must be True or False", repr(value))
    raises(TypeError, lambda: checkpoint.load(path, allow_pickle=value), "allow_pickle must be True or False")
    assert not target.exists()


@pytest.mark.parametrize(
    "bad,words",
    [
        ("/proc/evoes-run.ckpt", ["cannot be written", "no file can be created in /proc"]),
        ("/proc/self/evoes/run.ckpt", ["cannot be written"]),
        ("/sys/evoes-run.ckpt", ["cannot be written", "/sys"]),
        ("/dev/null/run.ckpt", ["lies under /dev/null, which is a file"]),
    ],
)
def test_a_checkpoint_path_where_no_file_can_be_created_fails_before_the_first_generation(bad, words):
    trainer = Trainer(tiny(), ENV, init_params=[1.0], workers=0)
    raises(ValueError, lambda: trainer.fit(1, progress=False, checkpoint_path=bad), "checkpoint_path", *words)
    assert trainer.generation == 0 and trainer._backend is None


# -- one serialisation per save ----------------------------------------------------------------------
def same_file(a, b) -> bool:
    """Whether two containers are byte for byte equal once their metadata keys are in one order:
    the same length, header (as JSON) and data region."""
    import struct

    x, y = pathlib.Path(a).read_bytes(), pathlib.Path(b).read_bytes()
    (n,), (m,) = struct.unpack("<Q", x[:8]), struct.unpack("<Q", y[:8])
    return (
        len(x) == len(y)
        and n == m
        and json.loads(x[8 : 8 + n]) == json.loads(y[8 : 8 + m])
        and x[8 + n :] == y[8 + m :]
    )


def test_a_save_serialises_once_and_writes_the_bytes_of_the_two_pass_container(tmp_path, monkeypatch):
    """``_pack`` checksums the tensors' own bytes in the file's order, so safetensors serialises a
    save once; the file is the one that serialising twice (``helpers.forge``, which reads the
    table and data back from a first serialisation) gives, for every dtype the container places
    itself and for one it leaves to safetensors: the same header and data, byte for byte but for
    the order of the metadata's three keys, which safetensors draws per call (a Rust ``HashMap``)."""
    from evoes.checkpoint import container

    trainer = MAKERS["gmm"](tmp_path)()
    trainer.fit(1, progress=False)
    description, tensors = checkpoint.encode(trainer.state_dict())
    tensors = {
        **tensors,
        **{
            f"extra/{d}": torch.arange(3).to(d)
            for d in (torch.bool, torch.int8, torch.float16, torch.bfloat16, torch.int32, torch.uint8)
        },
        "extra/empty": torch.zeros(0),
        "extra/scalar": torch.tensor(2.5, dtype=torch.float64),
    }
    calls = []
    real = container.save_tensors
    monkeypatch.setattr(container, "save_tensors", lambda *a, **k: calls.append(1) or real(*a, **k))
    checkpoint.write(tmp_path / "a.ckpt", description, tensors)
    checkpoint.write(tmp_path / "b.ckpt", description, tensors)
    assert len(calls) == 2  # one per save
    reference = forge(tmp_path / "two-pass.ckpt", json.dumps(description), tensors)
    assert same_file(tmp_path / "a.ckpt", tmp_path / "b.ckpt") and same_file(tmp_path / "a.ckpt", reference)
    read_description, read_tensors = checkpoint.read_container(tmp_path / "a.ckpt")
    assert read_description == description and read_tensors.keys() == tensors.keys()
    assert all(torch.equal(read_tensors[k], t) and read_tensors[k].dtype == t.dtype for k, t in tensors.items())
    calls.clear()
    odd = {
        **tensors,
        "extra/complex": torch.ones(2, dtype=torch.complex64),
    }  # placed by safetensors itself: serialised twice
    checkpoint.write(tmp_path / "c.ckpt", description, odd)
    assert len(calls) == 2 and same_file(tmp_path / "c.ckpt", forge(tmp_path / "d.ckpt", json.dumps(description), odd))


def test_saving_a_trainer_twice_writes_equal_bytes_that_load_back_as_its_state(tmp_path):
    trainer, path = trained(tmp_path)
    again = tmp_path / "again.ckpt"
    trainer.save(again)
    assert same_file(path, again)
    assert_same_state(trainer, Trainer.load(again, workers=0))
