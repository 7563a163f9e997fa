from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def data_dir() -> Path:
    """The Crazyswarm CSV folder: $MANREG_DATA_DIR, else the copy bundled in tests/data."""
    env = os.environ.get("MANREG_DATA_DIR")
    return Path(env) if env else REPO / "tests" / "data" / "crazyswarm"


@pytest.fixture(scope="session")
def crazyswarm_dir() -> Path:
    d = data_dir()
    if not d.is_dir():
        pytest.fail(f"Crazyswarm data folder not found: {d} (set MANREG_DATA_DIR)")
    return d
