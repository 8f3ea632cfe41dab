"""fit's budgets: generations, env steps, wall time, a criterion; defaults, refusals and resumes."""

import numpy as np
import pytest
import torch

from evoes import MaxEnt, MaxVar, StandardES, Trainer
from evoes.run import budget as budget_module
from helpers import QuadraticEnv
from refusals import on_bad_env, raises, tiny

ENV = "evoes/InterferencePattern-v0"  # one step an episode: a generation of 8 costs 8 env steps


def make(**kwargs):
    return Trainer(MaxVar(population_size=8, sigma=0.5, lr=0.05), ENV, init_params=[1.0], workers=0, **kwargs)


def strip(history):
    return [{k: v for k, v in r.items() if k not in ("seconds", "stopped_by")} for r in history]


def test_default_budget_is_the_presets_else_100_generations():
    assert make().default_generations() == 1000
    assert Trainer(MaxEnt(population_size=8), ENV, workers=0).default_generations() == 3000
    assert Trainer(StandardES(population_size=8), "evoes/HalfCheetah-v5", workers=0).default_generations() == 100
    trainer = Trainer(StandardES(population_size=4, sigma=0.1), QuadraticEnv(), policy="constant", workers=0)
    assert trainer.default_generations() == 100
    history = trainer.fit(progress=False)
    assert len(history) == 100 and history[-1]["stopped_by"] == "generations"
    assert all("stopped_by" not in r for r in history[:-1])


def test_the_interference_preset_trains_in_this_process_by_default():
    assert make().workers == 0 and Trainer(MaxVar(population_size=8), ENV).workers == 0


def test_generation_and_env_step_budgets_stop_after_the_generation_that_reaches_them():
    trainer = make()
    assert len(trainer.fit(3, progress=False)) == 3 and trainer.history[-1]["stopped_by"] == "generations"
    trainer = make()
    trainer.fit(env_steps=20, progress=False)
    assert [r["env_steps"] for r in trainer.history] == [8, 8, 8]
    assert trainer.history[-1]["stopped_by"] == "env_steps" and trainer.budget.spent_env_steps == 24
    trainer = make()
    trainer.fit(10, env_steps=16, progress=False)  # whichever comes first
    assert len(trainer.history) == 2 and trainer.budget.stopped_by == "env_steps"
    trainer.fit(1, env_steps=1000, progress=False)
    assert len(trainer.history) == 3 and trainer.history[-1]["stopped_by"] == "generations"


def test_seconds_budget_counts_wall_time(monkeypatch):
    now = iter(range(0, 10_000, 10))
    monkeypatch.setattr(budget_module, "clock", lambda: next(now))  # 10 s pass between two readings
    trainer = make()
    trainer.fit(seconds=25, progress=False)
    assert len(trainer.history) == 3 and trainer.history[-1]["stopped_by"] == "seconds"
    assert trainer.budget.spent_seconds == 30


def test_stop_criterion_ends_the_run():
    trainer = make()
    trainer.fit(50, stop=lambda record: record["generation"] == 4, progress=False)
    assert len(trainer.history) == 5 and trainer.history[-1]["stopped_by"] == "stop"
    target = 3.0
    trainer = make()
    trainer.fit(stop=lambda record: record["bc_max"][0] >= target, progress=False)
    assert trainer.history[-1]["stopped_by"] == "stop" and trainer.history[-1]["bc_max"][0] >= target
    assert all(r["bc_max"][0] < target for r in trainer.history[:-1])


