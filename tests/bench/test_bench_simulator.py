"""Simulator speed: one HDL-64E scan (64 x 2000 rays) and one OS-1-128 scan, one core.

Run: taskset -c 0 .venv/bin/python -m pytest tests/bench/test_bench_simulator.py --benchmark-only -q
"""

from __future__ import annotations

import pytest

from travkan_codegen.sim.lidar import simulate_points


@pytest.mark.benchmark(group="simulator")
@pytest.mark.parametrize("sensor,rays", [("hdl64", 64 * 2000), ("os128", 128 * 1024)])
def test_bench_simulate_one_scan(benchmark, sensor, rays):
    points, labels = benchmark(simulate_points, 0, 1, sensor)
    assert points.shape[0] == labels.shape[0] and 0.6 * rays < points.shape[0] < rays
