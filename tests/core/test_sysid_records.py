"""The documented system-identification setting on the field's measured
records (``../shared/sysid/``; skipped when absent).

The first 20 000 estimation rows of each record only (the benchmark script
fits on all of them): the setting must still choose its order, fit and
beat, by far, both the defaults and a linear level of error.
"""

import numpy as np
import pandas as pd
import pytest

from gmdh_sklearn import DynamicGMDHRegressor

SETTING = {
    "neuron": "narx_linear", "n_d": "auto", "degree": 3, "headroom": 0.25,
    "max_layers": 1, "alpha": 1e-6,
}
WASHOUT = 50  # the benchmarks' rule: the first 50 test samples are not scored


def _record(shared_dir, name, est, test):
    path = shared_dir / "sysid" / name
    if not path.exists():
        pytest.skip(f"{path} is absent")
    d = pd.read_csv(path)
    u, y = d["u_V"].to_numpy(), d["y_V"].to_numpy()
    (a, b), (c, e) = est, test
    return u[a:b, None], y[a:b], u[c:e, None], y[c:e]


def _rms_mv(model, X, y):
    return float(np.sqrt(np.mean((model.predict(X) - y)[WASHOUT:] ** 2)) * 1e3)


@pytest.mark.slow(reason="fits the system-identification setting on 20 000 rows")
@pytest.mark.parametrize(
    "name, est, test, bar_mv, default_mv",
    [
        # the multisine test rows; at full length: 0.26 mV
        ("silverbox_SNLS80mV.csv.gz", (40650, 60650), (105712, 127400), 0.4, 6.0),
        # at full length: 8.49 mV
        ("wiener_hammerstein_2009.csv.gz", (5200, 25200), (105200, 184000),
         10.0, 150.0),
    ],
    ids=["silverbox", "wiener_hammerstein"],
)
def test_the_setting_chooses_order_10_and_fits_the_record(
    shared_dir, name, est, test, bar_mv, default_mv
):
    X, y, X_test, y_test = _record(shared_dir, name, est, test)
    model = DynamicGMDHRegressor(**SETTING).fit(X, y)
    crit = model.order_criteria_
    assert model.n_d_ == 10 and crit[10] == min(crit.values())
    assert _rms_mv(model, X_test, y_test) < bar_mv
    default = DynamicGMDHRegressor().fit(X, y)
    assert _rms_mv(default, X_test, y_test) > default_mv
