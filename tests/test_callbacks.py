"""Callbacks and loggers as stable-baselines3 users know them: hooks, stopping, evaluation that leaves
the run alone, checkpoints kept by count and by best, the env-step axis, progress.csv and the bar."""

import csv
import json
import os
import re

import gymnasium as gym
import numpy as np
import pytest
import torch

from evoes import GMM, MaxEnt, MaxVar, Trainer
from evoes.run import budget as budget_module
from evoes.run.callbacks import Callback, CheckpointCallback, EvalCallback, StopOnThreshold
from evoes.util.errors import UserCodeError
from evoes.outputs.metrics import BY_ENV_STEPS, PROGRESS, RECORD_KEYS, total_env_steps
from evoes.run.run_folder import load_history
from refusals import raises, tiny

ENV = "evoes/InterferencePattern-v0"  # one step an episode: a generation of 8 costs 8 env steps
NAN, INF = float("nan"), float("inf")


def make(**kwargs):
    return Trainer(MaxVar(population_size=8, sigma=0.5, lr=0.05), ENV, init_params=[1.0], workers=0, **kwargs)


def cartpole(**kwargs):
    """Episodes of several steps with observation statistics that move (every rollout recorded)."""
    return Trainer(
        MaxEnt(population_size=8, sigma=0.1),
        "CartPole-v1",
        policy="linear",
        horizon=12,
        workers=0,
        obs_probability=1.0,
        seed=3,
        **kwargs,
    )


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
        (name, "generation", g) for g in range(3) for name in "ab"
    ] + [("a", "end", 3), ("b", "end", 3)]

    logged_when_called = []
    trainer = make()
    trainer.fit(
        2,
        progress=False,
        log_dir=tmp_path,
        callback=lambda t, r: logged_when_called.append([line["generation"] for line in load_history(tmp_path)]),
    )
    assert logged_when_called == [
        [],
        [0],
    ]  # a plain function runs where Callback objects do: before the record is logged

    seen = []

    class BeforeLogging(Callback):
        def on_generation_end(self, trainer, record):
            seen.append([line["generation"] for line in load_history(tmp_path / "objects")])
            record["eval/extra"] = 2.0 * record["generation"]

    trainer = make()
    trainer.fit(2, progress=False, log_dir=tmp_path / "objects", callback=BeforeLogging())
    assert seen == [[], [0]]
    assert [line["eval/extra"] for line in load_history(tmp_path / "objects")] == [0.0, 2.0]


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
    assert [training(r) for r in stopped[:-1]] == [training(r) for r in free[:first]]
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
    assert [sorted(k for k in r if k.startswith("eval/")) != [] for r in evaluated.history] == [
        False,
        True,
        False,
        True,
    ]
    record = evaluated.history[1]
    assert record["eval/return_mean"] == record["eval/length_mean"]  # CartPole pays 1 a step: the return is the length
    assert (
        1 <= record["eval/length_mean"] <= 12
        and len(record["eval/bc_mean"]) == 4
        and "eval/samples/return_std" in record
    )
    assert callback.last is not None and len(callback.last.fitness) == 2 * 3
    assert [json.loads(line) for line in (tmp_path / "history.jsonl").read_text().splitlines()] == evaluated.history

    again = cartpole()
    again.fit(4, progress=False, callback=EvalCallback("CartPole-v1", every=2, episodes=3, samples=2, seed=1))
    assert [r.get("eval/samples/bc_mean") for r in again.history] == [
        r.get("eval/samples/bc_mean") for r in evaluated.history
    ]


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
        "checkpoint_best.ckpt",
        "checkpoint_gen_000004.ckpt",
        "checkpoint_gen_000005.ckpt",
        "checkpoint_runs.json",
    ]
    best = max(range(5), key=lambda g: trainer.history[g]["fitness_max"])
    kept = Trainer.load(tmp_path / "ck" / "checkpoint_best.ckpt", workers=0)
    assert kept.generation == best + 1 and kept.history[-1]["fitness_max"] == max(
        r["fitness_max"] for r in trainer.history
    )
    last = Trainer.load(tmp_path / "ck" / "checkpoint_gen_000005.ckpt", workers=0)
    assert torch.equal(last.population.mean, trainer.population.mean)

    trainer.fit(
        4,
        progress=False,
        callback=CheckpointCallback(tmp_path / "ck", every=2, keep_last=2, best_key="loss", best_mode="min"),
    )
    assert sorted(p.name for p in (tmp_path / "ck").iterdir())[1:3] == [
        "checkpoint_gen_000006.ckpt",
        "checkpoint_gen_000008.ckpt",
    ]  # G % every == 0


