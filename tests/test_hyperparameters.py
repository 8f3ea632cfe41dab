"""A strategy's hyperparameters are declared once; the constructor, its signature, ``hyperparameters()``,
the checkpoint's spec and the config schema are all read from that declaration."""

import inspect
import pydoc

import numpy as np
import pytest
import torch

from evoes import (
    GMM,
    NSRES,
    GMMSplit,
    MaxEnt,
    MaxVar,
    NoveltyES,
    QualityEvolvability,
    StandardES,
    Strategy,
    register_strategy,
)
from evoes.cli import config as configs
from evoes.checkpoint.by_name import build_strategy, strategy_spec
from evoes.strategies import STRATEGIES, Hyperparameter, Outcome

EXAMPLES = [
    StandardES(population_size=8, sigma=0.1),
    MaxVar(bc_normalizer="rank", lr=0.05),
    MaxEnt(kernel_std=0.5, kernel="authors", mirrored=False, population_size=5),
    NoveltyES(k=3, archive_samples=2, seed=4),
    NSRES(fitness_weight=0.2, adaptive=True, patience=3),
    QualityEvolvability(evolvability="maxent", weight=0.5, kernel_std=2.0),
    GMM(base="maxvar", components=3, population_size=12, sigma=0.05),
    GMM(base="maxent", components=2, kernel_std=0.3, optimizer="sgd"),
    GMMSplit(base="maxent", components=2, population_size=20, sigma=0.1),
]


@pytest.mark.parametrize("strategy", EXAMPLES, ids=lambda s: type(s).__name__)
def test_hyperparameters_rebuild_every_strategy_a_mixture_included(strategy):
    rebuilt = type(strategy)(**strategy.hyperparameters())
    assert rebuilt.hyperparameters() == strategy.hyperparameters() and repr(rebuilt) == repr(strategy)
    assert strategy_spec(build_strategy(strategy_spec(strategy))) == strategy_spec(strategy)


@pytest.mark.parametrize(
    "name", ["standard", "maxvar", "maxent", "gmm", "gmm-split", "novelty", "nsr", "quality-evolvability"]
)
def test_the_signature_help_and_config_schema_show_the_declared_rows(name):
    cls = STRATEGIES.get(name)
    signature = inspect.signature(cls)
    declared = {key: p for key, p in signature.parameters.items() if p.kind is p.KEYWORD_ONLY}
    assert declared.keys() == cls()._rows.keys() == cls().arguments().keys()
    assert all(p.default == cls._rows[key].default for key, p in declared.items())
    schema = configs.strategy_parameters(cls, {})
    assert set(declared) <= set(schema) and all(schema[key].annotation == declared[key].annotation for key in declared)
    assert f"{cls.__name__}{signature}" in pydoc.render_doc(cls, renderer=pydoc.plaintext)  # help(cls) shows them


@pytest.mark.parametrize(
    "name", ["standard", "maxvar", "maxent", "gmm", "gmm-split", "novelty", "nsr", "quality-evolvability"]
)
def test_help_explains_every_hyperparameter_in_a_sentence(name):
    cls = STRATEGIES.get(name)
    text = pydoc.render_doc(cls, renderer=pydoc.plaintext)
    section = text.split("Hyperparameters:", 1)[1]
    for key, row in cls._rows.items():
        assert len(row.__doc__.split()) >= 3, f"{cls.__name__}.{key} has no sentence"
        line = next(line for line in section.splitlines() if line.strip(" |").startswith(f"{key} ("))
        assert f"default {row.default!r}" in line and row.__doc__ in line
    assert text.count("Hyperparameters:") == 1


def test_a_subclass_lists_its_own_rows_once_beside_the_inherited_ones():
    class Wider(MaxEnt):
        """MaxEnt with a wider default kernel."""

        width = Hyperparameter(3, int, doc="how many kernels wide")

    assert Wider.__doc__.count("Hyperparameters:") == 1
    assert (
        "width (int, default 3): how many kernels wide" in Wider.__doc__
        and "kernel_std (float, default 1.0)" in Wider.__doc__
    )


@pytest.mark.parametrize(
    "make, hint",
    [
        (lambda: MaxEnt(pop_size=8), "did you mean 'population_size'?"),
        (lambda: MaxVar(learning_rate=0.1), "did you mean 'lr'?"),
        (lambda: StandardES(sigma_init=0.1), "did you mean 'sigma'?"),
        (lambda: GMM(base="maxent", kernel_sd=0.5), "did you mean 'kernel_std'"),
    ],
)
def test_a_misspelt_or_foreign_hyperparameter_gets_did_you_mean(make, hint):
    with pytest.raises(TypeError, match=f"unexpected keyword argument.*{hint}"):
        make()


def test_a_mixture_takes_its_shared_hyperparameters_from_its_base():
    gmm = GMM(base="maxent", components=3, population_size=12, sigma=0.05)
    assert (gmm.population_size, gmm.sigma, gmm.base.sigma, gmm.base.kernel_std) == (12, 0.05, 0.05, 1.0)
    assert gmm.hyperparameters()["base"] == "maxent" and gmm.hyperparameters()["kernel_std"] == 1.0
    spec = strategy_spec(gmm)  # the format checkpoints have always had: the base as a spec of its own
    assert (
        spec["hyperparameters"].keys() == {"base", "components"} and spec["hyperparameters"]["base"]["name"] == "maxent"
    )
    assert "**hyperparameters" in str(inspect.signature(GMM))
    assert {"kernel_std", "components", "base"} <= set(GMM.keywords({"base": "maxent"}))
    assert "kernel_std" not in GMM.keywords({}) and "bc_normalizer" in GMM.keywords({})


