"""Callbacks and loggers as stable-baselines3 users know them: hooks, stopping, evaluation that leaves
the run alone, checkpoints kept by count and by best, the env-step axis, progress.csv and the bar."""

import csv
import json
import re

import gymnasium as gym
import numpy as np
import pytest
import torch

from evoes import MaxEnt, MaxVar, Trainer
from evoes import budget as budget_module
from evoes.callbacks import Callback, CheckpointCallback, EvalCallback, StopOnThreshold
from evoes.metrics import BY_ENV_STEPS, PROGRESS, read_history, total_env_steps

ENV = "evoes/InterferencePattern-v0"  # one step an episode: a generation of 8 costs 8 env steps


def make(**kwargs):
    return Trainer(MaxVar(population_size=8, sigma=0.5, lr=0.05), ENV, init_params=[1.0], workers=0, **kwargs)


def cartpole(**kwargs):
    """Episodes of several steps with observation statistics that move (every rollout recorded)."""
    return Trainer(MaxEnt(population_size=8, sigma=0.1), "CartPole-v1", policy="linear", horizon=12, workers=0,
                   obs_probability=1.0, seed=3, **kwargs)


def training(record):
    return {k: v for k, v in record.items() if not k.startswith("eval/") and k != "seconds"}


class Recorder(Callback):
    def __init__(self, log, name, stop_at=None):
        self.log, self.name, self.stop_at = log, name, stop_at

    def on_run_start(self, trainer):
        self.log.append((self.name, "start", trainer.generation))

    def on_generation_end(self, trainer, record):
        self.log.append((self.name, "generation", record["generation"]))
        return False if record["generation"] == self.stop_at else None

    def on_run_end(self, trainer):
        self.log.append((self.name, "end", trainer.generation))


def test_callback_objects_lists_and_plain_functions_each_get_their_hooks(tmp_path):
    log = []
    trainer = make()
    trainer.fit(3, progress=False, callback=[Recorder(log, "a"), Recorder(log, "b")])
    assert log == [("a", "start", 0), ("b", "start", 0)] + [
        (name, "generation", g) for g in range(3) for name in "ab"] + [("a", "end", 3), ("b", "end", 3)]

    logged_when_called = []
    trainer = make()
    trainer.fit(2, progress=False, log_dir=tmp_path, callback=lambda t, r: logged_when_called.append(
        [line["generation"] for line in read_history(tmp_path)]))
    assert logged_when_called == [[0], [0, 1]]  # a plain function runs after the record is logged, as before

    seen = []

    class BeforeLogging(Callback):
        def on_generation_end(self, trainer, record):
            seen.append([line["generation"] for line in read_history(tmp_path / "objects")])
            record["eval/extra"] = 2.0 * record["generation"]

    trainer = make()
    trainer.fit(2, progress=False, log_dir=tmp_path / "objects", callback=BeforeLogging())
    assert seen == [[], [0]]
    assert [line["eval/extra"] for line in read_history(tmp_path / "objects")] == [0.0, 2.0]


def test_a_callback_that_returns_false_stops_the_run_and_says_so():
    log = []
    trainer = make()
    history = trainer.fit(10, progress=False, callback=[Recorder(log, "a", stop_at=1), Recorder(log, "b")])
    assert len(history) == 2 and history[-1]["stopped_by"] == "callback" and trainer.budget.finished
    assert ("b", "generation", 1) in log and log[-1] == ("b", "end", 2)  # every callback still ran


def test_stop_on_threshold_stops_at_the_first_record_that_reaches_it():
    free = make().fit(8, progress=False)
    threshold = sorted(r["bc_max"][0] for r in free)[4]
    first = next(r["generation"] for r in free if r["bc_max"][0] >= threshold)
    stopped = make().fit(8, progress=False, callback=StopOnThreshold("bc_max/0", threshold))
    assert len(stopped) == first + 1 and stopped[-1]["stopped_by"] == "callback"
    assert [training(r) for r in stopped[:-1]] == [training(r) for r in free[: first]]
    below = make().fit(8, progress=False, callback=StopOnThreshold("loss", -0.5, below=True))
    assert len(below) == 1  # MaxVar's surrogate loss is -D = -1 from the first generation


