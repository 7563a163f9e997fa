from __future__ import annotations

import os
from pathlib import Path

import pytest

import manreg_core as mc

REPO = Path(__file__).resolve().parents[2]


def data_dir() -> Path:
    """The Crazyswarm CSV folder: $MANREG_DATA_DIR, else the copy bundled in tests/data."""
    env = os.environ.get("MANREG_DATA_DIR")
    return Path(env) if env else REPO / "tests" / "data" / "crazyswarm"


def rk4(vehicle, x, u, dt):
    """One classic Runge-Kutta step of the reduced model under a held input u."""
    f = lambda s: mc.reduced_dynamics(vehicle, s, u)  # noqa: E731
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.fixture(scope="session")
def crazyswarm_dir() -> Path:
    d = data_dir()
    if not d.is_dir():
        pytest.fail(f"Crazyswarm data folder not found: {d} (set MANREG_DATA_DIR)")
    return d
