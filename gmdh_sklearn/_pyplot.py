"""matplotlib's pyplot, imported on first use (matplotlib is the ``[plot]`` extra).

The generic displays (:mod:`gmdh_sklearn.plotting`) and the DAMADICS one
(:mod:`gmdh_sklearn.damadics`) both draw through :func:`pyplot`, so neither
imports the other.
"""


def pyplot():
    """``matplotlib.pyplot``, or an ImportError that says how to install it."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(
            "Plotting needs matplotlib: pip install 'gmdh-sklearn[plot]'."
        ) from exc
    return plt
