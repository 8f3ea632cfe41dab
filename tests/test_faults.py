"""Lost workers cost time, not results: the process backend under injected faults."""

import functools
import json
import logging
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
import uuid

import numpy as np
import pytest
import torch

from evoes import Trainer
from evoes.util.errors import EvaluationError
from evoes.strategies import MaxVar
from fault_envs import StartFaultFactory, TriggeredFaultEnv

LOST = r"evoes: worker process \d+ \(pid \d+\) was lost at generation {g} \({cause}\); (\d+) block\(s\) re-run"


def _env(triggers, **kwargs):
    return functools.partial(TriggeredFaultEnv, triggers=str(triggers), **kwargs)


def _trainer(triggers, **kwargs):
    return Trainer(MaxVar(population_size=16, sigma=0.1, lr=0.05), _env(triggers), seed=4, block_size=2, **kwargs)


def _strip(history):
    return [{k: v for k, v in r.items() if k not in ("seconds", "workers_lost")} for r in history]


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory):
    """Four generations in this process, with no fault: what every disturbed run must equal."""
    with _trainer(tmp_path_factory.mktemp("never"), workers=0) as trainer:
        return trainer.fit(4, progress=False), trainer.population.mean.detach().clone()


def test_lost_workers_are_replaced_and_the_run_is_unchanged(tmp_path, caplog, undisturbed):
    """Generation 1: a worker that died idle before it, and one SIGKILLed in the middle of a block;
    generation 2: one SIGSTOPped (hung) until ``worker_timeout``. The run equals the undisturbed one.
    The 3-s timeout starts with the hang: a fresh worker's first blocks took longer on a loaded
    2-core machine, and were killed as hung."""

    def inject(trainer, record):
        if record["generation"] == 0:
            idle = trainer.backend.pool[0]
            os.kill(idle.process.pid, signal.SIGKILL)
            while idle.process.poll() is None:
                time.sleep(0.01)
            (tmp_path / "kill").touch()
        elif record["generation"] == 1:
            trainer.backend.worker_timeout = 3
            (tmp_path / "stop").touch()

    with caplog.at_level(logging.WARNING, logger="evoes"), _trainer(tmp_path, workers=2, worker_timeout=60) as trainer:
        history = trainer.fit(4, progress=False, callback=inject)
        mean = trainer.population.mean.detach().clone()
    assert _strip(history) == _strip(undisturbed[0]) and torch.equal(mean, undisturbed[1])
    assert [r["workers_lost"] for r in history] == [0, 2, 1, 0]
    warnings = [r.getMessage() for r in caplog.records if "was lost" in r.getMessage()]
    assert len(warnings) == 3 and not any("\n" in w for w in warnings)
    idle, killed, hung = warnings
    assert re.fullmatch(LOST.format(g=1, cause="killed by signal SIGKILL between generations"), idle).group(1) == "0"
    assert int(re.fullmatch(LOST.format(g=1, cause="killed by signal SIGKILL"), killed).group(1)) >= 1
    assert int(re.fullmatch(LOST.format(g=2, cause=r"silent for 3 s \(worker_timeout\), killed"), hung).group(1)) >= 1


