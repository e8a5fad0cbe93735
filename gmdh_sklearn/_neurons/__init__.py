"""The neuron kinds, one package.

Modules, each importing only from those above it (no import circles):

``base``
    The contract of a kind (:class:`NeuronKind`), the registry of the
    estimators' ``neuron`` names (:func:`register_kind`, :func:`make_kind`)
    and the ridge convention every kind solves with.
``kernels``
    What every dynamic kind shares: sequence helpers (at rest at each
    sequence's first sample), poles, the compiled NARX step and trap probe.
``static``
    The static polynomial kinds of :class:`~gmdh_sklearn.GMDHRegressor`.
``filters``
    ``"iir"``, ``"iir_poly"``, ``"output_feedback"``,
    ``"output_feedback_poly"``, ``"activation_feedback"``: the filter
    neurons of Mrugalski, Arinton & Korbicz (2003).
``narx``
    ``"narx"``, ``"narx_linear"``, ``"narx_auto"``: polynomial NARX neurons.
``increment``, ``rational``
    The rate-limited and the rational forms of the NARX neuron
    (``"narx_increment"``, ``"narx_auto_increment"``, ``"narx_rational"``).

Each kind's parameters are its own (the estimator passes only those the
kind takes, :func:`make_kind`); the kinds register themselves on import.
"""

from .base import (
    KindSpec,
    NeuronKind,
    kind_names,
    kind_spec,
    make_kind,
    register_kind,
    ridge,
    ridge_solve,
    thread_map,
)

__all__ = [
    "KindSpec",
    "NeuronKind",
    "kind_names",
    "kind_spec",
    "make_kind",
    "register_kind",
    "ridge",
    "ridge_solve",
    "thread_map",
]
