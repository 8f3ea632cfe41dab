"""Policies: flat parameter vectors with a batched forward pass."""

from evoes import validation

from evoes.policies.base import Policy
from evoes.policies.constant import ConstantPolicy
from evoes.policies.mlp import LinearPolicy, MLPPolicy

POLICIES = {"mlp": MLPPolicy, "linear": LinearPolicy, "constant": ConstantPolicy}


def make_policy(policy, observation_space, action_space) -> Policy:
    """A ``Policy`` from a name (``mlp``, ``linear``, ``constant``), a class/factory or an instance."""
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
            raise validation.unknown("policy", policy, POLICIES)
        policy = POLICIES[policy]
    if callable(policy):
        return policy(observation_space, action_space)
    raise TypeError(f"policy must be a name, a Policy or a factory of (observation_space, action_space), got {policy!r}")


__all__ = ["Policy", "ConstantPolicy", "MLPPolicy", "LinearPolicy", "POLICIES", "make_policy"]
