"""Figure 2 and S2b: Ant, BC = final (x, y). ``python -m benchmarks run ant [--scale paper] [--env evoes/Ant-fast-v0 | evoes/AntBullet-v0]``.

Default scale (2 cores, 24 minutes for 3 strategies x 3 seeds with the mujoco engine): population 80,
horizon 400, 20 generations, r = 4 (the earlier default's r = 2 at horizon 200, scaled with the
horizon); ``adaptation`` and ``gmm`` adapt or split for 12 generations.
"""

from benchmarks import suite
from benchmarks.locomotion import main_for

ENV = "evoes/Ant-v5"
#: The same Ant with MuJoCo's implicitfast integrator in place of RK4 (``--env evoes/Ant-fast-v0``).
FAST = "evoes/Ant-fast-v0"
#: PyBullet's Ant, the paper's simulator (``--env evoes/AntBullet-v0``, needs ``evoes[bullet]``): the
#: position is appended to PyBullet's observation unless ``--no-position``; only falls end an episode.
BULLET = "evoes/AntBullet-v0"
SCALES = {
    "default": suite.Scale(
        population=80,
        sigma=0.02,
        lr=0.01,
        l2=0.05,
        horizon=400,
        generations=20,
        seeds=3,
        distance=4.0,
        adapt_generations=12,
    ),
    "paper": suite.Scale(**suite.PAPER, distance=10.0),
    "tiny": suite.Scale(
        population=8,
        sigma=0.02,
        lr=0.01,
        l2=0.05,
        horizon=10,
        generations=2,
        seeds=1,
        distance=0.05,
        workers=0,
        final_samples=16,
    ),
}


def main(argv=None) -> int:
    return main_for("ant", ENV, True, SCALES, argv, __doc__, variants=(FAST, BULLET))


if __name__ == "__main__":
    raise SystemExit(main())
