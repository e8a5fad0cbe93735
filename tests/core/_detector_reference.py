"""Detector configurations whose outputs are pinned in data/detector_reference.npz.

Run as a script to regenerate the file (only when a change of numerics is
intended): ``python3 tests/core/_detector_reference.py``.
"""

from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).with_name("data") / "detector_reference.npz"

CONFIGS = {
    "instant_constant": {},
    "ewma_constant": {"statistic": "ewma", "window": 20},
    "cusum_constant": {"statistic": "cusum", "drift": 0.25},
    "instant_adaptive": {"band": "adaptive"},
    "cusum_adaptive": {"statistic": "cusum", "drift": 0.5, "band": "adaptive"},
    "ewma_filters_block": {
        "statistic": "ewma", "window": 10, "min_alarm_duration": 3,
        "alarm_hold": 5, "calibration": "block_max", "block_length": 10,
        "false_alarm_rate": 0.05,
    },
    "candidates_groups": {"candidates": True, "groups": True, "washout": 7},
}


def data(n=600, seed=0):
    """Two inputs, two measured outputs (one dynamic), a bias fault record."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 2)).cumsum(axis=0) * 0.05 + rng.normal(size=(n, 2))
    y1 = u @ [1.0, -0.5] + 0.1 * rng.normal(size=n)
    y2 = np.tanh(u[:, 0]) + 0.3 * np.r_[0.0, u[:-1, 1]] + 0.05 * rng.normal(size=n)
    X = np.column_stack([u, y1, y2])
    X_test = X.copy()
    X_test[n // 2:, 2] += 0.4
    X_test[n // 3: n // 3 + 40, 3] -= 0.5
    groups = np.repeat(np.arange(6), n // 6)
    return X, X_test, groups


def make(name):
    from sklearn.linear_model import LinearRegression, Ridge

    from gmdh_sklearn import FaultDetector

    params = dict(CONFIGS[name])
    candidates = params.pop("candidates", False)
    use_groups = params.pop("groups", False)
    est = [LinearRegression(), Ridge(alpha=50.0)] if candidates else LinearRegression()
    det = FaultDetector(est, outputs={2: [0, 1], 3: [0, 1]}, **params)
    return det, use_groups


def outputs(name):
    X, X_test, groups = data()
    det, use_groups = make(name)
    g = groups if use_groups else None
    det.fit(X, groups=g)
    mon = det.monitor(X_test, groups=g)
    return {
        "scales": det.scales_,
        "centers": det.centers_,
        "statistic_thresholds": det.statistic_thresholds_,
        "oof_scores": det.oof_scores_,
        "statistics": mon.statistics,
        "bands": mon.bands[::50],
        "residual_alarms": mon.residual_alarms,
        "decision": det.decision_function(X_test, groups=g),
    }


if __name__ == "__main__":
    arrays = {
        f"{name}__{key}": value
        for name in CONFIGS
        for key, value in outputs(name).items()
    }
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)
    print(f"wrote {len(arrays)} arrays to {REFERENCE}")
