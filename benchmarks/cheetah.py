"""Figure 1 and S2a: HalfCheetah, BC = final x. ``python -m benchmarks run cheetah [--scale paper]``.

Default scale (2 cores, 33 minutes for 3 strategies x 3 seeds with the mujoco engine): population 200,
the paper's horizon 1,000, 15 generations; d = 20 (the earlier default's d = 5 at horizon 250, scaled
with the horizon).
"""

from benchmarks import suite
from benchmarks.locomotion import main_for

ENV = "evoes/HalfCheetah-v5"
SCALES = {
    "default": suite.Scale(population=200, sigma=0.02, lr=0.01, l2=0.05, horizon=1000, generations=15, seeds=3, distance=20.0),
    "paper": suite.Scale(**suite.PAPER, distance=10.0),
    "tiny": suite.Scale(population=8, sigma=0.02, lr=0.01, l2=0.05, horizon=10, generations=2, seeds=1, distance=0.1, workers=0,
                       final_samples=16),
}


def main(argv=None) -> int:
    return main_for("cheetah", ENV, False, SCALES, argv, __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
