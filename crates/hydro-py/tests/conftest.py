"""Shared fixtures of the hydro Python tests (mirroring the Rust modules)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import hydro

# The repository root (crates/hydro-py/tests -> ../../..), for the shipped
# scenario files and the `hydro` CLI that ./test.sh builds before pytest.
REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(autouse=True, scope="session")
def _headless_matplotlib() -> None:
    os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def paper() -> hydro.Scenario:
    """A fresh copy of the shipped paper scenario."""
    return hydro.Scenario.paper()


@pytest.fixture
def short() -> hydro.Scenario:
    """The paper scenario shortened to 0.5 s (5000 samples, 501 recorded)."""
    s = hydro.Scenario.paper()
    s.sim.duration_s = 0.5
    return s


def cli_binary() -> Path | None:
    """The release `hydro` binary (``HYDRO_CLI`` overrides), if built.

    When ``HYDRO_CLI`` is set (./test.sh sets it) the binary is required:
    a missing one fails the parity tests instead of skipping them."""
    env = os.environ.get("HYDRO_CLI")
    path = Path(env) if env else REPO / "target" / "release" / "hydro"
    if path.is_file() and os.access(path, os.X_OK):
        return path
    if env:
        pytest.fail(f"HYDRO_CLI={env} is not an executable file")
    return None
