"""_BaseGMDH: what the static and the dynamic GMDH regressors share.

As scikit-learn's ``_BaseRidge`` serves ``Ridge``: the parameters both
estimators take, with one set of constraints that the subclasses extend
(``{**_BaseGMDH._parameter_constraints, ...}``), the split of the data
into a training and a selection part, the checks of ``output_range`` and of
``criterion="press"``, and :meth:`_BaseGMDH.summary`. Parameters are
validated here, once (``_fit_context``); the synthesis engine
(:mod:`gmdh_sklearn._synthesis`) trusts them.

Fitted attributes mean the same in both estimators: ``networks_`` (one
pruned network per output column), ``network_`` (the first),
``n_outputs_``, ``kind_`` (the neuron kind object), ``n_layers_`` (int:
layers of the first output's network; ``networks_[j].n_layers`` for the
others) and ``layer_criteria_`` (the first output's). The input scaling is
named for what it is: ``x_mean_`` / ``x_std_`` (standardisation, static) or
``x_center_`` / ``x_half_range_`` (the training range mapped to
``[-1, 1]``, dynamic).
"""

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ._synthesis import CRITERIA, SELECTIONS, grow_network


def store_params(estimator, params):
    """Set every constructor parameter of ``estimator``, untouched.

    The body of an ``__init__`` that only stores its arguments, as
    scikit-learn requires (no validation, no derived attributes):
    ``store_params(self, locals())``. The names come from the constructor's
    signature (``BaseEstimator._get_param_names``), so ``get_params`` and
    ``clone`` see exactly what was passed.
    """
    for name in type(estimator)._get_param_names():
        setattr(estimator, name, params[name])


