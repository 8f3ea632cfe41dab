"""The CPUs and memory this process may use, and runs too large for them refused with the figure and
the limit before anything is allocated."""

import os

import pytest

from evoes import GMM, InsufficientMemoryError, MaxEnt, MaxVar, NoveltyES, QualityEvolvability, StandardES, Trainer
from evoes.run import resources
from refusals import raises, tiny

ENV = "evoes/InterferencePattern-v0"
CHEETAH = "evoes/HalfCheetah-v5"


def dense(strategy):
    """``strategy`` with MaxEnt's kernel computed whole (N×N), not in row blocks."""
    strategy.block_entries = None
    return strategy


@pytest.fixture
def sixteen_gib(monkeypatch):
    monkeypatch.setattr(resources, "available_memory", lambda: 16 * 2**30)


@pytest.mark.parametrize(
    "make,words",
    [
        (lambda: Trainer(MaxVar(population_size=10**9), ENV, workers=0), ["samples", "population_size"]),
        (lambda: Trainer(StandardES(population_size=10**10), ENV, workers=0), ["samples"]),
        (lambda: Trainer(dense(MaxEnt(population_size=10**5)), ENV, workers=0), ["update"]),
        (lambda: Trainer(tiny(), ENV, workers=10**5), ["100000 workers", "workers"]),
        (lambda: Trainer(tiny(), ENV, workers=0, noise_table_size=10**12), ["noise table", "noise_table_size"]),
        (lambda: Trainer(GMM(base=dense(MaxEnt(population_size=10**5)), components=2), ENV, workers=0), ["update"]),
    ],
)
def test_runs_that_cannot_fit_are_refused_with_the_figure_and_the_limit(sixteen_gib, make, words):
    error = raises(InsufficientMemoryError, make, "needs up to", "only 17.2 GB", *words)
    assert isinstance(error, MemoryError) and isinstance(error, ValueError)


def test_maxent_kernel_is_estimated_in_row_blocks_not_dense(sixteen_gib):
    n = 100_000
    strategy = MaxEnt(population_size=n)
    assert 8 * n * n > 16 * 2**30  # the dense kernel (80 GB) would not fit ...
    assert strategy.loss_memory(n, 1) < 8 * 1024 * n * 8  # ... its row blocks do
    Trainer(strategy, ENV, workers=0)


def test_available_cpus_follow_affinity_and_cgroup_quota(monkeypatch, tmp_path):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3, 4, 5})
    monkeypatch.setattr(resources, "_cgroup_paths", lambda controller: [])
    assert resources.available_cpus() == 6
    (tmp_path / "cpu.max").write_text("250000 100000\n")
    monkeypatch.setattr(resources, "_cgroup_paths", lambda controller: [str(tmp_path)])
    assert resources.available_cpus() == 3
    (tmp_path / "cpu.max").write_text("max 100000\n")
    assert resources.available_cpus() == 6
    os.remove(tmp_path / "cpu.max")
    (tmp_path / "cpu.cfs_quota_us").write_text("100000")
    (tmp_path / "cpu.cfs_period_us").write_text("100000")
    assert resources.available_cpus() == 1
    monkeypatch.setattr(resources, "available_cpus", lambda: 3)
    # workers start lazily: nothing is spawned here; 100 x 500 steps is a generation large enough for workers
    assert Trainer(tiny(population_size=100), "CartPole-v1").workers == 3


def test_available_memory_is_capped_by_the_cgroup(monkeypatch, tmp_path):
    (tmp_path / "memory.max").write_text(str(3 * 2**30))
    (tmp_path / "memory.current").write_text(str(2**30))
    monkeypatch.setattr(resources, "_cgroup_paths", lambda controller: [str(tmp_path)])
    assert resources.available_memory() == 2 * 2**30


@pytest.mark.parametrize(
    "make,words",
    [
        (lambda: Trainer(MaxEnt(population_size=10**8), ENV, workers=0), ["update", "population_size"]),
        (lambda: Trainer(MaxEnt(population_size=10**6), ENV, workers=0), ["update", "population_size"]),
        (
            lambda: Trainer(QualityEvolvability(evolvability="maxent", population_size=10**7), ENV, workers=0),
            ["update", "population_size"],
        ),
        (lambda: Trainer(GMM(base="maxent", population_size=10**7), ENV, workers=0), ["update", "population_size"]),
        (lambda: Trainer(NoveltyES(population_size=10**11), ENV, workers=0), ["samples", "population_size"]),
    ],
)
def test_populations_that_cannot_fit_on_this_machine_are_refused_before_allocating(monkeypatch, make, words):
    monkeypatch.setattr("evoes.run.trainer.NoiseTable", lambda *args: pytest.fail("the noise table was allocated"))
    raises(InsufficientMemoryError, make, "needs up to", *words)  # the machine's real available memory


@pytest.mark.parametrize(
    "make",
    [
        lambda: Trainer(tiny(), ENV, workers=0, block_size=10**10),
        lambda: Trainer(tiny(StandardES), CHEETAH, workers=0, block_size=10**6),
        lambda: Trainer(tiny(StandardES), CHEETAH, workers=4, block_size=10**5),
    ],
)
def test_a_block_size_too_large_is_refused_with_a_hint_naming_block_size(sixteen_gib, make):
    raises(InsufficientMemoryError, make, "lower block_size")
