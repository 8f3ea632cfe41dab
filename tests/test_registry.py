"""Registering strategies, policies and behaviours: bad names and switches are refused."""

import pytest

import evoes
from evoes import MaxVar
from evoes.policies import MLPPolicy
from refusals import raises


REGISTER_CASES = [
    (lambda: evoes.register_strategy(3, MaxVar), TypeError, "strategy name"),
    (lambda: evoes.register_strategy("", MaxVar), ValueError, "strategy name"),
    (lambda: evoes.register_strategy("x-test", MaxVar, overwrite="yes"), TypeError, "overwrite"),
    (lambda: evoes.register_strategy("x-test", MaxVar()), TypeError, "Strategy subclass"),
    (lambda: evoes.register_strategy("x-test", print), TypeError, "Strategy subclass"),
    (lambda: evoes.register_policy(None, MLPPolicy), TypeError, "policy name"),
    (lambda: evoes.register_policy("x-test", MLPPolicy, overwrite=1), TypeError, "overwrite"),
    (lambda: evoes.register_behavior(b"x", lambda episode: 0.0), TypeError, "behaviour name"),
]


@pytest.mark.parametrize("call,error,words", REGISTER_CASES)
def test_registering_under_a_bad_name_or_switch_is_refused(call, error, words):
    raises(error, call, words)
