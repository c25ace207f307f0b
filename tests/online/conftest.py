"""Fixtures shared by the online tests."""

from __future__ import annotations

import pytest

from lookaround.sim import CityConfig, RouteConfig, SimulationConfig, simulate
from lookaround.sim.traversal import write_simulated


@pytest.fixture(scope="session")
def runs(tmp_path_factory):
    """A simulated teach and repeat run in the Oxford layout (their noisy radar odometry in
    gt/radar_odometry.csv)."""
    config = SimulationConfig(
        seed=6,
        n_days=2,
        city=CityConfig(blocks_x=2, blocks_y=2),
        route=RouteConfig(n_edges=2, retrace_edges=0),
    )
    root = tmp_path_factory.mktemp("runs")
    return [write_simulated(d, root / d.name) for d in simulate(config)]
