"""Shared numpydoc text: parameter blocks that several estimators document.

A docstring line that holds nothing but a placeholder ``{name}`` is
replaced by the block ``DOCS[name]``, indented as the placeholder was;
:func:`fill_doc` does that when the module is imported, so ``help()``,
``pydoc`` and numpydoc/Sphinx all see the finished text. Only whole-line
placeholders are replaced: braces elsewhere (``{"iir", "narx"}`` in a type)
are left alone, and an unknown name is an error at import time.

Example::

    @fill_doc
    class MyEstimator:
        def predict(self, X, groups=None):
            '''Simulate.

            Parameters
            ----------
            {X_signals}
            {groups}
            '''
"""

import inspect
import re

#: The shared blocks, each a numpydoc parameter entry (name line, then its
#: description indented by four spaces).
DOCS = {
    "X_signals": """\
X : array-like of shape (n_samples, n_features)
    Signals, one column each; rows are consecutive time steps.""",
    "y_signals": """\
y : array-like of shape (n_samples,) or (n_samples, n_outputs)
    Measured output signal(s), row for row with ``X``.""",
    "groups": """\
groups : array-like of shape (n_samples,), default=None
    Experiment label of each row. Each run of equal consecutive labels is a
    separate sequence: the simulation restarts from rest at its first row
    (no state crosses a boundary). ``None``: one sequence.""",
    "sample_weight_score": """\
sample_weight : array-like of shape (n_samples,), default=None
    Weights of the samples in the R².""",
    "n_jobs": """\
n_jobs : int, default=None
    Parallel workers over chunks of candidate neurons (joblib; ``None``
    means 1 unless in a :func:`joblib.parallel_config` context). The
    fitted model does not depend on it.""",
    "verbose": """\
verbose : int, default=0
    Print one line per layer (candidates, kept, best criterion, time)
    when > 0.""",
}

_PLACEHOLDER = re.compile(r"^(?P<indent>[ \t]*)\{(?P<name>\w+)\}[ \t]*$", re.M)


def _fill(doc):
    def block(match):
        indent, name = match["indent"], match["name"]
        if name not in DOCS:
            raise KeyError(f"no shared docstring block {name!r} in DOCS")
        return "\n".join(indent + line if line else line for line in
                         DOCS[name].splitlines())

    return _PLACEHOLDER.sub(block, doc)


def fill_doc(obj):
    """Fill the ``{name}`` placeholder lines of a function's or class's docs.

    On a class, its own docstring and those of the functions it defines
    (methods, static and class methods) are filled.

    Parameters
    ----------
    obj : function or class

    Returns
    -------
    obj : function or class
        The same object, its docstrings filled.
    """
    targets = [obj]
    if inspect.isclass(obj):
        for member in vars(obj).values():
            func = getattr(member, "__func__", member)
            if inspect.isfunction(func):
                targets.append(func)
    for target in targets:
        if target.__doc__:
            target.__doc__ = _fill(inspect.cleandoc(target.__doc__))
    return obj
