"""The driver's own work runs at one torch thread and gives the caller its thread count back."""

import numpy as np
import pytest
import torch

from evoes import AskTell, MaxVar, Trainer
from evoes.util.threads import driver_threads

ENV = "evoes/InterferencePattern-v0"


class CountsThreads(MaxVar):
    """MaxVar that notes the torch threads its loss ran at."""

    seen: list

    def loss(self, outcome, log_prob):
        type(self).seen.append(torch.get_num_threads())
        return super().loss(outcome, log_prob)


@pytest.fixture
def two_threads():
    previous = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(previous)


def test_a_trainer_generation_runs_at_one_thread_and_restores_the_callers(two_threads):
    CountsThreads.seen = []
    during = []
    trainer = Trainer(CountsThreads(population_size=8, sigma=0.5), ENV, init_params=[1.0], workers=0)
    trainer.fit(2, progress=False, callback=lambda t, record: during.append(torch.get_num_threads()))
    assert CountsThreads.seen == [1, 1]
    assert during == [2, 2] and torch.get_num_threads() == 2


def test_ask_tell_updates_at_one_thread_and_restores_the_callers(two_threads):
    CountsThreads.seen = []
    es = AskTell(CountsThreads(population_size=8, sigma=0.5), init_params=np.zeros(3))
    es.ask()
    assert torch.get_num_threads() == 2
    es.tell(bcs=np.arange(8.0).reshape(8, 1), fitness=np.zeros(8))
    assert CountsThreads.seen == [1] and torch.get_num_threads() == 2


def test_the_drivers_thread_count_does_not_change_the_run(monkeypatch):
    import evoes.util.threads

    means = []
    for threads in (1, 2):
        monkeypatch.setattr(evoes.util.threads, "DRIVER_THREADS", threads)
        CountsThreads.seen = []
        trainer = Trainer(CountsThreads(population_size=16, sigma=0.05), "evoes/HalfCheetah-v5", horizon=3, workers=0)
        trainer.fit(2, progress=False)
        assert CountsThreads.seen == [threads, threads]
        means.append(trainer.population.mean.detach().clone())
    assert torch.equal(means[0], means[1])


def test_driver_threads_restores_the_count_when_the_work_raises(two_threads):
    with pytest.raises(ZeroDivisionError):
        with driver_threads():
            assert torch.get_num_threads() == 1
            1 / 0
    assert torch.get_num_threads() == 2
