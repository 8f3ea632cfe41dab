"""Run configs: keys and types checked against the signatures, with errors naming file, key and fix."""

import inspect

import pytest
import yaml

from evoes import Strategy, register_strategy
from evoes.util import bounded_reads
from evoes.cli import config as configs
from evoes.cli import safe_yaml
from evoes.cli.config import ConfigError
from evoes.strategies import STRATEGIES

BASE = {
    "strategy": {"name": "maxvar", "population_size": 4, "sigma": 0.5},
    "env": "evoes/InterferencePattern-v0",
    "workers": 0,
    "generations": 1,
}


def write(tmp_path, config, name="run.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(config))
    return str(path)


def read(tmp_path, config, overrides=()):
    return configs.read(write(tmp_path, config), overrides)


def test_unknown_top_level_key_names_file_key_suggestion_and_allowed_keys(tmp_path):
    with pytest.raises(ConfigError) as error:
        read(tmp_path, {**BASE, "behaviour": "final_obs"})
    message = str(error.value)
    assert "run.yaml" in message and "'behaviour'" in message and "did you mean 'behavior'?" in message
    for key in ("generations", "checkpoint_every", "seed", "workers", "horizon", "backend", "engine"):
        assert key in message


def test_strategy_keys_follow_the_class_signatures(tmp_path):
    with pytest.raises(ConfigError, match=r"'strategy.kernel_sigma'.*did you mean 'kernel_std'\?.*population_size"):
        read(tmp_path, {**BASE, "strategy": {"name": "maxent", "kernel_sigma": 1.0}})
    maxent = configs.strategy_parameters(STRATEGIES.get("maxent"), {})
    assert {"kernel_std", "kernel", "bc_normalizer"} | set(inspect.signature(Strategy.__init__).parameters) - {
        "self"
    } <= set(maxent) | {"self"}
    # A mixture takes its own arguments plus those of the base strategy it names.
    with_maxent = configs.strategy_parameters(STRATEGIES.get("gmm"), {"base": "maxent"})
    with_maxvar = configs.strategy_parameters(STRATEGIES.get("gmm"), {"base": "maxvar"})
    assert {"components", "base", "kernel_std", "population_size"} <= set(with_maxent)
    assert "kernel_std" not in with_maxvar and "components" in with_maxvar


def test_a_new_strategy_argument_is_a_config_key_without_touching_the_cli(tmp_path):
    class Tempered(STRATEGIES.get("maxvar")):
        def __init__(self, *, temperature: float = 1.0, **kwargs):
            super().__init__(**kwargs)
            self.temperature = temperature

    register_strategy("tempered-test", Tempered, overwrite=True)
    config = read(tmp_path, {**BASE, "strategy": {"name": "tempered-test", "temperature": 2, "sigma": 0.5}})
    assert configs.build_trainer(config, "run.yaml").strategy.temperature == 2
    with pytest.raises(ConfigError, match=r"strategy.temperature must be a number, got 'hot'"):
        read(tmp_path, {**BASE, "strategy": {"name": "tempered-test", "temperature": "hot"}})


def test_wrong_types_are_refused_with_the_expected_type(tmp_path):
    with pytest.raises(ConfigError, match=r"run.yaml: strategy.population_size must be an integer, got 'eight'"):
        read(tmp_path, {**BASE, "strategy": {"name": "maxvar", "population_size": "eight"}})
    with pytest.raises(ConfigError, match=r"run.yaml: workers must be an integer or null, got 1.5"):
        read(tmp_path, {**BASE, "workers": 1.5})
    with pytest.raises(ConfigError, match=r"generations must be an integer"):
        read(tmp_path, {**BASE, "generations": "many"})
    # YAML 1.1 reads 1e-2 as a string; a number argument takes it as the number it spells.
    assert read(tmp_path, {**BASE, "strategy": {"name": "maxvar", "sigma": "1e-2"}})["strategy"]["sigma"] == 0.01


def test_unknown_names_list_the_known_ones(tmp_path):
    with pytest.raises(
        ConfigError, match=r"unknown strategy 'maxentt' \(did you mean 'maxent'\?\); known: gmm, gmm-split, maxent"
    ):
        read(tmp_path, {**BASE, "strategy": "maxentt"})
    with pytest.raises(
        ConfigError, match=r"unknown Gymnasium id 'evoes/HalfCheetah-v4' \(did you mean 'evoes/HalfCheetah-v5'\?\)"
    ):
        read(tmp_path, {**BASE, "env": "evoes/HalfCheetah-v4"})
    with pytest.raises(ConfigError, match=r"behavior: unknown behaviour 'final_z'.*final_x"):
        read(tmp_path, {**BASE, "behavior": "final_z"})
    with pytest.raises(ConfigError, match=r"strategy.fitness: unknown behaviour"):
        read(tmp_path, {**BASE, "strategy": {"name": "standard", "fitness": "distance"}})
    with pytest.raises(ConfigError, match=r"policy.name: unknown policy 'cnn'; known: constant, linear, mlp"):
        read(tmp_path, {**BASE, "policy": "cnn"})
    with pytest.raises(ConfigError, match=r"strategy is required"):
        read(tmp_path, {"env": "evoes/InterferencePattern-v0", "generations": 1})


def test_value_errors_of_the_constructors_name_the_file(tmp_path):
    config = read(tmp_path, {**BASE, "strategy": {"name": "maxent", "kernel": "cauchy"}})
    with pytest.raises(
        ConfigError, match=r"run.yaml: strategy: kernel must be one of 'gaussian', 'authors'; got 'cauchy'"
    ):
        configs.build_trainer(config, "run.yaml")


def test_overrides_reach_into_sections(tmp_path):
    config = read(
        tmp_path, BASE, ["strategy.sigma=0.25", "seed=3", "env.kwargs.bound=50", "policy=constant", "policy.init=2.0"]
    )
    assert config["strategy"]["sigma"] == 0.25 and config["seed"] == 3
    assert config["env"] == {"id": "evoes/InterferencePattern-v0", "kwargs": {"bound": 50}}
    trainer = configs.build_trainer(config, "run.yaml")
    assert trainer.population.mean.tolist() == [2.0] and trainer.env_kwargs == {"bound": 50}
    with pytest.raises(ConfigError, match="write key=value"):
        read(tmp_path, BASE, ["seed"])
    with pytest.raises(ConfigError, match=r"seed must be an integer, got 'x'"):
        read(tmp_path, BASE, ["seed=x"])


def test_policy_arguments_come_from_the_policy_class(tmp_path):
    config = read(tmp_path, {**BASE, "env": "CartPole-v1", "policy": {"name": "mlp", "hidden": [16]}})
    assert configs.build_trainer(config, "run.yaml").policy.hidden == (16,)
    with pytest.raises(ConfigError, match=r"unknown key 'policy.width'.*hidden, init_std"):
        read(tmp_path, {**BASE, "policy": {"name": "mlp", "width": 16}})


def test_backend_and_engine_reach_trainer_only_when_set(tmp_path):
    arguments = configs.trainer_arguments(read(tmp_path, BASE), "run.yaml")
    assert "backend" not in arguments and "engine" not in arguments
    config = read(tmp_path, {**BASE, "backend": "serial"})
    if "backend" in configs.trainer_parameters():
        assert configs.trainer_arguments(config, "run.yaml")["backend"] == "serial"
    else:
        with pytest.raises(
            ConfigError, match=r"run.yaml: backend: this version of evoes's Trainer takes no backend= argument"
        ):
            configs.trainer_arguments(config, "run.yaml")


def test_resolved_config_fills_in_the_defaults_and_reads_back(tmp_path):
    config = read(tmp_path, BASE)
    trainer = configs.build_trainer(config, "run.yaml")
    full = configs.resolved(config, trainer)
    assert full["strategy"]["lr"] == inspect.signature(Strategy.__init__).parameters["lr"].default
    assert full["policy"] == "constant" and full["behavior"] == "final_obs" and full["horizon"] == 1  # the preset's
    assert full["checkpoint_every"] == 1 and full["seed"] == 0
    path = tmp_path / "resolved.yaml"
    configs.write(full, path)
    assert configs.read(path) == configs.check(full, "resolved.yaml")


def test_anchors_aliases_and_merge_keys_still_read(tmp_path):
    text = (
        "defaults: &defaults {name: maxvar, population_size: 4, sigma: 0.5}\n"
        "strategy: {<<: *defaults, sigma: 0.25}\n"  # a merged key overridden: not a duplicate
        "env: evoes/InterferencePattern-v0\nworkers: 0\ngenerations: 1\n"
    )
    document = configs.load_yaml(text, "run.yaml")
    assert document["strategy"] == {"name": "maxvar", "population_size": 4, "sigma": 0.25}


def test_the_expanded_size_is_counted_with_aliases_and_bounded(monkeypatch):
    text = "a: &a [1, 2, 3]\nb: [*a, *a, *a, *a]\n"  # 1 + (1 + 1 + 3) + (1 + 1 + 4 * 4) = 24 nodes expanded
    monkeypatch.setattr(safe_yaml, "YAML_NODES", 24)
    assert configs.load_yaml(text, "x.yaml")["b"][3] == [1, 2, 3]
    monkeypatch.setattr(safe_yaml, "YAML_NODES", 23)
    with pytest.raises(ConfigError, match=r"x.yaml: its aliases expand to more than 23 values"):
        configs.load_yaml(text, "x.yaml")


def test_duplicate_keys_are_refused_at_any_depth_naming_the_key_and_line(tmp_path):
    for text, key, line in (
        ("a: 1\na: 2\n", "a", 2),
        ("s: {x: 1, y: {z: 1, z: 2}}\n", "z", 1),
        ("- {1: a, 1: b}\n", 1, 1),
    ):
        with pytest.raises(ConfigError, match=rf"c.yaml: the key {key!r} is given twice \(line {line}, "):
            configs.load_yaml(text, "c.yaml")


# -- bounds on what a config read reads and what its errors say ----------------------------------------
def test_a_config_is_read_up_to_a_bound(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="/dev/zero is larger than the 16 MiB a config may have"):
        configs.read("/dev/zero")
    monkeypatch.setattr(bounded_reads, "CONFIG_BYTES", 1000)
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump({**BASE, "init_params": [0.5] * 300}))
    with pytest.raises(ConfigError, match="long.yaml is larger than the 1,000 bytes a config may have"):
        configs.read(path)


