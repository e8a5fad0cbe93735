"""The plant-data settings of ``gmdh-monitor fit`` and the detector they build.

Chosen for noisy, wandering measurements on the package's plant-like
simulator data (sensor noise of the real actuator, random set-point steps
and DGen sines): which settings keep their false-alarm rate on held-out
fault-free records and still catch a small sensor bias
(``benchmarks/bench_monitoring.py --defaults``, table in
``benchmarks/results/monitoring.md``).
"""

#: The residual models: degree-2 polynomial NARX networks with one fed-back
#: output, because degree-3 ones can be trapped in a saturated state on
#: held-out records with random set-point steps.
PLANT_NETWORK = {
    "neuron": "narx_auto",
    "degree": 2,
    "n_d": 1,
    "n_select": 4,
    "max_layers": 6,
    "p": 3,
    "admix_inputs": True,
}

#: The candidate structures over :data:`PLANT_NETWORK`; the detector keeps,
#: per residual, the one with the lowest out-of-fold free-run error. The
#: increment-form neurons (rate-limited, the fed-back output entering
#: linearly) stay near the data on held-out records where the polynomial one
#: is trapped in a saturated state after random set-point steps.
PLANT_CANDIDATES = (
    {},
    {"neuron": "narx_auto_increment", "alpha": 1e-5},
)

#: The detector: a CUSUM of small allowance accumulates a persistent shift
#: (a sensor bias) that no single noisy sample shows; the adaptive band
#: follows the operating point (the models' error is larger in transients);
#: thresholds 1.5 x the calibrated ones, because the out-of-fold tail of a
#: CUSUM over a few records is itself uncertain and the calibrated rate did
#: not hold on new records with little history.
PLANT_DETECTOR = {
    "statistic": "cusum",
    "drift": 0.25,
    "band": "adaptive",
    "calibration": "quantile",
    "false_alarm_rate": 0.001,
    "block_length": 600,
    "threshold_scale": 1.5,
    "alarm_hold": 1,
    "min_alarm_duration": 1,
    "washout": 60,
    "cv": 5,
}


def plant_detector(outputs, *, random_state=0, n_jobs=None, network=None,
                   candidates=PLANT_CANDIDATES, **detector_params):
    """The unfitted detector of ``gmdh-monitor fit`` for residual models.

    Parameters
    ----------
    outputs : dict
        ``{output: [inputs]}``, one residual per output.
    random_state : int, default=0
        Seeds the GMDH networks' data split.
    n_jobs : int or None, default=None
        Cross-validation folds fitted in parallel.
    network : dict or None, default=None
        :class:`~gmdh_sklearn.DynamicGMDHRegressor` parameters over
        :data:`PLANT_NETWORK`, for every candidate.
    candidates : sequence of dict, default=PLANT_CANDIDATES
        Parameters of each candidate structure over those; one entry (e.g.
        ``[{}]``) fits a single network per residual (half the fit time).
    **detector_params
        :class:`~gmdh_sklearn.FaultDetector` parameters over
        :data:`PLANT_DETECTOR`.

    Returns
    -------
    detector : FaultDetector
        Unfitted.

    Examples
    --------
    >>> from gmdh_sklearn.monitor_cli import plant_detector
    >>> det = plant_detector({"F": ["X", "P1"]}, band="constant")
    >>> det.statistic, det.drift, det.band, det.estimator[1].neuron
    ('cusum', 0.25, 'constant', 'narx_auto_increment')
    """
    from .. import DynamicGMDHRegressor, FaultDetector

    if not candidates:
        raise ValueError("candidates is empty; pass at least one, e.g. [{}].")
    base = {**PLANT_NETWORK, **(network or {})}
    models = [
        DynamicGMDHRegressor(**{**base, **c}, random_state=random_state)
        for c in candidates
    ]
    params = {**PLANT_DETECTOR, **detector_params}
    return FaultDetector(
        models if len(models) > 1 else models[0],
        outputs={str(k): [str(c) for c in v] for k, v in outputs.items()},
        n_jobs=n_jobs,
        **params,
    )
