"""Shared test fixtures, and the ``slow`` mark of the end-to-end tests.

``python3 -m pytest -m "not slow"`` is the quick loop; the default run (and CI)
runs everything.

Layout: ``tests/core/`` tests the estimators, kernels, metrics and plots;
``tests/damadics/`` the simulator, scenarios, benchmark and CLI; the files
here cut across both (bad input, property-based fuzzing, distributed runs,
the examples and the README).
"""

from pathlib import Path

import pytest

#: ``../shared`` beside the repository (read-only reference material; never copied in).
SHARED_DIR = Path(__file__).resolve().parents[1].parent / "shared"

#: Slow tests in modules that do not mark themselves: module -> (fixture or
#: test name, or None for every test; why it is slow).
_SLOW_BY_MODULE = {
    "test_examples.py": (None, "each example runs in a subprocess (imports, fits)"),
    "test_fuzz.py": (None, "hypothesis: 100 examples per entry point"),
    "test_cli.py": ("report", "the report fixture runs gmdh-damadics end to end"),
    "test_cli.py::": ("test_python_m_entry_point_help", "a subprocess"),
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        for key in (item.path.name, item.path.name + "::"):
            rule = _SLOW_BY_MODULE.get(key)
            if rule is not None and rule[0] in (None, item.name, *item.fixturenames):
                item.add_marker(pytest.mark.slow(reason=rule[1]))


@pytest.fixture(scope="session")
def shared_dir():
    """Path of the shared reference folder; skips the test when it is absent."""
    if not SHARED_DIR.is_dir():
        pytest.skip(f"shared reference folder {SHARED_DIR} is absent")
    return SHARED_DIR
