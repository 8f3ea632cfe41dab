"""One parameter vector of a policy acting as the trainer's rollouts act, called as a function
(observation → action) or through stable-baselines3's ``predict`` (→ ``(action, None)``).

``Trainer.predict`` acts with the population's mean, ``evoes.load_policy`` returns an exported
one; both check the observation's shape and name the env the policy was trained on, so a wrong
env is refused in words rather than by numpy's reshape.
"""

import numpy as np

from evoes.util import validation
from evoes.rollouts.messages import ObservationNormalization


def component_index(population, component: int | None) -> int:
    """The mixture component whose centre is "the mean policy": ``component``, required (and
    checked) for a mixture of several, 0 for a Gaussian."""
    components = population.components
    if component is None:
        if components > 1:
            raise ValueError(
                f"the population is a mixture of {components} components: choose one with component= "
                f"(evoes export CHECKPOINT --component K), K from 0 to {components - 1}"
            )
        return 0
    component = validation.non_negative_int("component", component)
    if component >= components:
        raise ValueError(f"component must be in 0..{components - 1}, got {component!r}")
    return component


class MeanPolicy:
    """observation → action of ``params`` for ``policy``: the observation through
    ``normalization`` (its clip as float32, as an exported file keeps it), then ``policy.actor``'s
    forward, as in training. Takes one observation (``observation_shape``) or a batch
    (N, *observation_shape).

    Args:
        policy: the ``Policy`` the parameters are for.
        params: one parameter vector, (num_params,).
        normalization: the observation normalisation of the generation the parameters come from.
        env_id: the env the policy was trained on, named when an observation does not fit.
        source: what the policy is, for error messages.
    """

    def __init__(
        self,
        policy,
        params: np.ndarray,
        normalization: ObservationNormalization,
        env_id: str | None,
        source: str = "this policy",
    ):
        self.policy = policy
        self.params = np.asarray(params, dtype=np.float32)
        self.normalization = ObservationNormalization(
            normalization.mean, normalization.std, np.float32(normalization.clip)
        )
        self.env_id = env_id
        self.source = source
        self.observation_shape = tuple(int(d) for d in policy.observation_space.shape)
        self.obs_dim = int(np.prod(self.observation_shape))
        self.discrete = policy.discrete
        self.uses_observations = policy.uses_observations
        self._act = policy.actor(self.params[None, :], self.normalization)

    def _batch(self, observation) -> tuple[np.ndarray, bool]:
        """``observation`` as a (N, obs_dim) batch, and whether it was a single observation;
        ``ValueError`` naming both shapes and the env when it is neither."""
        x = np.asarray(observation, dtype=np.float32)
        shape = self.observation_shape
        if x.shape == shape or x.shape == (self.obs_dim,):
            return x.reshape(1, self.obs_dim), True
        if x.ndim >= 2 and x.shape[1:] in (shape, (self.obs_dim,)):
            return x.reshape(len(x), self.obs_dim), False
        trained = f"trained on {self.env_id}" if self.env_id else "trained on an env without an id"
        raise ValueError(
            f"{self.source} ({trained}) takes observations of shape {shape} or batches (N, {', '.join(map(str, shape))}), "
            f"got an array of shape {x.shape}: is this observation from the env it was trained on?"
        )

    def __call__(self, observation):
        """The action for one observation (an ``int`` for a Discrete space), or the batch's actions."""
        batch, single = self._batch(observation)
        actions = self._act(batch)
        if not single:
            return actions
        return int(actions[0]) if self.discrete else actions[0]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        """stable-baselines3's ``predict``: ``(actions, None)``, the actions an array for one
        observation or a batch. evoes policies keep no recurrent state and act deterministically
        whatever ``deterministic`` says (exploration is the population's, not the policy's);
        ``episode_start`` is accepted and unused."""
        validation.boolean("deterministic", deterministic)
        if state is not None:
            raise ValueError(f"{self.source} keeps no recurrent state: pass state=None, got {type(state).__name__}")
        batch, single = self._batch(observation)
        actions = np.asarray(self._act(batch))
        return (actions.reshape(actions.shape[1:]) if single else actions), None


def of_trainer(trainer, component: int | None = None) -> MeanPolicy:
    """``trainer``'s mean policy now (mixture ``component``'s centre), with its observation statistics."""
    k = component_index(trainer.population, component)
    return MeanPolicy(
        trainer.policy,
        np.asarray(trainer.population.centers()[k]),
        trainer.obs_stats.normalization(),
        trainer.env_id,
        source="the trainer's mean policy",
    )
