"""Shared docstring blocks (gmdh_sklearn._docs) and docs that stand alone."""

import inspect
import re

import pytest

import gmdh_sklearn
from gmdh_sklearn import DynamicGMDHRegressor, GMDHRegressor
from gmdh_sklearn._docs import DOCS, fill_doc


def test_fill_doc_replaces_whole_line_placeholders_only():
    @fill_doc
    class Est:
        """Doc.

        Parameters
        ----------
        kind : {"a", "b"}
            A set in braces stays.
        {groups}
            One more line of the description.
        """

        def predict(self, X, groups=None):
            """Predict.

            Parameters
            ----------
            {X_signals}
            """

    doc = inspect.getdoc(Est)
    assert '{"a", "b"}' in doc and "{groups}" not in doc
    assert "default=None\n    Experiment label of each row" in doc
    assert "    One more line of the description." in doc
    assert DOCS["X_signals"] in inspect.getdoc(Est.predict)
    with pytest.raises(KeyError, match="no shared docstring block 'nope'"):
        fill_doc(type("E", (), {"__doc__": "x\n\n    {nope}\n"}))


@pytest.mark.parametrize("obj", [GMDHRegressor, DynamicGMDHRegressor,
                                 DynamicGMDHRegressor.predict,
                                 DynamicGMDHRegressor.score, GMDHRegressor.score])
def test_public_docs_are_filled(obj):
    doc = inspect.getdoc(obj)
    assert not re.search(r"^\s*\{\w+\}\s*$", doc, re.M)
    assert "X : array-like" in doc or "n_jobs : int" in doc


def test_core_docstrings_cite_papers_not_the_seed():
    # user-facing docs name the papers (References), not project-internal files
    for obj in (gmdh_sklearn, GMDHRegressor, DynamicGMDHRegressor):
        doc = inspect.getdoc(obj)
        assert "the seed" not in doc.lower() and "MODEL.md" not in doc
    assert "References" in inspect.getdoc(DynamicGMDHRegressor)
