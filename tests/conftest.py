import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
BROAD_DIR = SHARED / "data" / "broad"


@pytest.fixture
def broad_dir():
    """The BROAD benchmark trials, which live outside the repository."""
    if not BROAD_DIR.is_dir():
        pytest.skip(f"BROAD benchmark data not found at {BROAD_DIR} (only present beside the project checkout)")
    return BROAD_DIR


os.environ.setdefault("MPLBACKEND", "Agg")
