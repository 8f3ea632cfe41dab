"""Model variants: gymnasium's Ant with another integrator, and nothing else changed."""

import difflib

import pytest

import evoes.envs
from evoes.envs import variants


def test_the_fast_ant_model_differs_from_gymnasiums_only_in_the_integrator():
    env = evoes.envs.make_env("evoes/Ant-fast-v0")
    with open(variants.ANT_XML) as handle:
        original = handle.read().splitlines()
    with open(env.unwrapped.fullpath) as handle:
        fast = handle.read().splitlines()
    changed = [line for line in difflib.ndiff(original, fast) if line[:1] in "+-"]
    assert changed == [
        '-   <option integrator="RK4" timestep="0.01"/>',
        '+   <option integrator="implicitfast" timestep="0.01"/>',
    ]
    faithful = evoes.envs.make_env("evoes/Ant-v5")
    assert faithful.unwrapped.model.opt.integrator != env.unwrapped.model.opt.integrator
    assert faithful.observation_space == env.observation_space and faithful.action_space == env.action_space
    assert faithful.unwrapped.model.opt.timestep == env.unwrapped.model.opt.timestep


def test_the_model_file_is_written_once_and_named_by_its_contents():
    first = variants.model_file(variants.ANT_XML, "implicitfast")
    assert variants.model_file(variants.ANT_XML, "implicitfast") == first
    assert variants.model_file(variants.ANT_XML, "Euler") != first


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"integrator": "rk4"}, ValueError, "integrator must be one of"),
        ({"integrator": 3}, TypeError, "integrator"),
        ({"xml_file": "ant.xml"}, ValueError, "xml_file"),
    ],
)
def test_bad_variant_arguments_are_refused(kwargs, error, match):
    with pytest.raises(error, match=match):
        variants.ant_with_integrator(**kwargs)


def test_a_model_without_one_integrator_option_is_refused():
    with pytest.raises(ValueError, match="found 0"):
        variants.with_integrator("<mujoco><option timestep='0.01'/></mujoco>", "implicitfast")
