"""Tests of gmdh_sklearn.plotting and the DAMADICS detection-table display (Agg)."""

import matplotlib

matplotlib.use("Agg")

import ast
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gmdh_sklearn.damadics import DetectionTableDisplay
from gmdh_sklearn.damadics._tables import published_table2, table2
from gmdh_sklearn.plotting import ModelOutputDisplay, ResidualDisplay


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def test_model_output_display_draws_both_curves():
    t = np.arange(50.0)
    y = np.sin(t / 5)
    d = ModelOutputDisplay(t, y, y + 0.1, name="F").plot(title="fig 8")
    assert len(d.lines_) == 2
    np.testing.assert_allclose(d.lines_[0].get_ydata(), y)
    np.testing.assert_allclose(d.lines_[1].get_ydata(), y + 0.1)
    assert d.ax_.get_ylabel() == "F"
    assert d.ax_.get_title() == "fig 8"


def test_model_output_display_from_estimator_uses_index_as_time():
    from sklearn.linear_model import LinearRegression

    X = pd.DataFrame({"u": np.arange(20.0)}, index=np.arange(100.0, 120.0))
    y = pd.Series(2 * X["u"].to_numpy() + 1, name="out")
    est = LinearRegression().fit(X, y)
    d = ModelOutputDisplay.from_estimator(est, X, y)
    np.testing.assert_allclose(d.lines_[0].get_xdata(), np.arange(100.0, 120.0))
    np.testing.assert_allclose(d.lines_[1].get_ydata(), y, atol=1e-9)
    assert d.ax_.get_ylabel() == "out"


def test_model_output_display_rejects_length_mismatch():
    with pytest.raises(ValueError, match="expected 5"):
        ModelOutputDisplay(np.arange(5), np.zeros(5), np.zeros(4))


def test_residual_display_thresholds_and_windows():
    t = np.arange(100.0)
    r = pd.DataFrame(
        {"residual_F": np.r_[np.zeros(50), np.ones(50)], "residual_X": np.zeros(100)}
    )
    alarms = np.c_[t >= 55, np.zeros(100, bool)]
    d = ResidualDisplay(
        t,
        r,
        thresholds={"residual_F": 0.5, "residual_X": 0.2},
        alarms=alarms,
        fault_window=(50, 100),
    ).plot(title="f17")
    assert len(d.axes_) == 2
    ax_f = d.axes_[0]
    # residual line + two threshold lines
    ys = sorted(float(line.get_ydata()[0]) for line in ax_f.lines[1:])
    assert ys == [-0.5, 0.5]
    # fault window span + alarm shading on the first panel, only span on the second
    assert len(ax_f.patches) + len(ax_f.collections) >= 2
    assert len(d.axes_[1].collections) == 0
    assert d.axes_[0].get_title() == "f17"


def test_residual_display_errors():
    r = pd.DataFrame({"residual_F": np.zeros(10)})
    with pytest.raises(ValueError, match="not residual"):
        ResidualDisplay(np.arange(10), r, thresholds={"residual_Q": 1})
    with pytest.raises(ValueError, match="expected 10"):
        ResidualDisplay(np.arange(10), r, alarms=np.zeros(9, bool))
    with pytest.raises(ValueError, match="fault_window"):
        ResidualDisplay(np.arange(10), r, fault_window=(5, 1))
    with pytest.raises(ValueError, match="need 1 axes"):
        _, axes = plt.subplots(2, 1)
        ResidualDisplay(np.arange(10), r).plot(axes=axes)


def test_detection_table_display_heatmap_codes():
    ours = table2({("f18", "S"): "DM_F", ("f1", "B"): "DM_X", ("f14", "S"): "ND"})
    d = DetectionTableDisplay(ours, reference=published_table2()).plot()
    assert len(d.axes_) == 2
    img = d.axes_[0].images[0].get_array()
    rows = list(ours.index)
    assert img[rows.index("f18"), 0] == 1.0  # DM_F
    assert img[rows.index("f1"), 2] == 2.0  # DM_X
    assert img[rows.index("f14"), 0] == 0.0  # ND
    assert np.ma.is_masked(img[rows.index("f3"), 0])  # no scenario
    texts = {t.get_text() for t in d.axes_[1].texts}
    assert {"F", "X", "F,X", "ND"} <= texts


