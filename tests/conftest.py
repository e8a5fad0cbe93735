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

#: Slow tests that their modules do not mark themselves: module -> rules
#: ``(what, why)``, where ``what`` is None (every test), a fixture or test
#: name, or a text in the parametrisation id (generated check suites).
_SLOW_BY_MODULE = {
    "test_examples.py": [(None, "each example runs in a subprocess (imports, fits)")],
    "test_fuzz.py": [(None, "hypothesis: 100 examples per entry point")],
    "test_cli.py": [
        ("report", "the report fixture runs gmdh-damadics end to end"),
        ("test_python_m_entry_point_help", "a subprocess"),
    ],
    "test_isolator.py": [
        ("fitted", "the fixture fits a detector and an isolator on faulty records"),
    ],
    "test_common.py": [
        ("n_d='auto'", "the system-identification setting grows a network per order"),
        ("estimator=[", "a candidate list: every check fits each candidate per fold"),
    ],
    "test_estimator_checks.py": [
        ("check_groups_reset", "fits a dynamic network on every split of a record"),
        ("check_bounded_output", "simulates long horizons of several networks"),
    ],
    "test_detector_reference.py": [
        ("adaptive", "fits the band's gradient boosting per residual"),
    ],
    "test_evaluation_glr_whitened.py": [
        ("test_detector_adaptive_center_takes_the_systematic_error_off",
         "fits a detector and its cross-fitted centres"),
    ],
    "test_monitor_cli.py": [
        ("test_follow_prints_the_alarms_of_the_batch_run",
         "runs gmdh-monitor run --follow on a growing file end to end"),
    ],
    "test_online.py": [
        ("test_narx_mlp_peer_is_streamed", "fits two MLP NARX peers"),
    ],
    "test_evaluation.py": [
        ("AdaptiveBand(estimator=LinearRegression())", "fits a band per block size"),
        ("test_fitted_detector_pickles_with_the_compiled_band",
         "fits a detector with an adaptive band"),
    ],
}


def _matches(item, what):
    ids = item.callspec.id if hasattr(item, "callspec") else ""
    return (
        what is None
        or what in item.fixturenames
        or what == item.originalname
        or (bool(ids) and what in ids)
    )


def pytest_collection_modifyitems(config, items):
    for item in items:
        for what, why in _SLOW_BY_MODULE.get(item.path.name, ()):
            if _matches(item, what):
                item.add_marker(pytest.mark.slow(reason=why))
                break


@pytest.fixture(scope="session")
def shared_dir():
    """Path of the shared reference folder; skips the test when it is absent."""
    if not SHARED_DIR.is_dir():
        pytest.skip(f"shared reference folder {SHARED_DIR} is absent")
    return SHARED_DIR
