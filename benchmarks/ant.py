"""Figure 2 and S2b: Ant, BC = final (x, y). ``python -m benchmarks run ant [--scale paper]``.

Default scale (2 cores, ~12 minutes for 3 seeds): population 80, horizon 200, 25 generations.
"""

from benchmarks import suite
from benchmarks.locomotion import main_for

ENV = "evoes/Ant-v5"
SCALES = {
    "default": suite.Scale(population=80, sigma=0.02, lr=0.01, l2=0.05, horizon=200, generations=25, seeds=3, distance=2.0),
    "paper": suite.Scale(**suite.PAPER, distance=10.0),
    "tiny": suite.Scale(population=8, sigma=0.02, lr=0.01, l2=0.05, horizon=10, generations=2, seeds=1, distance=0.05, workers=0),
}


def main(argv=None) -> int:
    return main_for("ant", ENV, True, SCALES, argv, __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
