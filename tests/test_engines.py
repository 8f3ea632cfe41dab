"""The engines' checks on what an env returns while a block is rolled out."""

import numpy as np
import pytest

from evoes import EvaluationError, StandardES
from refusals import on_bad_env, raises, tiny

NAN, INF = float("nan"), float("inf")


@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")  # 1e300 into the float32 observations
@pytest.mark.parametrize(
    "fault,value",
    [
        ("obs", np.full(3, INF, np.float32)),
        ("obs", np.array([0.0, NAN, 0.0], np.float32)),
        ("obs", np.full(3, 1e300)),
        ("reset_obs", np.array([-INF, 0.0, 0.0], np.float32)),
    ],
)
def test_an_env_returning_non_finite_observations_is_named_not_the_fitness(fault, value):
    trainer = on_bad_env(tiny(StandardES), fault, value, obs_probability=1.0)
    trainer.fit(1, progress=False)
    error = raises(
        EvaluationError, lambda: trainer.fit(1, progress=False), "env BadEnv", "non-finite observation", "generation 1"
    )
    assert "fitness" not in str(error) and np.isfinite(trainer.obs_stats.snapshot()[0]).all()