def test_total_env_steps_is_cumulative_and_consistent_across_a_resume(tmp_path):
    class Interrupt(Exception):
        pass

    def crash(trainer, record):
        if record["generation"] == 3:  # before generation 3 is logged: the log holds 2, the checkpoint does not
            raise Interrupt

    log, path = tmp_path / "log", tmp_path / "run.ckpt"
    straight = cartpole()
    straight.fit(5, progress=False)
    assert [r["total_env_steps"] for r in straight.history] == list(
        np.cumsum([r["env_steps"] for r in straight.history])
    )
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
    assert [e.value for e in events.Scalars(f"{BY_ENV_STEPS}/objective")] == pytest.approx(
        [r["objective"] for r in resumed.history]
    )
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


# -- a callback's answer, the keys it reads, the exceptions it raises, the files it deletes -------------
class Answer(Callback):
    def __init__(self, answer):
        self.answer = answer

    def on_generation_end(self, trainer, record):
        return self.answer


@pytest.mark.parametrize("answer", [False, np.False_], ids=repr)
def test_a_false_answer_numpy_or_not_stops_the_run(answer):
    history = make().fit(5, progress=False, callback=[Answer(answer), Answer(None)])
    assert len(history) == 1 and history[-1]["stopped_by"] == "callback"


@pytest.mark.parametrize("answer", [True, np.True_, None], ids=repr)
def test_a_true_or_no_answer_goes_on(answer):
    assert len(make().fit(3, progress=False, callback=Answer(answer))) == 3


BAD_ANSWERS = [0, "stop", [], 1.5, 1, np.float64(0.0), np.array([False]), torch.tensor(False), {"stop": True}]


@pytest.mark.parametrize("answer", BAD_ANSWERS, ids=[repr(a)[:30] for a in BAD_ANSWERS])
def test_an_answer_that_is_not_a_bool_or_none_is_refused_naming_the_callback(answer):
    trainer = make()
    with pytest.raises(TypeError) as caught:
        trainer.fit(5, progress=False, callback=Answer(answer))
    message = str(caught.value)
    assert "callback 'Answer.on_generation_end' must return True, False or None" in message, message
    assert type(answer).__name__ in message and "after generation 0" in message


@pytest.mark.parametrize(
    "answer,error", [(False, ValueError), (np.False_, ValueError), (0, TypeError), ("stop", TypeError)]
)
def test_a_plain_function_that_answers_is_told_it_cannot_stop_the_run(answer, error):
    def stopper(trainer, record):
        return answer

    with pytest.raises(error, match=r"callback 'stopper' .*after generation 0"):
        make().fit(5, progress=False, callback=stopper)
    assert len(make().fit(2, progress=False, callback=lambda t, r: True)) == 2


def _refused_before_training(callback, error, *words, trainer=None):
    trainer = trainer or make()
    with pytest.raises(error) as caught:
        trainer.fit(3, progress=False, callback=callback)
    for word in words:
        assert word in str(caught.value), str(caught.value)
    assert trainer.generation == 0 and trainer.history == []
    with pytest.raises(error):
        trainer.check_fit(generations=3, callback=callback)  # what the CLI checks before it writes a run folder


