"""Benchmarks and paper-reproduction experiments for evoes (not installed with the package)."""
