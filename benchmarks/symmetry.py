"""A bug check for figure 1's unequal directions: MaxVar and MaxEnt on a mirror-symmetric 1-D
locomotion task (``evoes/SymmetricLine-v0``), where no direction is easier, so the shares of
samples beyond +d and -d should be equal within seed noise. ``python -m benchmarks run symmetry``.

Default scale: population 100, 100 steps, 30 generations, 3 seeds, HalfCheetah's σ 0.02, lr 0.01
and L2 0.005, d = 2 (a fifth of the farthest a gait reaches in 100 steps, 10), 500 evaluated
samples of each final population; about 2 minutes a run on a busy 2-core machine.
"""

from benchmarks import suite
from benchmarks.locomotion import main_for

ENV = "evoes/SymmetricLine-v0"
SCALES = {
    "default": suite.Scale(
        population=100,
        sigma=0.02,
        lr=0.01,
        l2=0.005,
        horizon=100,
        generations=30,
        seeds=3,
        distance=2.0,
        final_samples=500,
    ),
    "tiny": suite.Scale(
        population=8,
        sigma=0.02,
        lr=0.01,
        l2=0.005,
        horizon=10,
        generations=2,
        seeds=1,
        distance=0.01,
        workers=0,
        final_samples=16,
    ),
}


def main(argv=None) -> int:
    return main_for("symmetry", ENV, False, SCALES, argv, __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