@pytest.mark.parametrize(
    "callback,error,words",
    [
        (
            lambda d: StopOnThreshold("bc_max/7", 1.0),
            ValueError,
            ["'bc_max/7'", "returns 1 value", "bc_max/0 to bc_max/0"],
        ),
        (
            lambda d: StopOnThreshold("fitnes_max", 1.0),
            ValueError,
            ["no key 'fitnes_max'", "did you mean 'fitness_max'"],
        ),
        (lambda d: CheckpointCallback(d, best_key="nope"), ValueError, ["CheckpointCallback", "no key 'nope'"]),
        (lambda d: StopOnThreshold("bc_std/1", 1.0), ValueError, ["'bc_std/1'", "returns 1 value"]),
        (
            lambda d: StopOnThreshold("eval/return_mean", 1.0),
            ValueError,
            ["no key 'eval/return_mean'"],
        ),  # no EvalCallback adds it
        (lambda d: StopOnThreshold("fitness_max/0", 1.0), ValueError, ["no key 'fitness_max/0'"]),
        (lambda d: StopOnThreshold("stopped_by", 1.0), ValueError, ["no key 'stopped_by'"]),
        (
            lambda d: [EvalCallback(ENV), StopOnThreshold("eval/bc_mean/1", 1.0)],
            ValueError,
            ["'eval/bc_mean/1'", "returns 1 value"],
        ),
        (lambda d: CheckpointCallback(d, best_key="bc_min"), TypeError, ["'bc_min' holds a list", "'bc_min/0'"]),
    ],
    ids=[
        "bc_max/7",
        "fitnes_max",
        "best_key=nope",
        "bc_std/1",
        "eval-without-eval",
        "fitness_max/0",
        "stopped_by",
        "eval/bc_mean/1",
        "bc_min",
    ],
)
def test_keys_a_callback_reads_are_checked_before_the_first_generation(tmp_path, callback, error, words):
    _refused_before_training(callback(tmp_path / "ck"), error, *words)
    assert not (tmp_path / "ck").exists() or not list((tmp_path / "ck").iterdir())


def test_keys_an_eval_callback_adds_and_a_resumed_runs_width_are_known_before_the_first_generation(tmp_path):
    evaluated = make().fit(
        2,
        progress=False,
        callback=[
            EvalCallback(ENV, every=2, episodes=1),
            StopOnThreshold("eval/return_mean", 1e9),
            StopOnThreshold("eval/bc_mean/0", 1e9),
        ],
    )
    assert len(evaluated) == 2 and "eval/return_mean" in evaluated[1]
    _refused_before_training(
        [EvalCallback(ENV, episodes=1), StopOnThreshold("eval/samples/return_mean", 1.0)],
        ValueError,
        "no key 'eval/samples/return_mean'",
        "did you mean 'eval/return_mean'",
    )  # samples=0: none added
    trained = make()
    trained.fit(1, progress=False)
    trained.save(tmp_path / "run.ckpt")
    resumed = Trainer.load(tmp_path / "run.ckpt", workers=0)
    with pytest.raises(ValueError, match="returns 1 value"):
        resumed.fit(2, progress=False, callback=StopOnThreshold("bc_mean/1", 0.0))
    assert resumed.generation == 1


def test_a_per_dimension_key_past_a_behaviour_of_unknown_width_is_refused_at_the_first_record():
    def two_values(episode):  # a behaviour of the user's declares no width: known once it has run
        return np.array([episode.total_return, 0.0])

    trainer = Trainer(
        MaxVar(population_size=8, sigma=0.5, lr=0.05), ENV, init_params=[1.0], workers=0, behavior=two_values
    )
    with pytest.raises(
        ValueError, match=r"record key 'bc_max/2' names entry 2 of bc_max, which has 2 \(entries bc_max/0 to bc_max/1\)"
    ):
        trainer.fit(5, progress=False, callback=StopOnThreshold("bc_max/2", -1e9))
    assert trainer.generation == 1
    assert (
        len(trainer.fit(1, progress=False, callback=StopOnThreshold("bc_max/1", -1e9))) == 2
    )  # reached at once: stops


class Boom(Callback):
    def __init__(self, hook):
        self.hook = hook

    def _maybe(self, hook):
        if hook == self.hook:
            raise KeyError("missing thing")

    def on_run_start(self, trainer):
        self._maybe("on_run_start")

    def on_generation_end(self, trainer, record):
        self._maybe("on_generation_end")

    def on_run_end(self, trainer):
        self._maybe("on_run_end")


