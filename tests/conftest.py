"""Shared fixtures. Tests on the real recordings in ../shared/data skip with a clear message when it is absent;
the small sample shipped in data/ is always there."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLE_DATA = REPO / "data"


def shared_data_dir() -> Path:
    """``$INDOORNAV_SHARED_DATA``, else ``shared/data`` beside the repository or beside its parent folder
    (a git worktree under ``wt/NAME`` sees the same ``shared/`` as the main checkout)."""
    env = os.environ.get("INDOORNAV_SHARED_DATA")
    if env:
        return Path(env)
    for base in (REPO.parent, REPO.parent.parent):
        if (base / "shared" / "data").is_dir():
            return base / "shared" / "data"
    return REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = shared_data_dir()
    if not d.is_dir():
        if os.environ.get("INDOORNAV_REQUIRE_SHARED_DATA") == "1":  # CI: the data must be there
            pytest.fail(f"shared real data not found at {d} and INDOORNAV_REQUIRE_SHARED_DATA=1")
        pytest.skip(f"shared real data not found at {d} (set INDOORNAV_SHARED_DATA to run these tests)")
    return d


@pytest.fixture(scope="session")
def sample_data() -> Path:
    return SAMPLE_DATA
