"""The paper's tasks as registered Gymnasium ids, with the behaviour, policy and horizon evoes uses.

==============================  ==================================================  ==========
id                              what                                                behaviour
==============================  ==================================================  ==========
evoes/InterferencePattern-v0    S1: one step, the action is x, BC f(x)              final_obs
evoes/HalfCheetah-v5            2-D locomotion: HalfCheetah-v5, position in inputs  final_x
evoes/Ant-v5                    3-D locomotion: Ant-v5, position in inputs, no      final_xy
                                contact forces; falls terminate the episode
evoes/Ant-fast-v0               evoes/Ant-v5 with MuJoCo's implicitfast integrator  final_xy
                                instead of RK4 (one model evaluation a substep, not
                                four); behaves differently from Ant-v5 (smaller
                                spread, earlier falls: results/RESULTS.md); not
                                the paper's simulator, nor is Ant-v5
evoes/SymmetricLine-v0          a mirror-symmetric 1-D locomotion check: a body     final_x
                                moved by its one leg's gait, 100 steps
evoes/HalfCheetahBullet-v0      PyBullet's HalfCheetahBulletEnv-v0 (the paper's     final_x
                                simulator), PyBullet's observation (no position;
                                ``position_in_observation=True`` appends x)
evoes/AntBullet-v0              PyBullet's AntBulletEnv-v0, PyBullet's observation  final_xy
                                (``position_in_observation=True`` appends x, y);
                                falls (torso below 0.26 m) terminate the episode
evoes/PointMaze-v0              gymnasium-robotics PointMaze_UMaze-v3, flattened    final_xy
evoes/AntMaze-v0                gymnasium-robotics AntMaze_UMaze-v5, flattened      final_xy
==============================  ==================================================  ==========

Locomotion runs 1,000 steps, as in the paper; an early termination ends the episode there and
its BC is the position at termination. HalfCheetah's and Ant's ``env_kwargs=
{"exclude_current_positions_from_observation": True}`` leave the absolute position out of the
inputs (PyBullet's observation, which the authors' code used, has none); the BCs read it from
``info`` all the same. The Bullet presets need the extra ``evoes[bullet]``
(``evoes.envs.bullet``); their 1,000 steps are 16.5 s of simulated time, MuJoCo's 50 s. ``Trainer.fit()`` with no budget trains a preset's
``generations``: the paper's 100 for locomotion, the S1 runs' 1,000 (MaxVar) and 3,000 (MaxEnt)
for the interference pattern, which starts from x = 1.0 (as the S1 runs do) and is evaluated in
the driver's process by default (a one-step rollout costs less than sending it to a worker).
"""

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Preset:
    """How evoes registers and runs one task when the user does not say otherwise.

    Attributes:
        entry_point: the env class, ``"module:Class"``, as ``gymnasium.register`` takes it.
        kwargs: the env constructor's keywords.
        max_episode_steps: Gymnasium's ``TimeLimit`` (None: none).
        behavior: the registered behaviour a run uses by default.
        policy: the policy a run uses by default (``"mlp"``, ``"linear"``, ``"constant"``).
        horizon: the episode cap a run uses by default (None: the env's own limit).
        description: one line for ``evoes envs`` and the docs.
        generations: ``fit()``'s default budget: the paper's generations.
        strategy_generations: the default budget per strategy name, where it differs.
        workers: worker processes by default (None: one per core); 0 where a rollout costs less
            than the transfer.
        init_params: the initial mean when neither ``init_params`` nor ``init_from`` is given
            (None: the policy's initialisation).
    """

    entry_point: str
    kwargs: dict = field(default_factory=dict)
    max_episode_steps: int | None = None
    behavior: str = "final_obs"
    policy: str = "mlp"
    horizon: int | None = None
    description: str = ""
    generations: int = 100
    strategy_generations: dict = field(default_factory=dict)
    workers: int | None = None
    init_params: tuple | None = None

    def default_generations(self, strategy_name: str) -> int:
        """``fit()``'s default budget for the strategy registered as ``strategy_name``."""
        return self.strategy_generations.get(strategy_name, self.generations)


PRESETS: dict[str, Preset] = {
    "evoes/InterferencePattern-v0": Preset(
        entry_point="evoes.envs.interference_pattern:InterferencePatternEnv",
        behavior="final_obs",
        policy="constant",
        horizon=1,
        description="S1: x is the action (constant policy), the BC is f(x) = 5 sin(x/5) sin(20x).",
        generations=1000,
        strategy_generations={"maxvar": 1000, "maxent": 3000},
        workers=0,
        init_params=(1.0,),
    ),
    "evoes/HalfCheetah-v5": Preset(
        entry_point="gymnasium.envs.mujoco.half_cheetah_v5:HalfCheetahEnv",
        kwargs={"exclude_current_positions_from_observation": False},
        max_episode_steps=1000,
        behavior="final_x",
        description="2-D locomotion (5.1): BC final x; inputs include the position.",
    ),
    "evoes/Ant-v5": Preset(
        entry_point="gymnasium.envs.mujoco.ant_v5:AntEnv",
        kwargs={"exclude_current_positions_from_observation": False, "include_cfrc_ext_in_observation": False},
        max_episode_steps=1000,
        behavior="final_xy",
        description="3-D locomotion (5.2): BC final (x, y); inputs include the position, no contact forces.",
    ),
    "evoes/Ant-fast-v0": Preset(
        entry_point="evoes.envs.variants:ant_with_integrator",
        kwargs={
            "integrator": "implicitfast",
            "exclude_current_positions_from_observation": False,
            "include_cfrc_ext_in_observation": False,
        },
        max_episode_steps=1000,
        behavior="final_xy",
        description="evoes/Ant-v5 with the implicitfast integrator in place of RK4: about 4x fewer model evaluations.",
    ),
    "evoes/SymmetricLine-v0": Preset(
        entry_point="evoes.envs.symmetric_line:SymmetricLineEnv",
        max_episode_steps=100,
        behavior="final_x",
        description="A body moved by a one-leg gait on a line: mirroring x, p and the leg action maps the task onto itself.",
        workers=0,
    ),
    "evoes/HalfCheetahBullet-v0": Preset(
        entry_point="evoes.envs.bullet:BulletLocomotionEnv",
        kwargs={"bullet_id": "HalfCheetahBulletEnv-v0"},
        max_episode_steps=1000,
        behavior="final_x",
        description="2-D locomotion (5.1) on PyBullet, the paper's simulator: BC final x; PyBullet's observation.",
    ),
    "evoes/AntBullet-v0": Preset(
        entry_point="evoes.envs.bullet:BulletLocomotionEnv",
        kwargs={"bullet_id": "AntBulletEnv-v0"},
        max_episode_steps=1000,
        behavior="final_xy",
        description="3-D locomotion (5.2) on PyBullet, the paper's simulator: BC final (x, y); PyBullet's observation.",
    ),
    "evoes/PointMaze-v0": Preset(
        entry_point="evoes.envs.wrappers:make_maze",
        kwargs={"maze_id": "PointMaze_UMaze-v3"},
        behavior="final_xy",
        description="PointMaze_UMaze-v3 with Dict observations flattened; BC final (x, y).",
    ),
    "evoes/AntMaze-v0": Preset(
        entry_point="evoes.envs.wrappers:make_maze",
        kwargs={"maze_id": "AntMaze_UMaze-v5"},
        behavior="final_xy",
        description="AntMaze_UMaze-v5 with Dict observations flattened; BC final (x, y).",
    ),
}


def preset_for(env_id: str | None) -> Preset | None:
    return PRESETS.get(env_id) if env_id else None