@pytest.mark.parametrize("hook", ["on_run_start", "on_generation_end", "on_run_end"])
def test_a_callback_subclass_that_raises_is_named_as_user_code(hook):
    trainer = make()
    with pytest.raises(UserCodeError) as caught:
        trainer.fit(2, progress=False, callback=[StopOnThreshold("fitness_max", 1e9), Boom(hook)])
    assert str(caught.value).startswith(f"callback 'Boom.{hook}' raised KeyError")
    assert isinstance(caught.value, KeyError) and isinstance(caught.value.__cause__, KeyError)
    if hook == "on_generation_end":
        assert "after generation 0" in str(caught.value)


def test_a_subclass_of_a_built_in_callback_that_raises_is_named_as_user_code(tmp_path):
    class MyCheckpoints(CheckpointCallback):
        def on_generation_end(self, trainer, record):
            super().on_generation_end(trainer, record)
            return 1 / 0

    with pytest.raises(
        UserCodeError, match=r"callback '.*MyCheckpoints.on_generation_end' raised ZeroDivisionError after generation 0"
    ):
        make().fit(2, progress=False, callback=MyCheckpoints(tmp_path / "ck"))


def _foreign_checkpoints(directory, names):
    """Files of another run in ``directory``: the bytes that must survive."""
    directory.mkdir(parents=True, exist_ok=True)
    other = make(seed=99)
    other.fit(1, progress=False)
    for name in names:
        other.save(directory / name)
    return {name: (directory / name).read_bytes() for name in names}


def test_checkpoints_of_another_run_in_the_directory_are_never_deleted_nor_overwritten(tmp_path):
    directory = tmp_path / "ck"
    before = _foreign_checkpoints(directory, ["checkpoint_gen_000004.ckpt", "checkpoint_gen_000005.ckpt"])
    trainer = make()
    with pytest.raises(
        ValueError, match=r"holds checkpoint_gen_000004.ckpt, checkpoint_gen_000005.ckpt, which this run did not write"
    ):
        trainer.fit(5, progress=False, callback=CheckpointCallback(directory, keep_last=2))
    assert trainer.generation == 0 and {p.name: p.read_bytes() for p in directory.iterdir()} == before
    history = trainer.fit(5, progress=False, callback=CheckpointCallback(directory, keep_last=2, prefix="mine"))
    assert len(history) == 5 and {name: (directory / name).read_bytes() for name in before} == before
    assert sorted(p.name for p in directory.glob("mine_*")) == [
        "mine_best.ckpt",
        "mine_gen_000004.ckpt",
        "mine_gen_000005.ckpt",
        "mine_runs.json",
    ]

    best = _foreign_checkpoints(tmp_path / "best", ["checkpoint_best.ckpt"])
    with pytest.raises(ValueError, match="holds checkpoint_best.ckpt"):
        make().fit(2, progress=False, callback=CheckpointCallback(tmp_path / "best"))
    assert (tmp_path / "best" / "checkpoint_best.ckpt").read_bytes() == best["checkpoint_best.ckpt"]


def test_a_file_another_run_writes_into_the_directory_meanwhile_is_kept(tmp_path):
    directory = tmp_path / "ck"
    written = {}

    class Intruder(Callback):  # another run saving into the same directory while this one runs
        def on_generation_end(self, trainer, record):
            if record["generation"] == 0:
                written.update(
                    _foreign_checkpoints(directory, ["checkpoint_gen_000000.ckpt", "checkpoint_gen_000003.ckpt"])
                )

    trainer = make()
    with pytest.raises(ValueError, match=r"checkpoint_gen_000003.ckpt was written by another run while this one ran"):
        trainer.fit(5, progress=False, callback=[CheckpointCallback(directory, keep_last=1, best_key=None), Intruder()])
    assert {name: (directory / name).read_bytes() for name in written} == written  # the oldest, 0, not pruned
    assert sorted(p.name for p in directory.glob("*.ckpt")) == [
        "checkpoint_gen_000000.ckpt",
        "checkpoint_gen_000002.ckpt",
        "checkpoint_gen_000003.ckpt",
    ]