def test_eval_callback_leaves_the_run_bit_for_bit_as_it_was(tmp_path):
    plain = cartpole()
    plain.fit(4, progress=False)
    evaluated = cartpole()
    callback = EvalCallback("CartPole-v1", every=2, episodes=3, samples=2, seed=1)
    evaluated.fit(4, progress=False, callback=callback, log_dir=tmp_path)
    assert torch.equal(plain.population.mean, evaluated.population.mean)
    assert plain.rng.bit_generator.state == evaluated.rng.bit_generator.state
    assert np.array_equal(plain.obs_stats.state_dict()["mean"], evaluated.obs_stats.state_dict()["mean"])
    assert [training(r) for r in plain.history] == [training(r) for r in evaluated.history]
    assert [sorted(k for k in r if k.startswith("eval/")) != [] for r in evaluated.history] == [False, True, False, True]
    record = evaluated.history[1]
    assert record["eval/return_mean"] == record["eval/length_mean"]  # CartPole pays 1 a step: the return is the length
    assert 1 <= record["eval/length_mean"] <= 12 and len(record["eval/bc_mean"]) == 4 and "eval/samples/return_std" in record
    assert callback.last is not None and len(callback.last.fitness) == 2 * 3
    assert [json.loads(line) for line in (tmp_path / "history.jsonl").read_text().splitlines()] == evaluated.history

    again = cartpole()
    again.fit(4, progress=False, callback=EvalCallback("CartPole-v1", every=2, episodes=3, samples=2, seed=1))
    assert [r.get("eval/samples/bc_mean") for r in again.history] == [r.get("eval/samples/bc_mean") for r in evaluated.history]


def test_eval_callback_evaluates_the_mean_policy_itself():
    trainer = cartpole()
    callback = EvalCallback("CartPole-v1", episodes=2, seed=7)
    trainer.fit(1, progress=False, callback=callback)
    mean = trainer.population.mean.detach().numpy()[None, :]
    act = trainer.policy.bind(mean)
    env = gym.make("CartPole-v1")
    obs_mean, obs_std = trainer.obs_stats.snapshot()
    seeds = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(0,))).integers(0, 2**31 - 1, 2)
    lengths = []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        for t in range(12):
            obs, _, terminated, truncated, _ = env.step(act(np.clip((obs[None] - obs_mean) / obs_std, -5, 5))[0])
            if terminated or truncated:
                break
        lengths.append(t + 1)
    assert trainer.history[0]["eval/length_mean"] == np.mean(lengths)
    instance = EvalCallback(gym.make("CartPole-v1"), episodes=2, seed=7)  # an env instance, stepped in turn
    assert instance.evaluate(trainer, 0) == callback.evaluate(trainer, 0)


def test_checkpoint_callback_keeps_the_last_files_and_the_best(tmp_path):
    trainer = make()
    callback = CheckpointCallback(tmp_path / "ck", every=1, keep_last=2, best_key="fitness_max")
    trainer.fit(5, progress=False, callback=callback)
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == [
        "checkpoint_best.ckpt", "checkpoint_gen_000004.ckpt", "checkpoint_gen_000005.ckpt"]
    best = max(range(5), key=lambda g: trainer.history[g]["fitness_max"])
    kept = Trainer.load(tmp_path / "ck" / "checkpoint_best.ckpt", workers=0)
    assert kept.generation == best + 1 and kept.history[-1]["fitness_max"] == max(r["fitness_max"] for r in trainer.history)
    last = Trainer.load(tmp_path / "ck" / "checkpoint_gen_000005.ckpt", workers=0)
    assert torch.equal(last.population.mean, trainer.population.mean)

    trainer.fit(4, progress=False, callback=CheckpointCallback(tmp_path / "ck", every=2, keep_last=2, best_key="loss",
                                                                best_mode="min"))
    assert sorted(p.name for p in (tmp_path / "ck").iterdir())[1:] == ["checkpoint_gen_000006.ckpt", "checkpoint_gen_000008.ckpt"]  # G % every == 0


