"""What the logs say: each strategy's objective as the paper defines it, and logs that stay
consistent across a resume (each generation once in history.jsonl, TensorBoard steps never back)."""

import json

import numpy as np
import pytest
import torch

from evoes import GMM, MaxEnt, MaxVar, StandardES, Trainer
from evoes.run.run_folder import load_history
from evoes.strategies import Outcome

ENV = "evoes/InterferencePattern-v0"


def outcome(n=30, d=2, seed=0):
    rng = np.random.default_rng(seed)
    return Outcome(torch.from_numpy(rng.normal(size=(n, d)) * [1.0, 3.0] + 2.0), torch.from_numpy(rng.normal(size=n)))


def test_objectives_are_the_papers_on_the_bcs():
    o = outcome()
    bc, fitness = o.bc.numpy(), o.fitness.numpy()
    assert StandardES().objective(o) == pytest.approx(fitness.mean())
    assert MaxVar().objective(o) == pytest.approx(bc.var(axis=0).sum())  # eq. 1 on the raw BCs
    b = (bc - bc.mean(0)) / bc.std(0)
    squared = ((b[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    entropy = -np.log(np.exp(-squared / 2).mean(1)).mean()  # eq. 3, Gaussian kernel of std 1
    assert MaxEnt().objective(o) == pytest.approx(entropy)
    assert MaxEnt(kernel="authors", kernel_std=2.0).objective(o) == pytest.approx(
        -np.log(np.exp(-squared / 4).mean(1)).mean()
    )
    assert GMM(base="maxvar").objective(o) == pytest.approx(MaxVar().objective(o))
    assert GMM(base="maxent").objective(o) == pytest.approx(entropy)


def test_each_record_carries_the_objective_and_it_moves_where_the_loss_does_not():
    trainer = Trainer(MaxVar(population_size=20, sigma=0.5, lr=0.05), ENV, init_params=[1.0], workers=0)
    history = trainer.fit(4, progress=False)
    assert history[-1]["objective"] == pytest.approx(
        MaxVar().objective(
            Outcome(torch.from_numpy(trainer.last_result.bc), torch.from_numpy(trainer.last_result.fitness))
        )
    )
    assert history[-1]["objective"] == pytest.approx(sum(s**2 for s in history[-1]["bc_std"]))
    assert (
        all(r["loss"] == pytest.approx(-1.0) for r in history) and len({r["objective"] for r in history}) == 4
    )  # loss: -D


def test_recorded_maxent_objective_is_the_strategys_on_the_generation():
    trainer = Trainer(MaxEnt(population_size=20, sigma=0.5), ENV, workers=0)
    record = trainer.fit(2, progress=False)[-1]
    last = Outcome(torch.from_numpy(trainer.last_result.bc), torch.from_numpy(trainer.last_result.fitness))
    assert record["objective"] == trainer.strategy.objective(last) == -record["loss"]


class Interrupt(Exception):
    pass


def test_log_after_a_resume_holds_each_generation_once_and_steps_never_go_back(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    log, path = tmp_path / "log", tmp_path / "run.ckpt"
    trainer = Trainer(MaxEnt(population_size=8, sigma=0.5), ENV, init_params=[1.0], workers=0)

    def crash(t, record):
        if record["generation"] == 3:  # before generation 3 is logged: the log holds 2, the checkpoint does not
            raise Interrupt

    with pytest.raises(Interrupt):
        trainer.fit(6, progress=False, log_dir=log, checkpoint_path=path, checkpoint_every=2, callback=crash)
    assert [r["generation"] for r in load_history(log)] == [0, 1, 2]  # generation 2 is not in the checkpoint
    resumed = Trainer.load(path, workers=0)
    assert resumed.generation == 2
    resumed.fit(progress=False, log_dir=log)
    lines = (log / "history.jsonl").read_text().splitlines()
    assert [json.loads(line)["generation"] for line in lines] == [0, 1, 2, 3, 4, 5]
    assert [json.loads(line) for line in lines] == resumed.history

    events = EventAccumulator(str(log))
    events.Reload()
    for tag in ("objective", "fitness_max", "bc_std/0"):
        steps = [e.step for e in events.Scalars(tag)]
        assert steps == [0, 1, 2, 3, 4, 5], tag
    assert [e.value for e in events.Scalars("objective")] == pytest.approx([r["objective"] for r in resumed.history])


def test_a_python_run_with_a_log_dir_plots_like_a_cli_run(tmp_path):
    from evoes.cli import main
    from evoes.run.run_folder import load_bcs

    trainer = Trainer(
        GMM(base="maxvar", components=2, population_size=6, sigma=0.5), "evoes/InterferencePattern-v0", workers=0
    )
    trainer.fit(2, progress=False, log_dir=tmp_path)
    generations, bcs, components = load_bcs(tmp_path)
    assert generations == [0, 1] and bcs[-1].shape == (6, 1)
    assert np.array_equal(bcs[-1], trainer.last_result.bc.astype(np.float32))
    assert np.array_equal(components[-1], trainer.last_samples.component)
    assert main(["plot", str(tmp_path)]) == 0 and (tmp_path / "plot.png").exists()


def test_a_resumed_writers_event_file_sorts_after_one_written_in_the_same_second(tmp_path):
    """TensorBoard applies a resumed run's purge only to the files whose names sort before its
    own; within a second the counter compares as text, so ``.10`` would sort before ``.9``."""
    import socket
    import time

    from evoes.outputs.metrics import BY_ENV_STEPS, EVENTS_PREFIX, MetricsWriter

    stamp = int(time.time()) + 1
    for directory in (tmp_path, tmp_path / BY_ENV_STEPS):
        directory.mkdir(exist_ok=True)
        (directory / f"{EVENTS_PREFIX}{stamp:010d}.{socket.gethostname()}.1.9").write_bytes(b"")
    with MetricsWriter(tmp_path, []):
        pass
    for directory in (tmp_path, tmp_path / BY_ENV_STEPS):
        names = sorted(p.name for p in directory.iterdir() if p.name.startswith(EVENTS_PREFIX))
        assert len(names) == 2 and not names[-1].endswith(".1.9"), names


def test_tensorboard_shows_the_runs_config_as_hyperparameters_once(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import plugin_data_pb2

    trainer = Trainer(MaxVar(population_size=4, sigma=0.07), "Pendulum-v1", horizon=5, workers=0)
    trainer.fit(1, progress=False, log_dir=tmp_path)
    trainer.fit(1, progress=False, log_dir=tmp_path)  # a second fit on the same log adds no second session
    events = EventAccumulator(str(tmp_path))
    events.Reload()
    content = events.PluginTagToContent("hparams")
    starts = [
        plugin_data_pb2.HParamsPluginData.FromString(raw).session_start_info
        for tag, raw in content.items()
        if tag.endswith("session_start_info")
    ]
    assert len(starts) == 1
    hparams = starts[0].hparams
    assert hparams["strategy/name"].string_value == "maxvar"
    assert hparams["strategy/sigma"].number_value == pytest.approx(0.07)
    assert hparams["env/id"].string_value == "Pendulum-v1" and hparams["horizon"].number_value == 5
    experiment = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/experiment"]).experiment
    assert {m.name.tag for m in experiment.metric_infos} == {"objective", "fitness_max", "fitness_mean"}