def test_a_resumed_run_prunes_its_own_checkpoints_in_the_same_directory(tmp_path):
    directory = tmp_path / "ck"
    first = make()
    first.fit(3, progress=False, callback=CheckpointCallback(directory, keep_last=2))
    resumed = Trainer.load(directory / "checkpoint_gen_000003.ckpt", workers=0)
    resumed.fit(2, progress=False, callback=CheckpointCallback(directory, keep_last=2))
    assert sorted(p.name for p in directory.glob("*_gen_*")) == [
        "checkpoint_gen_000004.ckpt",
        "checkpoint_gen_000005.ckpt",
    ]
    (directory / "checkpoint_runs.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"checkpoint_runs.json: not a manifest of CheckpointCallback"):
        resumed.fit(1, progress=False, callback=CheckpointCallback(directory))


def test_the_keys_checked_before_the_first_generation_are_those_a_record_has():
    record = make().fit(1, progress=False)[0]
    assert set(record) == set(RECORD_KEYS) | {"stopped_by"}
    mixture = Trainer(GMM(population_size=8, sigma=0.5, components=2), ENV, workers=0).fit(1, progress=False)[0]
    assert set(mixture) == set(RECORD_KEYS) | {"stopped_by", "components"}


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
        (
            [StopOnThreshold("fitness_max", 1.0), print],
            TypeError,
            ["callback[1] must be an evoes.run.callbacks.Callback"],
        ),
        ((StopOnThreshold,), TypeError, ["callback[0]"]),
        (StopOnThreshold("fitness_maxx", 1.0), ValueError, ["no key 'fitness_maxx'", "did you mean 'fitness_max'"]),
        (StopOnThreshold("bc_mean", 1.0), TypeError, ["'bc_mean' holds", "not a number", "'bc_mean/0'"]),
        (EvalCallback("CartPole-v1"), ValueError, ["policy expects observations of shape"]),
        (CheckpointCallback(os.devnull), ValueError, ["lies under", "not a directory"]),
    ],
)
def test_fit_refuses_bad_callbacks(callback, error, words):
    trainer = Trainer(tiny(), ENV, workers=0)
    raises(error, lambda: trainer.fit(2, progress=False, callback=callback), *words)
    assert trainer.generation <= 1 and not trainer.history[1:]


def test_checkpoint_every_and_checkpoint_callback_count_the_runs_generations_after_a_resume(tmp_path):
    """Both checkpoint intervals fall on the run's generations that are multiples of the interval:
    resumed at generation 3 with an interval of 2, a run saves at 4 and 6 (and at its end, 7) as
    the uninterrupted run does, not 2 generations after the resume."""

    def saving(trainer):
        saves = []
        save = trainer.save
        trainer.save = lambda path, **kw: saves.append((os.path.basename(path), trainer.generation)) or save(path, **kw)
        return saves

    def fit(trainer, generations, directory):
        saves = saving(trainer)
        trainer.fit(
            generations,
            progress=False,
            checkpoint_path=directory / "run.ckpt",
            checkpoint_every=2,
            callback=CheckpointCallback(directory, every=2, keep_last=None, best_key=None),
        )
        return [g for name, g in saves if name == "run.ckpt"], [
            g for name, g in saves if name.startswith("checkpoint_gen_")
        ]

    straight = fit(make(), 7, tmp_path / "straight")
    assert straight == ([2, 4, 6, 7], [2, 4, 6])
    first = make()
    first.fit(3, progress=False)
    first.save(tmp_path / "at3.ckpt")
    resumed = Trainer.load(tmp_path / "at3.ckpt", workers=0)
    assert resumed.generation == 3
    assert fit(resumed, 4, tmp_path / "resumed") == ([4, 6, 7], [4, 6])
    assert sorted(os.listdir(tmp_path / "resumed"))[:2] == ["checkpoint_gen_000004.ckpt", "checkpoint_gen_000006.ckpt"]


def test_a_plain_function_is_a_function_callback_whose_keys_reach_the_log(tmp_path):
    """A plain function runs as a ``FunctionCallback``'s ``on_generation_end``: where ``Callback``
    objects run, so what it adds to the record is logged with it."""
    from evoes.run.callbacks import FunctionCallback, as_callbacks

    def note(trainer, record):
        record["eval/noted"] = float(record["generation"])

    wrapped = as_callbacks(note).callbacks
    assert len(wrapped) == 1 and isinstance(wrapped[0], FunctionCallback) and wrapped[0].function is note
    make().fit(2, progress=False, log_dir=tmp_path, callback=note)
    assert [line["eval/noted"] for line in load_history(tmp_path)] == [0.0, 1.0]
