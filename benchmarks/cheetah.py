"""Figure 1 and S2a: HalfCheetah, BC = final x. ``python -m benchmarks run cheetah [--scale paper]``.

Default scale (2 cores, ~10 minutes for 3 seeds): population 200, horizon 250, 30 generations.
"""

from benchmarks import suite
from benchmarks.locomotion import main_for

ENV = "evoes/HalfCheetah-v5"
SCALES = {
    "default": suite.Scale(population=200, sigma=0.02, lr=0.01, l2=0.05, horizon=250, generations=30, seeds=3, distance=5.0),
    "paper": suite.Scale(**suite.PAPER, distance=10.0),
    "tiny": suite.Scale(population=8, sigma=0.02, lr=0.01, l2=0.05, horizon=10, generations=2, seeds=1, distance=0.1, workers=0),
}


def main(argv=None) -> int:
    return main_for("cheetah", ENV, False, SCALES, argv, __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
