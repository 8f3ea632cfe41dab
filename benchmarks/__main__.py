"""List and run the named experiments: ``python -m benchmarks list`` / ``python -m benchmarks run NAME``."""

import argparse
import importlib
import sys

EXPERIMENTS = {
    "interference": ("benchmarks.interference", "S1: MaxVar and MaxEnt on the interference pattern"),
    "cheetah": ("benchmarks.cheetah", "figure 1, S2a: Standard ES, MaxVar, MaxEnt on HalfCheetah (final x)"),
    "symmetry": (
        "benchmarks.symmetry",
        "a bug check for figure 1: MaxVar and MaxEnt on a mirror-symmetric 1-D task split evenly",
    ),
    "engine-agreement": (
        "benchmarks.engine_agreement",
        "a committed population re-evaluated sample by sample on the gymnasium and mujoco engines",
    ),
    "why-forward": (
        "benchmarks.why_forward",
        "why one mean falls short forwards: each condition's reach both ways against Standard ES trained that way, at equal generations",
    ),
    "reset-sensitivity": (
        "benchmarks.reset_sensitivity",
        "the same perturbations of a committed population from two start states: how much of final x is the reset's",
    ),
    "gradient-noise": (
        "benchmarks.gradient_noise",
        "independent gradients of a committed run's loss at its final mean: their agreement, and the population that makes it one half",
    ),
    "ant": ("benchmarks.ant", "figure 2, S2b: Standard ES, MaxVar, MaxEnt on Ant (final x, y)"),
    "ant-falls": (
        "benchmarks.ant_falls",
        "the committed Ant populations' samples: falls, slow walkers and the share per ring of radius",
    ),
    "adaptation": (
        "benchmarks.adaptation",
        "figures 3, S3, S4: Standard ES from pre-trained and random populations, and PPO",
    ),
    "gmm": ("benchmarks.gmm", "S5, S6: one component, vanilla two-component GMM, and a split of the trained component"),
    "throughput": (
        "benchmarks.throughput",
        "policy-steps/s of both engines on HalfCheetah and Ant against the physics ceiling and a naive loop",
    ),
    "bullet": (
        "benchmarks.bullet",
        "PyBullet's HalfCheetah and Ant (the paper's simulator) beside MuJoCo: env steps/s, a random-init population's final-x spread",
    ),
    "paper-simulator": (
        "benchmarks.paper_simulator",
        "Standard ES, MaxVar, MaxEnt on PyBullet's HalfCheetah in the authors' setting: forward ratio at equal generations",
    ),
    "instructions": (
        "benchmarks.instructions",
        "instructions per policy-step (callgrind) of physics, gym's env.step and both engines",
    ),
    "scaling": (
        "benchmarks.scaling",
        "policy-steps/s and efficiency at 1 to 16 workers beside the ceiling (the lent 16-core device)",
    ),
    "trajectory-cost": (
        "benchmarks.trajectory_cost",
        "µs per policy-step and memory of recording trajectories (max_x, obs+reward+info) against final_x, both engines",
    ),
    "worker-startup": (
        "benchmarks.worker_startup",
        "what a process worker imports before it is ready, and a 1-generation run with 2 workers, against a baseline",
    ),
    "memory": (
        "benchmarks.memory",
        "driver peak RSS of one update at population 10,000 (sample, log_prob, loss, backward, Adam)",
    ),
    "evolvability-search": (
        "benchmarks.evolvability_search",
        "Evolvability Search (Mengistu et al. 2016) against MaxVar and MaxEnt: env evaluations to 5π/2",
    ),
    "novelty": (
        "benchmarks.novelty",
        "NS-ES against Standard ES on a deceptive PointMaze: maze coverage after the same env steps",
    ),
    "threads": ("benchmarks.threads", "the driver's update at 1 and 2 torch threads, quiet or beside busy processes"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the experiments")
    run = sub.add_parser("run", help="run one experiment; other options (--help included) go to it", add_help=False)
    run.add_argument("name", choices=sorted(EXPERIMENTS))
    args, rest = parser.parse_known_args(argv)
    if args.command == "list":
        width = max(map(len, EXPERIMENTS))
        for name, (_, description) in EXPERIMENTS.items():
            print(f"{name:{width}s}  {description}")
        return 0
    return importlib.import_module(EXPERIMENTS[args.name][0]).main(rest)


if __name__ == "__main__":
    raise SystemExit(main())