def test_a_new_declared_hyperparameter_is_a_constructor_config_and_checkpoint_argument_at_once(tmp_path):
    from evoes.util import validation

    class Tempered(MaxVar):
        temperature = Hyperparameter(1.0, float, validation.finite_positive)

    register_strategy("tempered-declared-test", Tempered, overwrite=True)
    try:
        assert Tempered(temperature=2, sigma=0.5).temperature == 2.0 and Tempered().temperature == 1.0
        with pytest.raises(ValueError, match="temperature must be positive"):
            Tempered(temperature=0.0)
        with pytest.raises(TypeError, match="temperature must be a real number"):
            Tempered(temperature=True)
        assert "temperature: float = 1.0" in str(inspect.signature(Tempered))
        assert strategy_spec(Tempered(temperature=3.0))["hyperparameters"]["temperature"] == 3.0
        assert configs.strategy_parameters(Tempered, {})["temperature"].annotation is float
    finally:
        STRATEGIES._items.pop("tempered-declared-test")


def test_a_strategy_with_an_init_of_its_own_gets_its_rows_from_its_signature_once():
    class OwnInit(StandardES):
        def __init__(self, *, keep: int = 100, **kwargs):
            super().__init__(**kwargs)
            self.keep = keep

    class Closed(StandardES):
        def __init__(self, scale=2.0):
            super().__init__(population_size=4)
            self.scale = scale

    assert list(OwnInit._rows)[-1] == "keep" and "population_size" in OwnInit._rows
    assert list(Closed._rows) == ["scale"]  # it passes nothing on, so its base's rows are not its arguments
    own = OwnInit(keep=3, sigma=0.5)
    assert own.arguments() == {**StandardES(sigma=0.5).arguments(), "keep": 3}
    assert Closed(scale=3.0).arguments() == {"scale": 3.0} and Closed().population_size == 4
    with pytest.raises(TypeError, match="unexpected keyword argument 'kept'"):
        OwnInit(kept=3)


@pytest.mark.parametrize(
    "make,message",
    [
        (lambda: NoveltyES(seed=True), "seed must be an integer"),
        (lambda: NoveltyES(seed=np.bool_(False)), "seed must be an integer"),
        (lambda: NoveltyES(k=True), "k must be an integer"),
        (lambda: NoveltyES(archive_samples=False), "archive_samples must be an integer"),
        (lambda: NSRES(patience=True), "patience must be an integer"),
        (lambda: NSRES(fitness_weight=True), "fitness_weight must be a real number"),
        (lambda: NSRES(weight_step=np.bool_(True)), "weight_step must be a real number"),
        (lambda: NSRES(adaptive=1), "adaptive must be True or False"),
        (lambda: QualityEvolvability(weight=True), "weight must be a real number"),
        (lambda: QualityEvolvability(kernel_std=False), "kernel_std must be a real number"),
        (lambda: QualityEvolvability(evolvability=1), "evolvability must be one of"),
        (lambda: GMM(components=True), "components must be an integer"),
        (lambda: MaxVar(population_size=np.bool_(True)), "population_size must be an integer"),
        (lambda: MaxVar(kernel_std=1.0), "unexpected keyword argument 'kernel_std'"),
    ],
)
def test_booleans_are_not_numbers_for_any_strategy(make, message):
    """Every strategy's arguments go through ``evoes.util.validation``: a wrong type is a TypeError, as for ``Trainer``."""
    with pytest.raises(TypeError, match=message):
        make()


def test_quality_evolvability_estimates_its_maxent_terms_kernel_memory():
    n, d = 10_000, 2
    quality = QualityEvolvability(evolvability="maxent", population_size=n)
    kernel = 4 * 8 * MaxEnt(population_size=n).block_rows(n) * n
    assert quality.loss_memory(n, d) == StandardES().loss_memory(n, d) + MaxEnt().loss_memory(n, d)
    assert quality.loss_memory(n, d) >= kernel > QualityEvolvability(population_size=n).loss_memory(n, d)


def test_parts_carry_their_update_and_state():
    """GMM's state is its base's; a strategy of several parts keeps each part's state under its name."""
    outcome = Outcome(torch.arange(8.0, dtype=torch.float64).reshape(4, 2), torch.zeros(4, dtype=torch.float64))
    gmm = GMM(base="novelty", population_size=4, components=2)
    gmm.update(outcome)
    assert gmm.state_dict()["archive"].shape == (1, 2) and torch.equal(gmm.state_dict()["archive"], gmm.base.archive)
    fresh = GMM(base="novelty", population_size=4, components=2)
    fresh.load_state_dict(gmm.state_dict())
    assert torch.equal(fresh.base.archive, gmm.base.archive)

    class Both(Strategy):
        parts = ("first", "second")

        def __post_init__(self):
            super().__post_init__()
            self.first, self.second = NoveltyES(population_size=4), MaxVar(population_size=4)

    both = Both(population_size=4)
    both.update(outcome)
    assert set(both.state_dict()) == {"first"} and both.loss_memory(4, 2) == 2 * MaxVar().loss_memory(4, 2)
    again = Both(population_size=4)
    again.load_state_dict(both.state_dict())
    assert torch.equal(again.first.archive, both.first.archive)
    with pytest.raises(ValueError, match="Both keeps no state, but was given \\['third'\\]"):
        again.load_state_dict({"third": {}})
