"""Figure 1 and S2a: HalfCheetah, BC = final x. ``python -m benchmarks run cheetah [--scale paper]``.

Default scale (2 cores, about 55 minutes for 3 strategies x 3 seeds with the mujoco engine on a
quiet machine): population 200, the paper's horizon 1,000, 60 generations (the shares of samples
beyond +d and -d settled by generation 36 in the L2 comparison below), d = 20, 2,000 evaluated
samples of each final population.

L2 (Adam's coupled weight decay) is 0.005, the default of the authors' published code
(uber-research/Evolvability-ES, ``--l2-coeff``); the paper's tables give 0.05, which
``--scale paper`` keeps. On MaxEnt seed 0 (60 generations) 0.005 balanced the two directions
better (shares beyond +d / -d of the 2,000 final samples 0.49 / 0.48 against 0.34 / 0.58; of the
last 10 generations' training samples 0.43 / 0.53 against 0.39 / 0.55). Neither reached farther
both ways: the final samples of 0.05 reached farther forwards (102 m against 94 m), those of 0.005
farther backwards (-248 m against -241 m). ``results/cheetah-l2-*``, made with ``--strategies
maxent --seeds 1 --generations 60 --l2 {0.005,0.05}``; ``python -m benchmarks.results_numbers``
recomputes these.
"""

from benchmarks import suite
from benchmarks.locomotion import main_for

ENV = "evoes/HalfCheetah-v5"
SCALES = {
    "default": suite.Scale(
        population=200, sigma=0.02, lr=0.01, l2=0.005, horizon=1000, generations=60, seeds=3, distance=20.0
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
        distance=0.1,
        workers=0,
        final_samples=16,
    ),
}


def main(argv=None) -> int:
    return main_for("cheetah", ENV, False, SCALES, argv, __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
