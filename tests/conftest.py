"""Shared test fixtures, and the ``slow`` mark of the end-to-end tests.

``python3 -m pytest -m "not slow"`` is the quick loop; the default run (and CI)
runs everything.
"""

from pathlib import Path

import pytest

#: ``../shared`` beside the repository (read-only reference material; never copied in).
SHARED_DIR = Path(__file__).resolve().parents[1].parent / "shared"

#: Slow tests in modules that do not mark themselves: module -> (fixture or
#: None for every test, why it is slow).
_SLOW_BY_MODULE = {
    "test_examples.py": (None, "each example runs in a subprocess (imports, fits)"),
    "test_cli.py": ("report", "the report fixture runs gmdh-damadics end to end"),
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        rule = _SLOW_BY_MODULE.get(item.path.name)
        if rule is not None and (rule[0] is None or rule[0] in item.fixturenames):
            item.add_marker(pytest.mark.slow(reason=rule[1]))


@pytest.fixture(scope="session")
def shared_dir():
    """Path of the shared reference folder; skips the test when it is absent."""
    if not SHARED_DIR.is_dir():
        pytest.skip(f"shared reference folder {SHARED_DIR} is absent")
    return SHARED_DIR
