"""Residual specs (``F=X,P1,P2,T1``) and the optional TOML settings file.

A settings file (Python 3.11+, or the ``tomli`` package on 3.10)::

    time = "time"            # the time column
    gap_factor = 3.0         # a step > 3 x the median step cuts the record

    [residuals]              # output = its model's inputs
    F = ["X", "P1", "P2", "T1"]
    X = ["CV", "P1", "P2", "T1"]

    [detector]               # FaultDetector parameters
    statistic = "cusum"

    [network]                # DynamicGMDHRegressor parameters
    degree = 2
"""

from pathlib import Path

from ._data import InputError

CONFIG_KEYS = {"time", "gap_factor", "residuals", "detector", "network"}


def parse_residual(spec):
    """``"F=X,P1,P2,T1"`` -> ``("F", ["X", "P1", "P2", "T1"])``."""
    output, sep, inputs = spec.partition("=")
    names = [c.strip() for c in inputs.split(",") if c.strip()]
    if not sep or not output.strip() or not names:
        raise InputError(
            f"residual spec {spec!r} is not OUTPUT=INPUT,INPUT,... "
            "(e.g. F=X,P1,P2,T1)."
        )
    output = output.strip()
    if output in names:
        raise InputError(
            f"residual spec {spec!r} uses its output {output!r} as an input; a "
            "model's inputs are the other signals."
        )
    return output, names


def _toml_loads(text, path):
    try:
        import tomllib
    except ImportError:  # Python 3.10
        try:
            import tomli as tomllib
        except ImportError:
            raise InputError(
                f"reading {path} needs Python 3.11+ (tomllib) or the tomli "
                "package on Python 3.10 (pip install tomli); or pass the models "
                "as --residual F=X,P1,P2,T1 options."
            ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"cannot read {path} as TOML: {exc}") from None


def read_config(path):
    """The settings of a TOML file, checked for known keys and shapes."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {exc}") from None
    config = _toml_loads(text, path)
    unknown = sorted(set(config) - CONFIG_KEYS)
    if unknown:
        raise InputError(
            f"{path}: unknown key(s) {', '.join(unknown)}; known: "
            f"{', '.join(sorted(CONFIG_KEYS))}."
        )
    residuals = config.get("residuals", {})
    if not isinstance(residuals, dict) or not all(
        isinstance(v, list) and v and all(isinstance(c, str) for c in v)
        for v in residuals.values()
    ):
        raise InputError(
            f"{path}: [residuals] maps each output to a list of input names, "
            'e.g. F = ["X", "P1"].'
        )
    for key in ("detector", "network"):
        if not isinstance(config.get(key, {}), dict):
            raise InputError(f"{path}: [{key}] must be a table of parameters.")
    return config
