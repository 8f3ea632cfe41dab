"""The driver-memory benchmark's smoke run: one JSON line per strategy, each from its own process."""

import json
import os
import subprocess
import sys

import pytest

from benchmarks import memory


def test_memory_benchmark_reports_a_strategy_against_dense_maxent(capsys):
    assert memory.main(["--population", "64", "--updates", "1", "--strategies", "maxent"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    assert [line["strategy"] for line in lines] == ["maxent"]
    for line in lines:
        assert line["meets_target"] and line["target_mb"] == 1500
        assert line["population"] == 64 and line["policy_params"] == 72198
        assert line["peak_rss_mb"] >= line["rss_before_mb"] > line["noise_table_mb"] > 0
        assert line["seconds_per_update"] > 0 and line["baseline_dense_maxent"]["peak_rss_mb"] > 0
        assert (
            abs(line["ratio_vs_dense_maxent"] - line["peak_rss_mb"] / line["baseline_dense_maxent"]["peak_rss_mb"])
            < 1e-3
        )


@pytest.mark.parametrize("strategy,population", [("standard", 1000), ("maxent", 1000), ("gmm", 200)])
def test_memory_estimate_is_an_upper_bound_within_one_and_a_half_of_a_measured_first_generation(strategy, population):
    """Measured in a fresh interpreter (benchmarks/memory.py's --generation child): the peak RSS
    over the RSS before the trainer, for its construction and first generation on HalfCheetah."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "benchmarks.memory",
            "--child",
            strategy,
            "--generation",
            "--population",
            str(population),
            "--horizon",
            "1",
        ],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    line = json.loads(done.stdout.strip().splitlines()[-1])
    assert line["measured_mb"] <= line["estimate_mb"] <= 1.5 * line["measured_mb"], line