ALIASED = (
    "&e ["
    + ", ".join(
        [
            "&d ["
            + ", ".join(
                [
                    "&c ["
                    + ", ".join(
                        ["&b [" + ", ".join(["&a [" + ", ".join(["xxxxxxxxxx"] * 8) + "]"] + ["*a"] * 7) + "]"]
                        + ["*b"] * 7
                    )
                    + "]"
                ]
                + ["*c"] * 7
            )
            + "]"
        ]
        + ["*d"] * 7
    )
    + "]"
)


@pytest.mark.parametrize(
    "body",
    [
        "strategy: *e\nenv: CartPole-v1",
        "strategy: maxvar\nenv: *e",
        "strategy: {name: maxvar, sigma: *e}\nenv: CartPole-v1",
        "strategy: maxvar\nenv: {id: CartPole-v1, kwargs: *e}",
        "strategy: maxvar\nenv: CartPole-v1\nhorizon: *e",
        "strategy: maxvar\nenv: CartPole-v1\npolicy: {name: mlp, hidden: *e}",
        "strategy: {name: *e}\nenv: CartPole-v1",
    ],
)
def test_an_error_quotes_a_few_hundred_characters_of_a_huge_value(tmp_path, body):
    """A 700-byte YAML whose aliases expand to 37k strings (a 450 kB repr): refused with its value
    quoted short."""
    path = tmp_path / "aliased.yaml"
    path.write_text(body.replace("*e", ALIASED, 1) + "\nworkers: 0\ngenerations: 1\n")
    with pytest.raises(ConfigError) as error:
        configs.build_trainer(configs.read(path), str(path))
    message = str(error.value)
    assert message.startswith(str(path)) and len(message) < 1000, message[:2000]


def test_validation_quotes_values_short():
    from evoes.util import validation

    with pytest.raises(TypeError) as error:
        validation.integer("n", "x" * 10**6)
    assert len(str(error.value)) < 300 and "xxx" in str(error.value)
    assert len(validation.quoted([[1] * 100] * 100)) <= 200 and len(validation.quoted("y" * 10**7)) <= 200