def test_total_env_steps_is_cumulative_and_consistent_across_a_resume(tmp_path):
    class Interrupt(Exception):
        pass

    def crash(trainer, record):
        if record["generation"] == 2:
            raise Interrupt

    log, path = tmp_path / "log", tmp_path / "run.ckpt"
    straight = cartpole()
    straight.fit(5, progress=False)
    assert [r["total_env_steps"] for r in straight.history] == list(np.cumsum([r["env_steps"] for r in straight.history]))
    interrupted = cartpole()
    with pytest.raises(Interrupt):
        interrupted.fit(5, progress=False, log_dir=log, checkpoint_path=path, checkpoint_every=2, callback=crash)
    resumed = Trainer.load(path, workers=0)
    resumed.fit(progress=False, log_dir=log)
    assert [r["total_env_steps"] for r in resumed.history] == [r["total_env_steps"] for r in straight.history]
    assert total_env_steps([{"env_steps": 3}, {"env_steps": 4}]) == 7  # records written before the total existed

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(log / BY_ENV_STEPS))
    events.Reload()
    totals = [r["total_env_steps"] for r in resumed.history]
    for tag in ("objective", "fitness_max", "bc_std/0", "time/total_seconds"):
        assert [e.step for e in events.Scalars(f"{BY_ENV_STEPS}/{tag}")] == totals, tag  # each generation once
    assert [e.value for e in events.Scalars(f"{BY_ENV_STEPS}/objective")] == pytest.approx([r["objective"] for r in resumed.history])
    main = EventAccumulator(str(log))
    main.Reload()
    assert [e.value for e in main.Scalars("total_env_steps")] == totals

    with open(log / PROGRESS, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(row["generation"]) for row in rows] == [0, 1, 2, 3, 4]
    assert [int(row["total_env_steps"]) for row in rows] == totals
    assert [float(row["bc_mean/0"]) for row in rows] == pytest.approx([r["bc_mean"][0] for r in resumed.history])
    seconds = [float(row["total_seconds"]) for row in rows]
    assert seconds == sorted(seconds) and seconds[-1] == pytest.approx(sum(r["seconds"] for r in resumed.history))


def test_progress_csv_widens_its_header_when_evaluations_begin(tmp_path):
    trainer = cartpole()
    trainer.fit(3, progress=False, log_dir=tmp_path, callback=EvalCallback("CartPole-v1", every=2, episodes=1))
    with open(tmp_path / PROGRESS, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["eval/return_mean"] for row in rows][0::2] == ["", ""] and float(rows[1]["eval/return_mean"]) >= 1
    assert float(rows[1]["eval/bc_mean/3"]) == trainer.history[1]["eval/bc_mean"][3]


@pytest.mark.parametrize(
    "budget,shown",
    [
        ({"generations": 3}, r"generations: 100%\|.*\| 3/3 \["),
        ({"env_steps": 24}, r"env steps: 100%\|.*\| 24/24 \[.*step/s"),
        ({"generations": 50, "env_steps": 16}, r"env steps: 100%\|.*\| 16/16 \["),  # the budget nearest to its end
        ({"seconds": 25}, r"seconds: 100%\|.*\| 25.0/25.0 \[.*s/s"),  # 30 s spent: the last generation overshoots
    ],
)
def test_the_progress_bar_has_a_total_and_an_eta_for_every_budget(capsys, monkeypatch, budget, shown):
    now = iter(range(0, 10_000, 10))
    monkeypatch.setattr(budget_module, "clock", lambda: next(now))
    make().fit(progress=True, **budget)
    err = capsys.readouterr().err.replace("\r", "\n")
    assert re.search(shown, err), err
    assert re.search(r"\| [\d.]+/[\d.]+ \[\d\d:\d\d<\d\d:\d\d", err), err  # an ETA while it runs
