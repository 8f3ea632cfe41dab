"""Policies: flat parameter vectors with a batched forward pass.

Names resolve through a registry filled by ``register_policy`` and the ``evoes.policies``
entry-point group; checkpoints name a policy by it, with its constructor arguments.
"""

from evoes.util.validation import quoted
from evoes.util import user_code
from evoes.util import validation
from evoes.policies.base import Policy
from evoes.policies.constant import ConstantPolicy
from evoes.policies.mlp import LinearPolicy, MLPPolicy
from evoes.util.registry import Registry

POLICIES = Registry("evoes.policies", "policy")


def register_policy(name: str, cls: type, *, overwrite: bool = False) -> type:
    """Register a ``Policy`` class (built as ``cls(observation_space, action_space, **arguments)``)
    by name, so that ``Trainer(policy=name)`` and checkpoints can name it."""
    if not (isinstance(cls, type) and issubclass(cls, Policy)):
        raise TypeError(f"policy {name!r} must be a Policy subclass, got {cls!r}")
    return POLICIES.register(name, cls, overwrite=overwrite)


for _name, _cls in {"mlp": MLPPolicy, "linear": LinearPolicy, "constant": ConstantPolicy}.items():
    register_policy(_name, _cls)


def make_policy(policy, observation_space, action_space) -> Policy:
    """A ``Policy`` from a registered name (``mlp``, ``linear``, ``constant``), a class/factory or an instance."""
    if isinstance(policy, Policy):
        if policy.observation_space.shape != observation_space.shape:
            raise ValueError(
                f"policy expects observations of shape {policy.observation_space.shape}, env gives {observation_space.shape}"
            )
        if policy.action_space != action_space:
            raise ValueError(f"policy was built for action space {policy.action_space}, env has {action_space}")
        return policy
    if isinstance(policy, str):
        if policy not in POLICIES:
            raise validation.unknown("policy", policy, POLICIES.names())
        policy = POLICIES.get(policy)
    if isinstance(policy, type) and issubclass(policy, Policy):
        return policy(observation_space, action_space)
    if callable(policy):
        made = user_code.call("policy factory", policy, observation_space, action_space)
        if not isinstance(made, Policy):
            raise TypeError(
                f"policy factory {user_code.describe_callable(policy)} returned {quoted(made)} "
                f"({type(made).__name__}), not a Policy"
            )
        return made
    raise TypeError(
        f"policy must be a name, a Policy or a factory of (observation_space, action_space), got {policy!r}"
    )


__all__ = ["Policy", "ConstantPolicy", "MLPPolicy", "LinearPolicy", "POLICIES", "make_policy", "register_policy"]
