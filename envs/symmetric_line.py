"""A mirror-symmetric 1-D locomotion task: a body on a line that moves only by a gait of its one leg.

The first action sets the leg's position p in [-1, 1]; the second puts the foot down (> 0) or
lifts it. A leg that moves from p to p' with the foot down pushes the body by -step (p' - p), so
travelling takes an alternation of strokes and returns, as walking does. Mirroring (x, p, first
action) to (-x, -p, -first action) maps every trajectory onto another, the start is drawn
symmetrically about 0, and evoes' MLP initialisation is invariant under the same sign flips, so no
direction is easier: a check that a strategy's split between +x and -x comes from the task
(HalfCheetah's body is not symmetric), not from evoes.
"""

import gymnasium as gym
import numpy as np


class SymmetricLineEnv(gym.Env):
    """Observation (x, p); the reward is the body's displacement, the BC (``final_x``) the final x
    in ``info["x_position"]``."""

    metadata = {"render_modes": []}

    def __init__(self, step: float = 0.1, start_noise: float = 0.05):
        self.step_size, self.start_noise = step, start_noise
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-self.start_noise, self.start_noise, size=2)
        return self.state.copy(), {"x_position": self.state[0]}

    def step(self, action):
        target, foot = np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[:2], -1.0, 1.0)
        x, p = self.state
        moved = -self.step_size * (target - p) if foot > 0 else 0.0
        self.state = np.array([x + moved, target])
        return self.state.copy(), moved, False, False, {"x_position": x + moved}
