"""What the tests of refused input share: a ``pytest.raises`` that also checks the message's words,
a strategy of four samples, and a cheap trainer on ``helpers.BadEnv``."""

import pytest

from evoes import MaxVar, Trainer
from helpers import BadEnv

NOT_BOOLS = ["no", "yes", "True", 1, 0, None, 1.0, [True]]


def tiny(cls=MaxVar, **kwargs):
    return cls(**{"population_size": 4, "sigma": 0.1, "lr": 0.05, **kwargs})


def bad_env(fault=None, value=None):
    return lambda: BadEnv(fault, value)


def on_bad_env(strategy, fault=None, value=None, **kwargs):
    """A trainer on ``BadEnv`` with a linear policy and a small noise table: cheap to build."""
    return Trainer(strategy, bad_env(fault, value), policy="linear", noise_table_size=2**14, **{"workers": 0, **kwargs})


def raises(error, call, *words):
    with pytest.raises(error) as info:
        call()
    message = str(info.value)
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    return info.value
