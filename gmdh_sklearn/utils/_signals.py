"""Excitation signals for identification experiments."""

import numpy as np


def aprbs(n_samples, random_state=None, low=-1.0, high=1.0, hold=(5, 40)):
    """Amplitude-modulated pseudo-random binary sequence (random steps).

    The usual input for identifying a nonlinear dynamic plant: a level drawn
    uniformly from ``[low, high)`` held for a random number of samples drawn
    from ``[hold[0], hold[1])``, then the next level, and so on. Short holds
    excite the fast dynamics, long ones let the plant settle, and the many
    levels cover the static nonlinearity.

    Parameters
    ----------
    n_samples : int
        Length of the signal.
    random_state : int, numpy.random.Generator or None, default=None
        Seed, or a Generator whose stream is consumed (so several calls on
        one Generator give independent signals).
    low, high : float, default=-1.0, 1.0
        Range of the levels.
    hold : tuple of int, default=(5, 40)
        Range of the hold lengths in samples (high end excluded).

    Returns
    -------
    u : ndarray of shape (n_samples,)

    Examples
    --------
    >>> from gmdh_sklearn.utils import aprbs
    >>> u = aprbs(100, random_state=0)
    >>> u.shape, bool(abs(u).max() <= 1)
    ((100,), True)
    """
    n_samples = int(n_samples)
    if n_samples < 0:
        raise ValueError(f"n_samples must be >= 0, got {n_samples}")
    if not (1 <= hold[0] < hold[1]):
        raise ValueError(f"hold must be (min, max) with 1 <= min < max, got {hold!r}")
    rng = np.random.default_rng(random_state)
    out = np.empty(n_samples)
    k = 0
    while k < n_samples:
        h = int(rng.integers(*hold))
        out[k : k + h] = rng.uniform(low, high)
        k += h
    return out