def test_workers_lost_while_starting_are_replaced_and_the_run_is_unchanged(tmp_path, caplog, undisturbed):
    """One worker, so that every start is waited for: its first two starts SIGKILLed; at
    generation 1 it is killed in the middle of a block, its replacement SIGKILLed while starting
    and the next one exits (code 3) while starting. The run equals the undisturbed one."""
    trainer = Trainer(
        MaxVar(population_size=16, sigma=0.1, lr=0.05), StartFaultFactory(tmp_path), seed=4, block_size=2, workers=1
    )
    for name in ("start-kill#1", "start-kill#2"):
        (tmp_path / name).touch()

    def inject(trainer, record):
        if record["generation"] == 0:
            for name in ("kill", "start-kill", "start-exit"):
                (tmp_path / name).touch()

    with caplog.at_level(logging.WARNING, logger="evoes"), trainer:
        history = trainer.fit(4, progress=False, callback=inject)
        mean = trainer.population.mean.detach().clone()
    assert _strip(history) == _strip(undisturbed[0]) and torch.equal(mean, undisturbed[1])
    assert [r["workers_lost"] for r in history] == [2, 3, 0, 0]
    warnings = [r.getMessage() for r in caplog.records if "was lost" in r.getMessage()]
    starting = r"evoes: worker process {n} \(pid \d+\) was lost \(killed by signal SIGKILL while starting\); another is started in its place"
    assert [bool(re.fullmatch(starting.format(n=n), w)) for n, w in enumerate(warnings[:2])] == [True, True], warnings
    assert re.fullmatch(LOST.format(g=1, cause="killed by signal SIGKILL"), warnings[2]).group(1) != "0"
    assert re.fullmatch(LOST.format(g=1, cause="killed by signal SIGKILL while starting"), warnings[3]).group(1) == "0"
    assert re.fullmatch(LOST.format(g=1, cause="exited with code 3 while starting"), warnings[4]).group(1) == "0"
    assert len(warnings) == 5


def test_workers_that_keep_dying_while_starting_stop_the_run_naming_each_and_the_limit(tmp_path):
    trainer = Trainer(MaxVar(population_size=4, sigma=0.1), StartFaultFactory(tmp_path), block_size=2, workers=1)
    trainer.fit(1, progress=False)
    (tmp_path / "kill").touch()
    (tmp_path / "start-exit-always").touch()
    with pytest.raises(EvaluationError) as caught:
        trainer.fit(1, progress=False)
    failed = [rf"worker process {n} \(pid \d+\) exited with code 3 while starting" for n in (1, 2, 3, 4)]
    assert re.fullmatch(
        r"4 worker starts failed at generation 1, more than the limit of 3 per generation \(MAX_FAILED_STARTS\): "
        + "; ".join(failed)
        + r"\. .*",
        str(caught.value),
    ), str(caught.value)
    assert caught.value.generation == 1 and trainer.generation == 1


def test_a_block_that_kills_every_worker_stops_the_run_after_three_losses(tmp_path):
    (tmp_path / "exit-always").touch()
    trainer = Trainer(MaxVar(population_size=4, sigma=0.1), _env(tmp_path), block_size=2, workers=1)
    with pytest.raises(
        EvaluationError,
        match=r"env TriggeredFaultEnv: block 0 \(samples 0-1\) lost its worker 3 times "
        r"at generation 0; the last, worker process 2 \(pid \d+\), exited with code 3",
    ) as caught:
        trainer.fit(1, progress=False)
    assert caught.value.generation == 0 and caught.value.sample == 0
    assert trainer.generation == 0 and trainer.history == []


def test_env_error_raises_at_once_and_fit_goes_on_as_if_undisturbed(tmp_path, caplog, undisturbed):
    """A deterministic error is not retried; after it, fit can be called again on the same trainer
    and the run is the same, bit for bit, as one that never failed."""
    with caplog.at_level(logging.WARNING, logger="evoes"), _trainer(tmp_path, workers=2) as trainer:
        with pytest.raises(EvaluationError, match="simulator exploded") as caught:
            trainer.fit(
                4, progress=False, callback=lambda t, r: (tmp_path / "raise").touch() if r["generation"] == 1 else None
            )
        assert caught.value.generation == 2 and trainer.generation == 2
        history = trainer.fit(2, progress=False)
        mean = trainer.population.mean.detach().clone()
    assert not [r for r in caplog.records if "was lost" in r.getMessage()]
    assert _strip(history) == _strip(undisturbed[0]) and torch.equal(mean, undisturbed[1])


def test_failed_generation_leaves_rng_population_optimizer_and_statistics_as_they_were(tmp_path):
    trainer = _trainer(tmp_path, workers=0, obs_probability=1.0)
    trainer.fit(1, progress=False)
    adam = lambda: torch.cat([s["exp_avg"] for s in trainer.optimizer.state_dict()["state"].values()])  # noqa: E731
    before = (trainer.rng.bit_generator.state, trainer.population.mean.clone(), trainer.obs_stats.state_dict(), adam())
    (tmp_path / "raise").touch()
    with pytest.raises(EvaluationError, match="simulator exploded"):
        trainer.step()
    after = (trainer.rng.bit_generator.state, trainer.population.mean, trainer.obs_stats.state_dict(), adam())
    assert before[0] == after[0] and torch.equal(before[1], after[1]) and torch.equal(before[3], after[3])
    assert all(np.array_equal(before[2][k], after[2][k]) for k in before[2])


