"""``Trainer.sample_behaviors``: the population's own samples, evaluated without touching training."""

import numpy as np
import pytest
import torch

from evoes import GMM, MaxEnt, MaxVar, Trainer

ENV = "evoes/InterferencePattern-v0"


def make(strategy=None, workers=0, **kwargs):
    strategy = strategy or MaxEnt(population_size=20, sigma=0.5, lr=0.05)
    return Trainer(strategy, ENV, init_params=[1.0], seed=5, workers=workers, block_size=4, **kwargs)


def strip(history):
    return [{k: v for k, v in r.items() if k not in ("seconds", "stopped_by")} for r in history]


@pytest.mark.parametrize("workers", [0, 2])
def test_a_fit_after_sampling_is_the_fit_without_it(workers):
    plain, sampled = make(workers=workers), make(workers=workers)
    with plain, sampled:
        plain.fit(2, progress=False)
        sampled.sample_behaviors(7)
        sampled.fit(2, progress=False)
        sampled.sample_behaviors(30, seed=3)
        plain.fit(1, progress=False)
        sampled.fit(1, progress=False)
        assert torch.equal(plain.population.mean, sampled.population.mean)
        assert strip(plain.history) == strip(sampled.history)
        assert plain.obs_stats.state_dict().keys() == sampled.obs_stats.state_dict().keys()
        for key, value in plain.obs_stats.state_dict().items():
            assert np.array_equal(value, sampled.obs_stats.state_dict()[key])
        assert plain.rng.bit_generator.state == sampled.rng.bit_generator.state


def test_shape_determinism_and_workers_do_not_matter():
    results = []
    for workers in (0, 2):
        with make(workers=workers) as trainer:
            trainer.fit(1, progress=False)
            results.append(
                (trainer.sample_behaviors(11), trainer.sample_behaviors(11), trainer.sample_behaviors(11, seed=1))
            )
    (a, b, c), (d, _, f) = results
    assert a.shape == (11, 1) and np.isfinite(a).all()
    assert np.array_equal(a, b) and np.array_equal(a, d) and np.array_equal(c, f)
    assert not np.array_equal(a, c)


def test_samples_spread_as_the_population_does():
    """The BCs are of perturbations of the current mean: their spread grows with σ."""
    narrow = make(MaxVar(population_size=20, sigma=0.05, lr=0.05)).sample_behaviors(400)
    wide = make(MaxVar(population_size=20, sigma=0.5, lr=0.05)).sample_behaviors(400)
    assert 0 < narrow.std() < wide.std()


def test_mixtures_give_each_sample_its_component():
    trainer = make(GMM(base="maxent", components=2, population_size=20, sigma=0.5, lr=0.05))
    bcs, component = trainer.sample_behaviors(40, components=True)
    assert bcs.shape == (40, 1) and component.shape == (40,)
    assert set(np.unique(component)) == {0, 1}


@pytest.mark.parametrize(
    "n, seed, error",
    [(0, None, ValueError), (2.5, None, TypeError), (True, None, TypeError), (4, -1, ValueError), (4, "1", TypeError)],
)
def test_bad_arguments_are_refused_by_name(n, seed, error):
    with pytest.raises(error, match="seed" if n == 4 else r"\bn\b"):
        make().sample_behaviors(n, seed=seed)


def test_a_number_of_samples_too_large_for_memory_is_refused_before_drawing(monkeypatch):
    from evoes import InsufficientMemoryError
    from evoes.run import resources

    trainer = make()
    monkeypatch.setattr(resources, "available_memory", lambda: 2**30)
    assert trainer.sample_behaviors(4).shape == (4, 1)
    with pytest.raises(InsufficientMemoryError, match="lower n"):
        trainer.sample_behaviors(10**9)
