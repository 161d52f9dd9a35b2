"""Shared by the benchmarks: a rate in ``extra_info`` from the measured mean."""
import pytest


@pytest.fixture
def rate(benchmark):
    """``rate(key, per_call)``: ``per_call / mean time`` in ``benchmark.extra_info[key]`` (a no-op under
    --benchmark-disable, where there are no stats); returns the rate, or None."""
    def record(key: str, per_call: float):
        if benchmark.stats is None:
            return None
        value = per_call / benchmark.stats.stats.mean
        benchmark.extra_info[key] = value
        return value
    return record
