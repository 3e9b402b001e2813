"""Shared fixtures. Tests on the real recordings in ../shared/data skip with a clear message when it is absent;
the small sample shipped in data/ is always there."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLE_DATA = REPO / "data"


def shared_data_dir() -> Path:
    """``$INDOORNAV_SHARED_DATA`` or ``../shared/data`` next to the repository."""
    env = os.environ.get("INDOORNAV_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = shared_data_dir()
    if not d.is_dir():
        pytest.skip(f"shared real data not found at {d} (set INDOORNAV_SHARED_DATA to run these tests)")
    return d


@pytest.fixture(scope="session")
def sample_data() -> Path:
    return SAMPLE_DATA
