"""Shared numpydoc text: parameter blocks and references several docs use.

A docstring line that holds nothing but a placeholder ``{name}`` is
replaced by the block ``DOCS[name]``, indented as the placeholder was; a
reference line ``.. [1] {name}`` gets the citation ``DOCS[name]`` after its
label. :func:`fill_doc` does that for functions and classes when their
module is imported, :func:`fill_text` for a module's own ``__doc__``, so
``help()``, ``pydoc`` and numpydoc/Sphinx all see the finished text. Only
whole-line placeholders are replaced: braces elsewhere (``{"iir", "narx"}``
in a type) are left alone, and an unknown name is an error at import time.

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
    "input_features": """\
input_features : array-like of str, default=None
    Only validated against the names of the columns seen in ``fit``.""",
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
    # citations, for ``.. [n] {ref_...}`` lines of a References section
    "ref_mrugalski2003": """\
M. Mrugalski, E. Arinton, J. Korbicz, "Fault detection with dynamic GMDH
neural networks: application to the DAMADICS benchmark problem", Proc. 5th
IFAC Symposium SAFEPROCESS 2003, Washington D.C., pp. 969-974.""",
    "ref_dablib": """\
M. Bartyś, M. Syfert, "Using DAMADICS Actuator Benchmark Library (DABLib)",
help file v1.22, Warsaw University of Technology, 2002.""",
    "ref_bartys2006": """\
M. Bartyś, R. Patton, M. Syfert, S. de las Heras, J. Quevedo, "Introduction
to the DAMADICS actuator FDI benchmark study", Control Engineering Practice
14(6), 2006, pp. 577-596.""",
    "ref_ivakhnenko1971": """\
A. G. Ivakhnenko, "Polynomial theory of complex systems", IEEE Transactions
on Systems, Man, and Cybernetics SMC-1(4), 1971, pp. 364-378.""",
}



def _references(*names):
    """A numpydoc References section citing ``DOCS[name]`` as [1], [2], ..."""
    entries = []
    for i, name in enumerate(names, start=1):
        first, *rest = DOCS[name].splitlines()
        entries += [f".. [{i}] {first}", *("   " + line for line in rest)]
    return "\n".join(["References", "----------", *entries])


# the Parameters section of the many methods that take (X, groups) only
DOCS["parameters_X_groups"] = "\n".join(
    ["Parameters", "----------", DOCS["X_signals"], DOCS["groups"]]
)

# whole References sections that several docstrings share
DOCS["references_mrugalski2003"] = _references("ref_mrugalski2003")
DOCS["references_dablib_bartys2006"] = _references("ref_dablib", "ref_bartys2006")

_PLACEHOLDER = re.compile(
    r"^(?P<indent>[ \t]*)(?P<label>\.\. \[\w+\] )?\{(?P<name>\w+)\}[ \t]*$", re.M
)


def fill_text(doc):
    """``doc`` with its placeholder lines filled (see the module docstring).

    For a module's own docstring: ``__doc__ = fill_text(__doc__)``.
    """

    def block(match):
        indent, label, name = match["indent"], match["label"], match["name"]
        if name not in DOCS:
            raise KeyError(f"no shared docstring block {name!r} in DOCS")
        first, *rest = DOCS[name].splitlines()
        # a citation's continuation lines sit under its text, not its label
        more = indent + ("   " if label else "")
        return "\n".join(
            [indent + (label or "") + first, *(more + line for line in rest)]
        )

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
            target.__doc__ = fill_text(inspect.cleandoc(target.__doc__))
    return obj