def test_detection_table_display_old_import_path_warns_and_still_works():
    from gmdh_sklearn import plotting

    with pytest.warns(FutureWarning, match="import it from gmdh_sklearn.damadics"):
        assert plotting.DetectionTableDisplay is DetectionTableDisplay
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        plotting.Nope  # noqa: B018


def test_generic_plotting_does_not_import_damadics():
    # Only the lazy forwarder may name the subpackage: no module-level import.
    from gmdh_sklearn import plotting

    tree = ast.parse(Path(plotting.__file__).read_text())
    imported = [n.module or "" for n in tree.body if isinstance(n, ast.ImportFrom)]
    plain = [n for n in tree.body if isinstance(n, ast.Import)]
    imported += [alias.name for n in plain for alias in n.names]
    assert imported and not [m for m in imported if "damadics" in m]


def test_detection_table_display_rejects_unknown_cells():
    bad = pd.DataFrame({"S": ["maybe"], "M": [""], "B": [""], "I": [""]}, index=["f1"])
    with pytest.raises(ValueError, match="unknown cells"):
        DetectionTableDisplay(bad)
    with pytest.raises(ValueError, match="lacks mode"):
        DetectionTableDisplay(pd.DataFrame({"S": ["ND"]}))


@settings(max_examples=10, deadline=None)
@given(n=st.integers(1, 40), k=st.integers(1, 3), scale=st.floats(1e-6, 1e6))
def test_residual_display_any_shape(n, k, scale):
    rng = np.random.default_rng(n)
    r = pd.DataFrame(
        rng.normal(size=(n, k)) * scale, columns=[f"residual_{i}" for i in range(k)]
    )
    d = ResidualDisplay(
        np.arange(n),
        r,
        thresholds=dict.fromkeys(r.columns, scale),
        alarms=rng.random((n, k)) > 0.5,
    ).plot()
    assert len(d.axes_) == k
    plt.close(d.figure_)


@pytest.mark.slow
def test_residual_display_draws_the_adaptive_band_of_the_detector():
    """With band="adaptive" the drawn band is FaultDetector.bands(), not a
    constant; a band array of the wrong length is a clear error."""
    from sklearn.linear_model import LinearRegression

    from gmdh_sklearn import FaultDetector

    rng = np.random.default_rng(0)
    u = rng.normal(size=3000)
    noisy = u > 0.5
    y = 2 * u + (0.01 + 0.2 * noisy) * rng.normal(size=3000)
    X = pd.DataFrame({"u": u, "y": y})
    det = FaultDetector(LinearRegression(), ["y"], band="adaptive", cv=3).fit(X)
    d = ResidualDisplay.from_detector(det, X.iloc[:500])
    lower, upper = (line.get_ydata() for line in d.axes_[0].lines[1:3])
    half = det.monitor(X.iloc[:500]).bands[:, 0]
    np.testing.assert_allclose(upper - lower, 2 * half)
    np.testing.assert_allclose(upper, det.centers_[0] + half)
    assert np.ptp(upper) > 0.5 * np.median(half)  # it does vary with u
    r = pd.DataFrame({"residual_F": np.zeros(10)})
    with pytest.raises(ValueError, match=r"shape \(9,\)"):
        ResidualDisplay(np.arange(10), r, thresholds={"residual_F": np.ones(9)})
    t = np.arange(10.0)
    d = ResidualDisplay(t, r, thresholds={"residual_F": 1 + t}).plot()
    np.testing.assert_allclose(d.axes_[0].lines[2].get_ydata(), 1 + t)
