"""Worker start-up: what a process worker imports before it is ready, and what a small run waits.

    python -m benchmarks run worker-startup [--repeats 3] [--baseline-tree DIR]

Each line is a JSON object. ``imports``: seconds for a fresh interpreter to import what a worker
runs (the rollout worker) and whether torch came with it, beside ``import torch`` alone (what a
worker paid when it imported torch). ``run``: seconds from ``Trainer(...)`` to the end of a
1-generation fit (population 8, horizon 20, ``workers=2``), start-up included, per env.
``--baseline-tree`` runs the same measures, alternately, on another checkout (its own
``.venv``), for a before/after ratio measured in the same run; without it the imports' baseline
is this tree's rollout code with torch imported first (what a worker imported before), and the
run has no baseline.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

from benchmarks.common import command_line, machine

IMPORTS = (
    "import sys, time; s = time.perf_counter(); {prelude}from evoes.backends.rollout_worker import RolloutWorker; "
    "print(time.perf_counter() - s, 'torch' in sys.modules)"
)
TORCH = "import time; s = time.perf_counter(); import torch; print(time.perf_counter() - s, True)"
RUN = """
import time, json, sys
s = time.perf_counter()
from evoes import MaxEnt, Trainer
trainer = Trainer(MaxEnt(population_size=8, sigma=0.02), sys.argv[1], workers=2, horizon=20)
trainer.fit(1, progress=False)
trainer.close()
print(time.perf_counter() - s)
"""
ENVS = ("Pendulum-v1", "evoes/HalfCheetah-v5")


def _python(tree: str | None) -> str:
    return sys.executable if tree is None else os.path.join(tree, ".venv", "bin", "python")


def _seconds(python: str, code: str, *args, cwd=None) -> list[str]:
    out = subprocess.run([python, "-c", code, *args], capture_output=True, text=True, cwd=cwd, check=True)
    return out.stdout.split()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks run worker-startup", description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--baseline-tree", default=None, help="another checkout with its own .venv, measured alternately"
    )
    args = parser.parse_args(argv)
    tree = args.baseline_tree
    baseline = {"python": _python(tree), "cwd": tree, "label": tree or "this tree, torch imported first"}
    common = {"command": command_line(), "machine": machine(), "repeats": args.repeats}
    imports = {"new": [], "baseline": [], "torch": []}
    for _ in range(args.repeats):
        imports["new"].append(_seconds(sys.executable, IMPORTS.format(prelude="")))
        prelude = "" if tree else "import torch; "
        imports["baseline"].append(_seconds(baseline["python"], IMPORTS.format(prelude=prelude), cwd=baseline["cwd"]))
        imports["torch"].append(_seconds(sys.executable, TORCH))
    median = {k: statistics.median(float(r[0]) for r in v) for k, v in imports.items()}
    print(
        json.dumps(
            {
                "benchmark": "worker-startup",
                "measure": "imports",
                "new_s": round(median["new"], 3),
                "new_imports_torch": imports["new"][0][1] == "True",
                "baseline_s": round(median["baseline"], 3),
                "baseline": baseline["label"],
                "import_torch_s": round(median["torch"], 3),
                "new_vs_baseline": round(median["new"] / median["baseline"], 3),
                **common,
            }
        )
    )
    for env_id in ENVS:
        new, old = [], []
        for _ in range(args.repeats):
            new.append(float(_seconds(sys.executable, RUN, env_id)[0]))
            if tree:
                old.append(float(_seconds(baseline["python"], RUN, env_id, cwd=baseline["cwd"])[0]))
        line = {
            "benchmark": "worker-startup",
            "measure": "run",
            "env": env_id,
            "population": 8,
            "horizon": 20,
            "workers": 2,
            "new_s": round(statistics.median(new), 3),
            **common,
        }
        if tree:
            line.update(
                baseline_s=round(statistics.median(old), 3),
                baseline=baseline["label"],
                new_vs_baseline=round(statistics.median(new) / statistics.median(old), 3),
            )
        print(json.dumps(line))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