DRIVER = textwrap.dedent(
    """
    import functools, sys
    from evoes import Trainer
    from evoes.strategies import StandardES
    from fault_envs import TriggeredFaultEnv

    env = functools.partial(TriggeredFaultEnv, triggers=sys.argv[1], length=5000, spin=0.002)
    trainer = Trainer(StandardES(population_size=4, sigma=0.1), env, workers=2, block_size=2)
    print("pids", *trainer.backend.pids(), flush=True)
    trainer.fit(1, progress=False)
    """
)


def _processes_with(marker: bytes) -> list[int]:
    """Live (not zombie) processes whose environment holds ``marker``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as environ:
                if marker not in environ.read():
                    continue
            with open(f"/proc/{entry}/stat") as stat:
                if stat.read().rsplit(")", 1)[1].split()[0] != "Z":
                    found.append(int(entry))
        except OSError:
            pass
    return found


def test_workers_exit_within_3_s_of_the_driver_being_killed_mid_block(tmp_path):
    marker = f"EVOES_TEST_RUN={uuid.uuid4().hex}"
    env = dict(
        os.environ,
        EVOES_TEST_RUN=marker.split("=")[1],
        PYTHONPATH=os.pathsep.join([os.path.dirname(__file__)] + sys.path),
    )
    driver = subprocess.Popen([sys.executable, "-c", DRIVER, str(tmp_path)], env=env, stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in driver.stdout.readline().split()[1:]]
        assert len(pids) == 2
        time.sleep(1.5)  # the workers are now in the middle of their 10-second episodes
        assert set(pids) <= set(_processes_with(marker.encode()))
        driver.kill()
        driver.wait()
        deadline = time.monotonic() + 3.0
        while _processes_with(marker.encode()) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _processes_with(marker.encode()) == []
    finally:
        driver.kill()
        driver.wait()
        for pid in _processes_with(marker.encode()):
            os.kill(pid, signal.SIGKILL)


SAVER = textwrap.dedent(
    """
    import json, os, random, signal, sys, time
    import torch
    from evoes import Trainer
    from evoes.strategies import MaxVar

    path, kills = sys.argv[1], int(sys.argv[2])
    trainer = Trainer(MaxVar(population_size=8, sigma=0.02), "evoes/HalfCheetah-v5", horizon=5, workers=0, seed=2,
                      noise_table_size=2**18)
    trainer.fit(1, progress=False)
    trainer.save(path)
    start = time.perf_counter()
    trainer.save(path)
    seconds = time.perf_counter() - start
    rng, generations, equal = random.Random(0), [], []
    for _ in range(kills):
        pid = os.fork()
        if pid == 0:  # a driver saving over and over, each save a different generation count
            try:
                while True:
                    trainer.generation += 1
                    trainer.save(path)
            finally:
                os._exit(0)
        time.sleep(rng.uniform(0.0, 3.0 * seconds))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        restored = Trainer.load(path, workers=0)
        generations.append(restored.generation)
        equal.append(torch.equal(restored.population.mean, trainer.population.mean))
    print(json.dumps({"save_seconds": seconds, "generations": generations, "equal": equal}))
    """
)


def test_driver_killed_while_saving_leaves_a_loadable_checkpoint(tmp_path):
    completed = subprocess.run(
        [sys.executable, "-c", SAVER, str(tmp_path / "ck.pt"), "24"], capture_output=True, text=True, timeout=300
    )
    assert completed.returncode == 0, completed.stderr[-3000:]
    report = json.loads(completed.stdout.strip().splitlines()[-1])
    assert len(report["generations"]) == 24 and all(report["equal"])
    assert all(g >= 1 for g in report["generations"])
