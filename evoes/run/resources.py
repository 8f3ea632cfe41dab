"""What this process may use (CPUs, memory) and what a run will allocate, checked before it starts."""

import math
import os
from dataclasses import dataclass

from evoes.util.errors import InsufficientMemoryError

GiB = 2**30

# A spawned worker's interpreter with numpy, torch, gymnasium and MuJoCo imported, before any
# env or parameters (a HalfCheetah worker peaks at ~300 MB RSS on Linux; counted low on purpose).
WORKER_BASELINE = 200 * 2**20
# Per sample on the driver: descriptors (offset, sign, component), env seed, record mask,
# fitness, length, log-density and its gradient, rank buffers: ~13 float64-sized values.
DRIVER_PER_SAMPLE = 13 * 8
# What the driver's first trainer allocates beside the parts counted: the env probe, MuJoCo's
# model, torch's and numpy's first-use buffers (measured 85-105 MB on HalfCheetah-v5, see
# benchmarks/memory.py --generation).
FIRST_USE = 128 * 2**20


def _cgroup_paths(controller: str) -> list[str]:
    """The cgroup directories (v2 unified, then v1 ``controller``) of this process, innermost first."""
    paths = []
    try:
        with open("/proc/self/cgroup") as file:
            lines = file.read().splitlines()
    except OSError:
        return paths
    for line in lines:
        _, controllers, path = line.split(":", 2)
        if controllers == "":
            roots = ["/sys/fs/cgroup", "/sys/fs/cgroup/unified"]
        elif controller in controllers.split(","):
            roots = [f"/sys/fs/cgroup/{controllers}", f"/sys/fs/cgroup/{controller}"]
        else:
            continue
        for root in roots:
            paths += [os.path.join(root, path.lstrip("/")), root]
    return [p for p in dict.fromkeys(paths) if os.path.isdir(p)]


def _read(path: str) -> str | None:
    try:
        with open(path) as file:
            return file.read().strip()
    except OSError:
        return None


def available_cpus() -> int:
    """CPUs this process may run on: its affinity mask, capped by a cgroup CPU quota (containers),
    so a container limited to 2 CPUs on a 64-core host gets 2 workers, not 64."""
    try:
        count = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        count = os.cpu_count() or 1
    for directory in _cgroup_paths("cpu"):
        quota = _read(os.path.join(directory, "cpu.max"))  # v2: "max 100000" or "200000 100000"
        if quota is not None:
            limit, _, period = quota.partition(" ")
            if limit != "max" and period:
                count = min(count, math.ceil(int(limit) / int(period)))
            continue
        quota, period = (
            _read(os.path.join(directory, "cpu.cfs_quota_us")),
            _read(os.path.join(directory, "cpu.cfs_period_us")),
        )
        if quota is not None and period and int(quota) > 0:
            count = min(count, math.ceil(int(quota) / int(period)))
    return max(count, 1)


def available_memory() -> int | None:
    """Bytes this process may still allocate: the kernel's MemAvailable, capped by the cgroup
    memory limit less its usage; ``None`` where neither can be read."""
    limits = []
    meminfo = _read("/proc/meminfo")
    if meminfo:
        for line in meminfo.splitlines():
            if line.startswith("MemAvailable:"):
                limits.append(int(line.split()[1]) * 1024)
    for directory in _cgroup_paths("memory"):
        for limit_file, usage_file in (
            ("memory.max", "memory.current"),
            ("memory.limit_in_bytes", "memory.usage_in_bytes"),
        ):
            limit, usage = _read(os.path.join(directory, limit_file)), _read(os.path.join(directory, usage_file))
            if limit and usage and limit.isdigit() and int(limit) < 2**60:
                limits.append(max(int(limit) - int(usage), 0))
    return min(limits) if limits else None


@dataclass
class MemoryEstimate:
    """Bytes a run allocates, by part, and by the argument that sizes them (``knobs``), an upper
    bound calibrated against measured peaks (benchmarks/memory.py --generation)."""

    parts: dict
    knobs: dict

    @property
    def total(self) -> int:
        return sum(self.parts.values())

    def describe(self) -> str:
        return ", ".join(f"{name} {_format(size)}" for name, size in self.parts.items() if size)

    def hint(self) -> str:
        """``"; lower block_size or population_size"``: the arguments sizing a tenth of the total or
        more, the largest first."""
        knobs = sorted((size, name) for name, size in self.knobs.items() if size >= self.total / 10)
        return "; lower " + " or ".join(name for _, name in reversed(knobs)) if knobs else ""


def estimate(
    *,
    population_size: int,
    bc_dim: int,
    num_params: int,
    components: int,
    noise_size: int,
    workers: int,
    block_size: int,
    update_bytes: int,
) -> MemoryEstimate:
    """What one generation allocates at most: the driver's per-sample arrays and BCs, the
    strategy's update (``update_bytes``, e.g. MaxEnt's kernel blocks), the driver's parameters with
    Adam's state and its noise table, and per evaluating process (each worker, or with
    ``workers=0`` the serial backend's worker in the driver) a block of parameter vectors, and per
    worker its own noise table and interpreter (the serial worker shares the driver's table: one
    table a process, ``NoiseTable``)."""
    n, p = population_size, num_params
    table, block = 4 * noise_size, 3 * 4 * block_size * p
    processes = max(workers, 1)
    samples = n * (DRIVER_PER_SAMPLE + 3 * 8 * bc_dim)
    return MemoryEstimate(
        {
            "samples": samples,
            "update": update_bytes,
            "parameters": components * p * 4 * 4 + 8 * p,
            "noise table": table,
            f"{workers} workers" if workers else "serial worker": processes * block
            + workers * (table + WORKER_BASELINE),
            "first use": FIRST_USE,
        },
        {
            "population_size": samples + update_bytes,
            "noise_table_size": (1 + workers) * table,
            "block_size": processes * block,
            "workers": workers * (WORKER_BASELINE + table),
            "the policy's size": components * p * 4 * 4 + 8 * p,
        },
    )


def ask_tell_estimate(
    *, population_size: int, num_params: int, components: int, noise_size: int, update_bytes: int
) -> MemoryEstimate:
    """What an ``AskTell`` allocates beside the BCs it is told: the per-sample arrays, the
    strategy's update, the parameters with Adam's state and the noise table (no workers: the
    caller evaluates)."""
    n, p = population_size, num_params
    parts = {
        "samples": n * DRIVER_PER_SAMPLE,
        "update": update_bytes,
        "parameters": components * p * 4 * 4 + 8 * p,
        "noise table": 4 * noise_size,
    }
    return MemoryEstimate(
        parts,
        {
            "population_size": parts["samples"] + update_bytes,
            "noise_table_size": parts["noise table"],
            "init_params": parts["parameters"],
        },
    )


def check_fits(estimate: MemoryEstimate) -> None:
    """Refuse a run whose estimate exceeds the memory available now, naming the arguments to lower."""
    limit = available_memory()
    if limit is not None and estimate.total > limit:
        raise InsufficientMemoryError(
            f"this run needs up to {_format(estimate.total)} ({estimate.describe()}) but only "
            f"{_format(limit)} of memory is available{estimate.hint()}"
        )


def _format(size: int) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if size >= scale:
            return f"{size / scale:,.1f} {unit}"
    return f"{size} B"
