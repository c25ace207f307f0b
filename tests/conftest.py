"""Locating the real data samples in ``shared/data`` (tests that need them skip without), and
a Dask cluster of two worker processes for the experiment tests."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from distributed import Client, LocalCluster

PROJECT_ROOT = Path(__file__).resolve().parents[1]
REPORTED_PACKAGES = ("pytest", "hypothesis", "numpy", "numba", "torch", "dask")


def pytest_report_header() -> str:
    """The versions this environment resolved, so that a CI log shows what a new user gets."""
    from importlib.metadata import PackageNotFoundError, version

    def installed(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "not installed"

    return "resolved: " + ", ".join(f"{n} {installed(n)}" for n in REPORTED_PACKAGES)


def shared_data_dir() -> Path | None:
    """``$LOOKAROUND_SHARED_DATA`` if set, else ``<project root>/../shared/data``, if present."""
    candidates = [
        os.environ.get("LOOKAROUND_SHARED_DATA"),
        PROJECT_ROOT / ".." / "shared" / "data",
    ]
    for c in candidates:
        if c and (Path(c) / "README.md").is_file():
            return Path(c).resolve()
    return None


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real-data folder, or skip the test."""
    found = shared_data_dir()
    if found is None:
        pytest.skip("real data samples (../shared/data) are not available")
    return found


@pytest.fixture(scope="module")
def client():
    """A Client of a local cluster of two one-thread worker processes, per test module."""
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as connected,
    ):
        yield connected