class _BaseGMDH(RegressorMixin, BaseEstimator):
    """Base of :class:`GMDHRegressor` and :class:`DynamicGMDHRegressor`.

    Not for direct use. Subclasses define ``__init__``, ``fit``,
    ``predict`` and ``_parameter_constraints`` (extending this one).
    """

    _parameter_constraints: ClassVar[dict] = {
        "p": [Interval(Integral, 1, None, closed="left")],
        "validation_fraction": [Interval(Real, 0, 1, closed="neither")],
        "criterion": [StrOptions(set(CRITERIA))],
        "selection": [StrOptions(set(SELECTIONS))],
        "n_select": [Interval(Integral, 1, None, closed="left")],
        "max_layers": [Interval(Integral, 1, None, closed="left")],
        "tol": [Interval(Real, 0, None, closed="left")],
        "alpha": [Interval(Real, 0, None, closed="left")],
        "admix_inputs": ["boolean"],
        "output_range": [tuple, list],
        "n_jobs": [Integral, None],
        "verbose": ["verbose"],
        "random_state": ["random_state"],
    }

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags

    # ------------------------------------------------------------ checks
    def _check_output_range(self):
        """``output_range`` as two floats ``-1 < low < high < 1``."""
        try:
            lo, hi = (float(v) for v in self.output_range)
        except (TypeError, ValueError):
            lo, hi = np.nan, np.nan
        if not -1.0 < lo < hi < 1.0:
            raise ValueError(
                "output_range must be a pair (low, high) with -1 < low < high < 1, "
                "so that the inverse activation atanh stays finite, got "
                f"{self.output_range!r}; (-0.8, 0.8) is the usual choice"
            )
        return lo, hi

    def _check_criterion(self, kind):
        """``criterion="press"`` needs exact leave-one-out residuals."""
        if self.criterion == "press" and not kind.supports_press:
            raise ValueError(
                f"criterion='press' is not available for neuron={self.neuron!r} "
                "(no exact leave-one-out residuals); use criterion='regularity' "
                "or 'symmetric_regularity'"
            )

    # ------------------------------------------------------------- split
    def _split(self, sw, sequences, *, units=None, rng=None):
        """Least-squares weights of the training part and the selection weights.

        Parameters
        ----------
        sw : ndarray of shape (n_samples,)
            Sample weights.
        sequences : list of ndarray of int
            Rows of every sequence, in time order.
        units : ndarray of int, default=None
            With a single sequence only: a unit label per row of it (copies
            of a row share a label). The selection part is then drawn at
            random (``rng``) among the units until it holds
            ``validation_fraction`` of the sequence's weight, so that copies
            of a row fall in the same part and the split does not depend on
            the row order. ``None``: the selection part of every sequence is
            its last ``round(validation_fraction * length)`` rows.
        rng : RandomState, default=None
            Draws the units.

        Returns
        -------
        train_weight, select_weight : ndarray of shape (n_samples,)
            ``sw`` on the training part (zero on the selection part), and
            ``sw`` on the selection part (zero elsewhere). Every sequence of
            two or more rows (units) has at least one in each part.
        """
        select = np.zeros(sw.shape[0], dtype=bool)
        if units is not None:
            (rows,) = sequences
            n_units = int(units.max()) + 1
            rank = rng.permutation(n_units)[units]  # random order of the units
            cum = np.cumsum(np.bincount(rank, weights=sw[rows], minlength=n_units))
            n_sel = np.searchsorted(cum, self.validation_fraction * cum[-1], "right")
            n_sel = int(min(max(n_sel, 1), n_units - 1))
            select[rows[rank < n_sel]] = True
        else:
            for rows in sequences:
                n = len(rows)
                n_sel = min(max(round(self.validation_fraction * n), 1), n - 1)
                if n_sel > 0:
                    select[rows[n - n_sel :]] = True
        return np.where(select, 0.0, sw), np.where(select, sw, 0.0)

    # ------------------------------------------------------------ growth
    def _grow(self, Z, y, kind, train_weight, select_weight, *, segments=None,
              p=None, random_state=None, max_layers=None):
        """One network grown by the engine with this estimator's parameters.

        ``p`` defaults to ``self.p``, ``max_layers`` to ``self.max_layers``;
        ``random_state`` (default ``self.random_state``) seeds the ``"soft"``
        selection.
        """
        return grow_network(
            Z,
            y,
            kind,
            train_weight=train_weight,
            select_mask=select_weight,
            segments=segments,
            criterion=self.criterion,
            selection=self.selection,
            n_select=self.n_select,
            p=self.p if p is None else p,
            max_layers=self.max_layers if max_layers is None else max_layers,
            tol=self.tol,
            alpha=self.alpha,
            admix_inputs=self.admix_inputs,
            n_jobs=self.n_jobs,
            random_state=self.random_state if random_state is None else random_state,
            verbose=self.verbose,
        )

    # ----------------------------------------------------------- results
    def _set_network_attributes(self, networks):
        """The fitted attributes every GMDH regressor has (see module doc)."""
        for net in networks:
            net.grown = []  # the unpruned layers serve the fit only
        self.networks_ = networks
        self.network_ = networks[0]
        self.n_layers_ = self.network_.n_layers
        self.layer_criteria_ = np.asarray(self.network_.layer_criteria)

    def _input_names(self):
        """Names of the network's inputs (layer 0), by column: the features,
        then their delayed copies ``name(k-l)`` of a dynamic ``input_lags``."""
        names = getattr(self, "feature_names_in_", None)
        if names is None:
            names = [f"x{j}" for j in range(self.n_features_in_)]
        names = [str(name) for name in names]
        lags = range(1, getattr(self, "input_lags", 0) + 1)
        return names + [f"{name}(k-{lag})" for lag in lags for name in names]

    def summary(self):
        """Kept neurons of the pruned network(s), one row per neuron.

        Returns
        -------
        table : pandas.DataFrame
            Columns ``output`` (only for 2-D ``y``), ``layer``, ``neuron``
            (id ``L<layer>N<index>``), ``inputs`` (feature names or neuron
            ids), ``kind``, ``criterion`` (the neuron's external criterion),
            then the kind's description of the neuron: ``n_params`` and, for
            the static kinds, ``equation`` (in standardised units, inputs
            ``u1..uq`` in the order of ``inputs``) and ``coefficients``; for
            the dynamic kinds ``n_d``, the feedback coefficients ``a`` /
            ``c`` / ``d``, ``input_weights`` by input then lag, ``bias``,
            ``poles`` and ``max_pole_modulus`` (``degree`` where the kind
            has one).
        """
        check_is_fitted(self)
        names = self._input_names()
        rows = []
        for out, net in enumerate(self.networks_):
            for li, layer in enumerate(net.layers, start=1):
                for j in range(layer.n_neurons):
                    inputs = [
                        str(names[idx]) if src == 0 else f"L{src}N{idx}"
                        for src, idx in layer.sources[j]
                    ]
                    rows.append(
                        {
                            "output": out,
                            "layer": li,
                            "neuron": f"L{li}N{j}",
                            "inputs": ", ".join(inputs),
                            "kind": self.kind_.name,
                            "criterion": float(layer.criteria[j]),
                            **self.kind_.describe(layer.params[j], len(inputs)),
                        }
                    )
        table = pd.DataFrame(rows)
        return table.drop(columns="output") if self._y_1d else table