@pytest.mark.parametrize(
    "kwargs,error,message",
    [
        ({"generations": 0}, ValueError, r"generations must be positive \(an integer >= 1\), got 0"),
        ({"generations": -1}, ValueError, "generations must be positive"),
        ({"generations": 2.0}, TypeError, "generations must be an integer"),
        ({"generations": True}, TypeError, "generations must be an integer"),
        ({"generations": "3"}, TypeError, "generations must be an integer"),
        ({"generations": np.int64(0)}, ValueError, "generations must be positive"),
        ({"env_steps": 0}, ValueError, "env_steps must be positive"),
        ({"env_steps": -100}, ValueError, "env_steps must be positive"),
        ({"env_steps": 10.5}, ValueError, "env_steps must be a whole number"),
        ({"env_steps": float("nan")}, ValueError, "env_steps must be a finite number"),
        ({"env_steps": False}, TypeError, "env_steps must be a real number"),
        ({"env_steps": "1e6"}, TypeError, "env_steps must be a real number"),
        ({"seconds": 0}, ValueError, "seconds must be positive"),
        ({"seconds": -1.5}, ValueError, "seconds must be positive"),
        ({"seconds": float("inf")}, ValueError, "seconds must be a finite number"),
        ({"seconds": True}, TypeError, "seconds must be a real number"),
        ({"seconds": "60"}, TypeError, "seconds must be a real number"),
        ({"stop": 3}, TypeError, "stop must be a callable"),
    ],
)
def test_bad_budgets_are_refused_by_name(kwargs, error, message):
    trainer = make()
    with pytest.raises(error, match=message):
        trainer.fit(progress=False, **kwargs)
    assert trainer.generation == 0


def test_env_steps_accepts_a_whole_float_as_sb3_users_write_it():
    trainer = make()
    trainer.fit(env_steps=1.6e1, progress=False)
    assert trainer.budget.env_steps == 16 and len(trainer.history) == 2


class Interrupt(Exception):
    pass


def test_resume_finishes_the_same_budget(tmp_path):
    straight = make()
    straight.fit(env_steps=40, progress=False)
    assert len(straight.history) == 5

    path = tmp_path / "run.ckpt"
    interrupted = make()

    def crash(trainer, record):
        if record["generation"] == 2:
            raise Interrupt

    with pytest.raises(Interrupt):
        interrupted.fit(env_steps=40, progress=False, checkpoint_path=path, checkpoint_every=2, callback=crash)
    resumed = Trainer.load(path, workers=0)
    assert resumed.generation == 2 and resumed.budget.spent_env_steps == 16 and not resumed.budget.finished
    resumed.fit(progress=False)  # no budget given: the saved one goes on
    assert strip(resumed.history) == strip(straight.history)
    assert torch.equal(resumed.population.mean, straight.population.mean)
    assert resumed.history[-1]["stopped_by"] == "env_steps" and resumed.budget.spent_env_steps == 40

    interrupted.fit(progress=False, checkpoint_path=path)  # the same in the process that was interrupted
    assert strip(interrupted.history) == strip(straight.history)
    finished = Trainer.load(path, workers=0)
    assert finished.budget.finished and finished.generation == 5
    finished.fit(2, progress=False)  # a finished budget: a new one
    assert finished.generation == 7 and finished.budget.spent_generations == 2


STOP_ANSWERS = [1, 0, "yes", None, np.float64(1.0), [True], np.array([True]), torch.tensor(True)]


@pytest.mark.parametrize("answer", STOP_ANSWERS, ids=[repr(v)[:30] for v in STOP_ANSWERS])
def test_stop_must_return_a_real_bool(answer):
    def criterion(record):
        return answer

    trainer = on_bad_env(tiny())
    error = raises(
        TypeError,
        lambda: trainer.fit(3, progress=False, stop=criterion),
        "stop 'criterion' must return True or False",
        type(answer).__name__,
    )
    assert trainer.generation == 1 and "after generation 0" in str(error)


@pytest.mark.parametrize("answer", [True, np.bool_(True)])
def test_stop_accepts_python_and_numpy_booleans(answer):
    trainer = on_bad_env(tiny())
    history = trainer.fit(3, progress=False, stop=lambda record: answer)
    assert len(history) == 1 and history[-1]["stopped_by"] == "stop"
