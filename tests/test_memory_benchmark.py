"""The driver-memory benchmark's smoke run: one JSON line per strategy, each from its own process."""

import json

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
        assert abs(line["ratio_vs_dense_maxent"] - line["peak_rss_mb"] / line["baseline_dense_maxent"]["peak_rss_mb"]) < 1e-3
