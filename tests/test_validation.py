"""Unknown keywords and names get the closest known one, and every boolean switch must be a real bool."""

import os
import tempfile

import gymnasium as gym
import numpy as np
import pytest

import evoes
from evoes import (
    GMM,
    NSRES,
    AskTell,
    MaxEnt,
    MaxVar,
    StandardES,
    Trainer,
    checkpoint,
    register_behavior,
    register_policy,
    register_strategy,
)
from evoes.run.callbacks import CheckpointCallback, EvalCallback, StopOnThreshold
from evoes.policies import ConstantPolicy, MLPPolicy
from evoes.util.validation import ALIASES, keyword_hints, suggestion
from refusals import NOT_BOOLS, raises, tiny

ENV = "evoes/InterferencePattern-v0"


def trainer():
    return Trainer(MaxEnt(population_size=8), ENV, init_params=[1.0], workers=0)


def saved() -> str:
    path = os.path.join(tempfile.mkdtemp(), "run.ckpt")
    trainer().save(path)
    return path


def asked():
    es = AskTell(MaxEnt(population_size=8), init_params=np.zeros(2))
    es.ask()
    return es


CASES = {
    "Trainer": (lambda: Trainer(MaxEnt(population_size=8), ENV, n_workers=2), "workers"),
    "Trainer.fit": (lambda: trainer().fit(total_timesteps=100), "env_steps"),
    "Trainer.fit generation": (lambda: trainer().fit(generation=1), "generations"),
    "Trainer.sample_behaviors": (lambda: trainer().sample_behaviors(4, sead=1), "seed"),
    "Trainer.save": (lambda: trainer().save("x.ckpt", allow_pickles=True), "allow_pickle"),
    "Trainer.load": (lambda: Trainer.load(saved(), worker=0), "workers"),
    "AskTell": (lambda: AskTell(MaxEnt(population_size=8), init_params=np.zeros(2), noise_size=10), "noise_table_size"),
    "AskTell.ask": (lambda: AskTell(MaxEnt(population_size=8), init_params=np.zeros(2)).ask(dens=False), "dense"),
    "AskTell.tell": (lambda: asked().tell(bc=np.zeros((8, 1)), fitness=np.zeros(8)), "bcs"),
    "CheckpointCallback": (lambda: CheckpointCallback("runs/x", evry=2), "every"),
    "StopOnThreshold": (lambda: StopOnThreshold("fitness_max", 1.0, bellow=True), "below"),
    "EvalCallback": (lambda: EvalCallback(n_eval_episodes=2), None),
    "MLPPolicy": (lambda: MLPPolicy(gym.spaces.Box(-1, 1, (3,)), gym.spaces.Box(-1, 1, (1,)), hiden=(8,)), "hidden"),
    "trajectory": (lambda: evoes.trajectory(observations=True), "observation"),
    "load_policy": (lambda: evoes.load_policy(pth="x.npz"), "path"),
    "export_policy": (lambda: evoes.export_policy(trainer(), "x.npz", componet=0), "component"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_an_unknown_keyword_names_the_closest_known_one(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    make, closest = CASES[name]
    with pytest.raises(TypeError, match="unexpected keyword argument") as error:
        make()
    if closest is not None:
        assert f"did you mean {closest!r}" in str(error.value)
    assert not any(tmp_path.iterdir())


def test_other_libraries_names_point_to_evoes_names_only_where_evoes_has_them():
    assert suggestion("total_timesteps", ["generations", "env_steps"]) == "; did you mean 'env_steps'?"
    assert suggestion("total_timesteps", ["path"]) == ""
    assert all(isinstance(target, str) and target != alias for alias, target in ALIASES.items())


def test_keyword_hints_keeps_the_function_its_signature_and_its_own_type_errors():
    @keyword_hints
    def scaled(x, *, factor=2):
        if not isinstance(x, int):
            raise TypeError("x must be an int")
        return x * factor

    assert scaled(3, factor=3) == 9 and scaled.__name__ == "scaled"
    assert list(__import__("inspect").signature(scaled).parameters) == ["x", "factor"]
    with pytest.raises(TypeError, match="x must be an int"):
        scaled("a")
    with pytest.raises(TypeError, match="did you mean 'factor'"):
        scaled(3, facter=1)


def test_trainer_load_takes_a_run_folder(tmp_path):
    run = trainer()
    run.fit(2, progress=False, log_dir=tmp_path / "run", checkpoint_path=tmp_path / "run" / "checkpoint.evoes")
    assert Trainer.load(tmp_path / "run", workers=0).generation == 2


@pytest.mark.parametrize(
    "call,words",
    [
        (lambda: MaxVar(optimizer="adma"), ["optimizer", "'adma'", "did you mean 'adam'?"]),
        (lambda: MaxEnt(kernel="gausian"), ["kernel", "did you mean 'gaussian'?"]),
        (lambda: MaxVar(bc_normalizer="whitten"), ["bc_normalizer", "did you mean 'whiten'?"]),
        (lambda: Trainer("maxnet", ENV), ["unknown strategy 'maxnet'", "did you mean 'maxent'?"]),
        (lambda: GMM(base="maxvr"), ["unknown base strategy 'maxvr'", "did you mean 'maxvar'?"]),
        (
            lambda: Trainer(tiny(), ENV, behavior="final_ob", workers=0),
            ["unknown behaviour 'final_ob'", "did you mean 'final_obs'"],
        ),
        (
            lambda: Trainer(tiny(StandardES, fitness="episode_retrun"), ENV, workers=0),
            ["did you mean 'episode_return'?"],
        ),
        (lambda: Trainer(tiny(), ENV, policy="mpl", workers=0), ["unknown policy 'mpl'", "did you mean 'mlp'?"]),
        (
            lambda: Trainer(tiny(), ENV, policy="xyz", workers=0),
            ["unknown policy 'xyz'", "'constant', 'linear', 'mlp'"],
        ),
    ],
)
def test_unknown_names_suggest_the_closest(call, words):
    raises(ValueError, call, *words)


@pytest.mark.parametrize("value", NOT_BOOLS, ids=repr)
def test_every_boolean_switch_is_a_real_bool(tmp_path, value):
    trainer = Trainer(tiny(), ENV, init_params=[1.0], workers=0)
    raises(
        TypeError, lambda: trainer.save(tmp_path / "a.ckpt", allow_pickle=value), "allow_pickle must be True or False"
    )
    raises(
        TypeError,
        lambda: checkpoint.encode(trainer.state_dict(), allow_pickle=value),
        "allow_pickle must be True or False",
    )
    raises(TypeError, lambda: trainer.fit(1, progress=False, allow_pickle=value), "allow_pickle must be True or False")
    raises(TypeError, lambda: trainer.fit(1, progress=value), "progress must be True or False")
    raises(
        TypeError, lambda: trainer.check_fit(generations=1, allow_pickle=value), "allow_pickle must be True or False"
    )
    raises(TypeError, lambda: trainer.sample_behaviors(2, components=value), "components must be True or False")
    raises(TypeError, lambda: NSRES(adaptive=value), "adaptive must be True or False")
    raises(TypeError, lambda: MaxVar(mirrored=value), "mirrored must be True or False")
    for register, obj in ((register_strategy, MaxVar), (register_policy, ConstantPolicy), (register_behavior, len)):
        raises(TypeError, lambda: register("switch-test", obj, overwrite=value), "overwrite must be True or False")
    assert trainer.generation == 0 and not (tmp_path / "a.ckpt").exists()
