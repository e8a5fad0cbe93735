"""Shared test fixtures."""

from pathlib import Path

import pytest

#: ``../shared`` beside the repository (read-only reference material; never copied in).
SHARED_DIR = Path(__file__).resolve().parents[1].parent / "shared"


@pytest.fixture(scope="session")
def shared_dir():
    """Path of the shared reference folder; skips the test when it is absent."""
    if not SHARED_DIR.is_dir():
        pytest.skip(f"shared reference folder {SHARED_DIR} is absent")
    return SHARED_DIR
